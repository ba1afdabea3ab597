"""Assist devices as the planner sees them: the set of torques they can make.

A device makes the assist torque ``tau_assist = E(q) p`` [N·m] from actuator forces
``p`` [N] with ``force_min <= p <= force_max``; ``E`` [m] has one row per model
coordinate (rows of the joints a device does not act on are zero, so those joints get
no assist).

* :class:`IdealDevice` -- any torque at every joint it acts on (all by default).
* :class:`LinearDevice` -- a constant actuator moment-arm matrix with force bounds.

Both give :meth:`torque_set`, the description :func:`pmfc.plan` constrains
``tau_assist`` with.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .model import Model

__all__ = ["TorqueSet", "IdealDevice", "LinearDevice"]


@dataclass(frozen=True)
class TorqueSet:
    """``{E p : lower <= p <= upper}`` in the model's coordinates.

    Attributes
    ----------
    E : ndarray, shape (M, K)
        Actuator moment arms [m] (or a selection matrix for ideal joint torques [-]).
    lower, upper : ndarray, shape (K,)
        Actuator force bounds [N] (or torque bounds [N·m]); may be infinite.
    actuators : tuple of str
        Actuator names.
    """

    E: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    actuators: tuple[str, ...]


class IdealDevice:
    """A device that makes any torque at the joints it acts on.

    Parameters
    ----------
    joints : sequence of str, optional
        Coordinates the device acts on; all by default. The others get zero assist.
    """

    def __init__(self, joints: Sequence[str] | None = None):
        self.joints = None if joints is None else tuple(joints)

    def torque_set(self, model: Model, q: np.ndarray) -> TorqueSet:
        """The torques the device can make at posture ``q`` [rad] (any, at its joints).

        Parameters
        ----------
        model : Model
            The model whose coordinates the torques act on.
        q : ndarray, shape (M,)
            Posture [rad] (unused: an ideal device does not depend on it).

        Returns
        -------
        TorqueSet
            One unbounded "actuator" per acted-on joint, with a unit column.
        """
        joints = model.coordinates if self.joints is None else self.joints
        idx = [model.coordinate_index(j) for j in joints]
        E = np.zeros((model.n_coordinates, len(idx)))
        E[idx, np.arange(len(idx))] = 1.0
        inf = np.full(len(idx), np.inf)
        return TorqueSet(E, -inf, inf, tuple(f"tau_{model.coordinates[i]}" for i in idx))

    def __repr__(self) -> str:
        return f"IdealDevice(joints={'all' if self.joints is None else list(self.joints)})"


class LinearDevice:
    """Actuators with a constant moment-arm matrix and force bounds.

    Parameters
    ----------
    moment_arms : array_like, shape (len(joints), K)
        ``E[i, k]``: torque at joint ``joints[i]`` per newton of actuator ``k`` [m].
    force_min, force_max : array_like, shape (K,)
        Actuator force bounds [N] (``force_min = 0`` for actuators that only pull).
    joints : sequence of str, optional
        The coordinates the rows of ``moment_arms`` refer to; all model coordinates, in
        order, by default. Other joints get zero assist.
    actuators : sequence of str, optional
        Actuator names; ``p0, p1, ...`` by default.
    """

    def __init__(
        self, moment_arms: Any, force_min: Any, force_max: Any, *,
        joints: Sequence[str] | None = None, actuators: Sequence[str] | None = None,
    ):
        E = np.array(moment_arms, dtype=float)
        if E.ndim != 2 or not np.all(np.isfinite(E)):
            raise ValueError(f"moment_arms must be a finite (joints, K) matrix [m], got shape {E.shape}")
        K = E.shape[1]
        lo = np.broadcast_to(np.asarray(force_min, dtype=float), (K,)).copy()
        hi = np.broadcast_to(np.asarray(force_max, dtype=float), (K,)).copy()
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ValueError(f"need force_min <= force_max [N] for every actuator, got {lo} and {hi}")
        self.moment_arms, self.force_min, self.force_max = E, lo, hi
        self.joints = None if joints is None else tuple(joints)
        if self.joints is not None and len(self.joints) != E.shape[0]:
            raise ValueError(f"moment_arms has {E.shape[0]} rows but joints names {len(self.joints)}")
        self.actuators = tuple(actuators) if actuators is not None else tuple(f"p{k}" for k in range(K))
        if len(self.actuators) != K:
            raise ValueError(f"actuators names {len(self.actuators)} but moment_arms has {K} columns")

    def torque_set(self, model: Model, q: np.ndarray) -> TorqueSet:
        """The torques ``E p`` the device can make, in model coordinates.

        Parameters
        ----------
        model : Model
            The model whose coordinates the rows refer to.
        q : ndarray, shape (M,)
            Posture [rad] (unused: the moment arms are constant).

        Returns
        -------
        TorqueSet
        """
        joints = model.coordinates if self.joints is None else self.joints
        if len(joints) != self.moment_arms.shape[0]:
            raise ValueError(
                f"the device has {self.moment_arms.shape[0]} rows of moment arms but the model has "
                f"{len(joints)} coordinates; name the rows with joints=..."
            )
        E = np.zeros((model.n_coordinates, self.moment_arms.shape[1]))
        for r, j in enumerate(joints):
            E[model.coordinate_index(j)] = self.moment_arms[r]
        return TorqueSet(E, self.force_min, self.force_max, self.actuators)

    def __repr__(self) -> str:
        return f"LinearDevice({len(self.actuators)} actuators, joints={self.joints or 'all'})"
