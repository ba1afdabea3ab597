"""The planner's inputs checked: the non-target objective, hand-force bounds, per-frame targets."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._common import scalar
from ..errors import PmfcTypeError, PmfcValueError, UnknownMuscleError
from ..model import Model

__all__ = ["NONTARGET_OBJECTIVES", "check_nontarget", "nontarget_label", "per_frame_targets", "HandForceBounds",
           "check_hand_force", "check_relax", "check_count", "check_flag", "check_device", "check_method",
           "PLAN_METHODS"]


#: Non-target objectives ``nontarget=`` accepts (see :func:`plan`).
NONTARGET_OBJECTIVES = ("min_change", "relative", "min_assist")


def check_nontarget(model: Model, nontarget: Any) -> str | np.ndarray:
    """``nontarget=`` checked: one of :data:`NONTARGET_OBJECTIVES`, or per-muscle weights ``(N,)``.

    A mapping ``{muscle: weight}`` gives the weighted change: weights are dimensionless,
    finite and >= 0, and muscles it does not name weigh 1.
    """
    if isinstance(nontarget, str):
        if nontarget not in NONTARGET_OBJECTIVES:
            raise PmfcValueError(f"nontarget must be one of {NONTARGET_OBJECTIVES} or a mapping muscle -> weight, "
                                 f"got {nontarget!r}")
        return nontarget
    if isinstance(nontarget, np.ndarray) and nontarget.shape == (model.n_muscles,) and nontarget.dtype.kind == "f":
        if not np.all(np.isfinite(nontarget) & (nontarget >= 0)):  # per-muscle weights, in the model's order
            raise PmfcValueError("nontarget weights must be finite and >= 0, one per muscle")
        return nontarget
    if not isinstance(nontarget, Mapping):
        raise PmfcValueError(f"nontarget must be one of {NONTARGET_OBJECTIVES} or a mapping muscle -> weight, "
                             f"got {type(nontarget).__name__}")
    w = np.ones(model.n_muscles)
    for name, val in nontarget.items():
        if name not in model.muscles:
            raise UnknownMuscleError(name, model.muscles)
        try:
            v = float(val)
        except (TypeError, ValueError):
            raise PmfcValueError(f"nontarget[{name!r}] must be a weight (a number >= 0), got {val!r}") from None
        if not (np.isfinite(v) and v >= 0):
            raise PmfcValueError(f"nontarget[{name!r}] must be a finite weight >= 0, got {v}")
        w[model.muscle_index(name)] = v
    return w


def nontarget_label(nontarget: str | np.ndarray, muscles: tuple[str, ...]) -> str:
    """A one-line name of the non-target objective (for reports and file attributes)."""
    if isinstance(nontarget, str):
        return nontarget
    named = {m: float(w) for m, w in zip(muscles, nontarget, strict=True) if w != 1.0}
    return "weighted " + ", ".join(f"{m}={w:g}" for m, w in named.items()) if named else "weighted (all 1)"


def per_frame_targets(targets: Any) -> list[Mapping[str, Any]] | None:
    """The frames' own targets when ``targets`` is a sequence of mappings; None for one mapping."""
    if isinstance(targets, Mapping):
        return None
    if isinstance(targets, (str, bytes)) or not isinstance(targets, Sequence):
        raise PmfcTypeError(f"targets must be a mapping (muscle -> ratio, pmfc.Force or pmfc.Activation) or a "
                            f"sequence of them, one per frame; got {type(targets).__name__}")
    seq = list(targets)
    for t, m in enumerate(seq):
        if not isinstance(m, Mapping):
            raise PmfcTypeError(f"targets[{t}] must be a mapping (muscle -> ratio, pmfc.Force or pmfc.Activation), "
                                f"got {type(m).__name__}")
    if not seq:
        raise PmfcValueError("targets is an empty sequence: give one mapping per frame")
    return seq


@dataclass(frozen=True)
class HandForceBounds:
    """Bounds of the force the wearer exerts on a handle (``pmfc.plan(..., hand_force=...)``).

    Attributes
    ----------
    norm : float or None
        ``|F| <= norm`` [N] (Euclidean norm); ``None`` for no norm bound.
    lower, upper : array_like of shape (3,), or None
        The box ``lower <= F <= upper`` [N], world frame; ``None`` for no box.
    """

    norm: float | None = None
    lower: Any = None
    upper: Any = None


