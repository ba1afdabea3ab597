"""Small rigid-transform helpers shared by the importers (4x4 homogeneous transforms)."""

from __future__ import annotations

from typing import Any

import numpy as np


def tf(R: np.ndarray | None = None, p: Any = None) -> np.ndarray:
    """The 4x4 transform with rotation ``R`` (identity by default) and translation ``p`` [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def inv(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid 4x4 transform."""
    R, p = T[:3, :3], T[:3, 3]
    return tf(R.T, -R.T @ p)


def rot(axis: Any, angle: float) -> np.ndarray:
    """Rotation matrix about ``axis`` (normalised here) by ``angle`` [rad] (Rodrigues)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)
