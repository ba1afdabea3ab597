"""Small helpers every layer of pmfc shares: read-only arrays, frame validation, muscle states.

A private module (scipy's ``_``-modules are the model): its names are imported by the
modules of the package, and the public ones are re-exported where users meet them
(``pmfc.kkt.ZERO``, ``pmfc.model.as_frames``).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import IntEnum
from typing import Any

import numpy as np

from .errors import PmfcTypeError, PmfcValueError

__all__ = ["MuscleState", "ZERO", "FREE", "SATURATED", "scalar", "real", "positive", "flag", "finite_array",
           "readonly", "readonly_view", "freeze", "as_frames", "broadcast_frames"]


class MuscleState(IntEnum):
    """A muscle's state in the wearer's optimum (DESIGN §3.2): at zero, free, or saturated at ``fmax``.

    The codes are those of ``Estimate.active_set`` and ``Plan.states``.
    """

    ZERO = -1
    FREE = 0
    SATURATED = 1


#: The states' codes as plain ints (the numpy arrays' values; faster than the enum in hot loops).
ZERO, FREE, SATURATED = int(MuscleState.ZERO), int(MuscleState.FREE), int(MuscleState.SATURATED)


def scalar(value: Any) -> Any:
    """A 0-d numpy array as the number (or bool) it holds; anything else as it is."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf":
        return value[()]
    return value


def real(value: Any, name: str, expected: str = "a real number") -> float:
    """``value`` as a float: a real number (a 0-d array of one too), not a bool or a string.

    Raises
    ------
    PmfcTypeError
        For anything else: "``name`` must be ``expected``, got ...".
    """
    value = scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PmfcTypeError(f"{name} must be {expected}, got {type(value).__name__} {value!r:.60}")
    return float(value)


def positive(value: Any, name: str, unit: str) -> float:
    """``value`` as a positive finite float; a PmfcTypeError (not a number) or PmfcValueError naming ``name``."""
    v = real(value, name, f"a positive number [{unit}]")
    if not (np.isfinite(v) and v > 0):
        raise PmfcValueError(f"{name} must be a positive finite number [{unit}], got {v}")
    return v


def flag(value: Any, name: str) -> bool:
    """``value`` as a bool; a PmfcTypeError naming ``name`` for anything else (a string "no" is not False)."""
    if not isinstance(value, (bool, np.bool_)):
        raise PmfcTypeError(f"{name} must be True or False, got {type(value).__name__} {value!r:.40}")
    return bool(value)


def finite_array(x: Any, name: str, shape: tuple[int, ...] | None = None, unit: str = "") -> np.ndarray:
    """``x`` as finite floats (of ``shape`` where given), or a PmfcValueError naming ``name``.

    The message says what was expected: "``name`` must be 4 finite numbers [N·m]" for a
    vector, "of shape (3, 3)" otherwise; a string is not numbers.
    """
    units = f" [{unit}]" if unit else ""
    what = ("numbers" if shape is None else f"{shape[0]} finite numbers{units}" if len(shape) == 1
            else f"finite numbers of shape {shape}{units}")
    try:
        if isinstance(x, (str, bytes)):
            raise TypeError
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise PmfcValueError(f"{name} must be {what}, got {x!r:.60}") from None
    if shape is not None and a.shape != shape:
        raise PmfcValueError(f"{name} must be {what}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PmfcValueError(f"{name} has a NaN or infinite entry" + (f" (it must be {what})" if shape else ""))
    return a


def readonly(x: Any, dtype: Any = float) -> np.ndarray:
    """A read-only copy of ``x`` as an array of ``dtype`` (``None``: numpy's own choice)."""
    a = np.array(x, dtype=dtype)
    a.setflags(write=False)
    return a


def readonly_view(x: Any) -> Any:
    """A read-only view of an array (its owner may still write to it); anything else as it is."""
    if not isinstance(x, np.ndarray):
        return x
    v = x.view()
    v.setflags(write=False)
    return v


def freeze(a: np.ndarray) -> np.ndarray:
    """``a`` itself (an array no one else holds) made read-only, without a copy."""
    a.setflags(write=False)
    return a


def as_frames(x: Any, width: int, name: str, names: Sequence[str] | None = None) -> tuple[np.ndarray, bool]:
    """Validate an array of one frame ``(width,)`` or a batch ``(T, width)``.

    Parameters
    ----------
    x : array_like, shape (width,) or (T, width)
        The values, in any unit (postures [rad], torques [N·m], forces [N], ...); a
        scalar is accepted when ``width`` is 1.
    width : int
        Number of entries of one frame.
    name : str
        Name of the argument, for error messages.
    names : sequence of str, optional
        Names of the ``width`` entries, for error messages; entries are named by
        index by default.

    Returns
    -------
    frames : ndarray, shape (T, width)
        ``x`` as floats, with ``T = 1`` for a single frame (not copied where ``x``
        already is a float array).
    batch : bool
        Whether ``x`` was a batch (2-D).

    Raises
    ------
    PmfcValueError
        (a ``ValueError``) naming ``name`` if ``x`` is not numbers, has a wrong shape or holds NaN or inf
        (then also naming the entry, by ``names`` where given, and for a batch the frame).
    """
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise PmfcValueError(f"{name} must be an array of numbers, got {type(x).__name__}") from e
    if a.ndim == 1 and a.shape[0] == width:
        batch = False
        a = a[None, :]
    elif a.ndim == 2 and a.shape[1] == width:
        batch = True
    elif a.ndim == 0 and width == 1:
        batch = False
        a = a.reshape(1, 1)
    else:
        raise PmfcValueError(f"{name} must have shape ({width},) or (T, {width}), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        t, i = np.argwhere(bad)[0]
        where = f"entry {i}" if names is None else repr(names[i])
        frame = f" at frame {t}" if batch else ""
        raise PmfcValueError(f"{name} must be finite; {where}{frame} is {a[t, i]}")
    return a, batch


def broadcast_frames(x: Any, T: int, width: int, name: str, names: Sequence[str] | None = None) -> np.ndarray:
    """``x`` as ``(T, width)`` floats: ``None`` is zeros, one frame is repeated (validated by :func:`as_frames`).

    Raises
    ------
    PmfcValueError
        As :func:`as_frames`, and where ``x`` has a number of frames other than 1 or ``T``.
    """
    if x is None:
        return np.zeros((T, width))
    X, _ = as_frames(x, width, name, names)
    if X.shape[0] == 1 and T > 1:
        X = np.repeat(X, T, axis=0)
    if X.shape[0] != T:
        raise PmfcValueError(f"{name} has {X.shape[0]} frames but q has {T}")
    return X