def check_hand_force(hand_force: Any) -> tuple[np.ndarray, np.ndarray, float | None] | None:
    """``(lower, upper, norm)`` [N] of the wearer's hand force, from ``hand_force=``.

    The box always bounds F (with a norm bound, by the ball's bounding box as well).
    """
    if hand_force is None:
        return None
    if isinstance(hand_force, HandForceBounds):
        norm = None if hand_force.norm is not None and np.isposinf(hand_force.norm) else hand_force.norm
        if norm is None and hand_force.lower is None and hand_force.upper is None:
            raise PmfcValueError("HandForceBounds needs a norm [N] or a box (lower, upper) [N]")
        if norm is not None and not (np.isfinite(norm) and norm >= 0):
            raise PmfcValueError(f"HandForceBounds.norm must be a bound >= 0 [N], got {norm}")
        r = np.inf if norm is None else float(norm)
        lo = np.full(3, -r) if hand_force.lower is None else np.maximum(_three(hand_force.lower, "lower"), -r)
        hi = np.full(3, r) if hand_force.upper is None else np.minimum(_three(hand_force.upper, "upper"), r)
        if np.any(lo > hi):
            raise PmfcValueError(f"hand_force needs lower <= upper [N] (within the norm bound), got {lo} and {hi}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise PmfcValueError("hand_force: a box without a norm bound must be finite on every axis [N]")
        return lo, hi, None if norm is None else float(norm)
    if isinstance(hand_force, (int, float, np.number)):
        r = float(hand_force)
        if not np.isfinite(r) or r < 0:
            raise PmfcValueError(f"hand_force must be a bound >= 0 [N], (lower, upper) or HandForceBounds, got "
                                 f"{hand_force}")
        return np.full(3, -r), np.full(3, r), None
    try:
        lo, hi = (_three(b, "bound") for b in hand_force)
    except (TypeError, ValueError):
        raise PmfcValueError("hand_force must be a number [N] (a box |F_i| <= r), (lower, upper) 3-vectors [N] "
                             f"or pmfc.HandForceBounds(norm=...), got {hand_force!r}") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise PmfcValueError(f"hand_force needs lower <= upper [N], got {lo} and {hi}")
    return lo, hi, None


def _three(x: Any, what: str) -> np.ndarray:
    v = np.asarray(x, dtype=float).reshape(3)
    if np.any(np.isnan(v)):
        raise PmfcValueError(f"hand_force {what} must be 3 numbers [N], got {x!r}")
    return v


def check_relax(relax: Any) -> bool | float:
    """``relax=`` checked: a bool, or the targets' weight, a finite number > 0 (0 means False)."""
    relax = scalar(relax)
    if isinstance(relax, (bool, np.bool_)):
        return bool(relax)
    if not isinstance(relax, (int, float, np.integer, np.floating)):
        raise PmfcTypeError(f"relax must be True, False or a weight > 0 (a number), got {type(relax).__name__}")
    w = float(relax)
    if not np.isfinite(w) or w < 0:
        raise PmfcValueError(f"relax must be True, False or a finite weight > 0, got {relax!r}")
    return w if w > 0 else False


def check_count(value: Any, name: str, least: int = 1) -> int:
    """An integer option (``max_nodes=``, ...) checked: an int >= ``least``, not a bool."""
    value = scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise PmfcTypeError(f"{name} must be an integer >= {least}, got {type(value).__name__} {value!r}")
    if value < least:
        raise PmfcValueError(f"{name} must be an integer >= {least}, got {value}")
    return int(value)


def check_flag(value: Any, name: str) -> bool:
    """A yes/no option (``exact=``, ...) checked: a bool."""
    value = scalar(value)
    if not isinstance(value, (bool, np.bool_)):
        raise PmfcTypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def check_device(device: Any) -> Any:
    """``device=`` checked: None, a device (anything with ``torque_set(model, q)``) or a bundled device's name.

    A name is loaded with :func:`pmfc.load_device`; anything else is a ``TypeError`` that
    says what is expected.
    """
    if device is None or callable(getattr(device, "torque_set", None)):
        return device
    if isinstance(device, str):
        from ..bundled import load_device  # a name of the bundled data: pmfc.list_devices()

        return load_device(device)
    from ..orthosis import Orthosis

    hint = ("; an orthosis is a device once worn: device=orthosis.attach(model)" if isinstance(device, Orthosis)
            else "")
    raise PmfcTypeError(f"device must be None (an ideal device at every joint), a device such as "
                        f"pmfc.load_device('orthosis4'), pmfc.IdealDevice(...) or pmfc.LinearDevice(...), or a bundled "
                        f"device's name; got {type(device).__name__}{hint}")


#: Values of ``pmfc.plan(method=...)``.
PLAN_METHODS = ("auto", "regions", "search")


def check_method(method: Any, hand: tuple[np.ndarray, np.ndarray, float | None] | None) -> str:
    """``method=`` checked and resolved: ``"regions"`` or ``"search"``.

    ``"auto"`` is the search: a region map's cost cannot be told before it is built (a
    few regions to tens of thousands at the same size; ``docs/regions.md``), and the
    search's is bounded by ``max_nodes``. A norm-bounded hand force has no polyhedral map.
    """
    if not isinstance(method, str) or method not in PLAN_METHODS:
        raise PmfcValueError(f"method must be one of {', '.join(map(repr, PLAN_METHODS))}, got {method!r}")
    if method == "regions" and hand is not None and hand[2] is not None:
        raise PmfcValueError("method='regions' takes a box-bounded hand force only; a norm bound "
                             "(HandForceBounds(norm=...)) is planned by method='search'")
    return "search" if method == "auto" else method
