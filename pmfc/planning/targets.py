"""Target designation: what a chosen muscle should carry.

A target is given per muscle name as a ratio to its nominal force (a plain number,
``{"BRA": 0.5}``, the seed paper's rate of change gamma), or as an absolute value:
:class:`Force` [N] or :class:`Activation` (``f / fmax``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..errors import PmfcError, UnknownMuscleError

if TYPE_CHECKING:
    from ..model import Model

__all__ = ["Force", "Activation", "Ratio", "TargetError", "resolve_targets", "TargetSpec", "target_specs"]


class TargetError(PmfcError, ValueError):
    """A target that cannot be stated (bad value, or a ratio of a zero nominal force)."""


def _check_values(value: Any, what: str, unit: str) -> None:
    """A TargetError unless ``value`` is a number >= 0 or a non-empty 1-D array of them (a sweep's grid).

    ``what`` names the argument (``"pmfc.Force(newtons)"``), ``unit`` what one value is.
    """
    lead = f"{what} must be {unit}, a finite number >= 0 (or, for pmfc.sweep, a 1-D array of them)"
    if isinstance(value, (str, bytes)) or value is None:
        raise TargetError(f"{lead}; got {type(value).__name__} {value!r:.60}")
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value, dtype=object)
    except (TypeError, ValueError):
        raise TargetError(f"{lead}; got {type(value).__name__} {value!r:.60}") from None
    if raw.dtype == bool or any(isinstance(v, (bool, np.bool_, str, bytes)) for v in np.ravel(raw)):
        raise TargetError(f"{lead}; got {value!r:.60}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TargetError(f"{lead}; got {type(value).__name__} {value!r:.60}") from None
    if arr.ndim > 1:
        raise TargetError(f"{lead}; got an array of shape {arr.shape}")
    if arr.size == 0:
        raise TargetError(f"{lead}; got an empty array")
    ok = np.isfinite(arr) & (arr >= 0)
    if not np.all(ok):
        raise TargetError(f"{lead}; got {np.ravel(arr)[~np.ravel(ok)][0]}")


@dataclass(frozen=True)
class Ratio:
    """Target force ``gamma * f0`` (``f0`` the nominal force); plain numbers mean this.

    Parameters
    ----------
    gamma : float
        Rate of change, >= 0 (0.5 halves the muscle's load, 1.3 raises it by 30 %).
    """

    gamma: float

    def __post_init__(self) -> None:
        _check_values(self.gamma, "pmfc.Ratio(gamma)", "a rate of change [-]")


@dataclass(frozen=True)
class Force:
    """Absolute target force.

    Parameters
    ----------
    newtons : float
        Target force [N], >= 0.
    """

    newtons: float

    def __post_init__(self) -> None:
        _check_values(self.newtons, "pmfc.Force(newtons)", "a force [N]")


@dataclass(frozen=True)
class Activation:
    """Absolute target activation ``f / fmax``.

    Parameters
    ----------
    value : float
        Target activation in [0, 1] (values above 1 are beyond the muscle's capacity).
    """

    value: float

    def __post_init__(self) -> None:
        _check_values(self.value, "pmfc.Activation(value)", "an activation f / fmax [-]")


class ResolvedTargets(NamedTuple):
    """Targets resolved against a model and its nominal forces (:func:`resolve_targets`).

    Attributes
    ----------
    muscles : ndarray of int, shape (n_T,)
        Target muscles (indices into the model's muscles), in the order given.
    desired : ndarray, shape (n_T,)
        Desired forces [N].
    labels : list of str
        How each target was stated (``"x0.5"``, ``"120 N"``, ``"a=0.2"``).
    """

    muscles: np.ndarray
    desired: np.ndarray
    labels: list[str]


def resolve_targets(
    targets: Mapping[str, Any], muscles: tuple[str, ...], nominal: np.ndarray, fmax: np.ndarray,
    *, zero_tol: float = 1e-6,
) -> ResolvedTargets:
    """Target muscles and their desired forces.

    Parameters
    ----------
    targets : mapping of str to float, Ratio, Force or Activation
        Muscle name -> target (a plain number is a :class:`Ratio`).
    muscles : tuple of str
        The model's muscles.
    nominal : ndarray, shape (N,)
        Nominal forces ``f0`` [N].
    fmax : ndarray, shape (N,)
        Maximal forces [N].
    zero_tol : float
        A nominal force below ``zero_tol * fmax`` counts as zero: a ratio of it is an
        error (there is nothing to scale, and scaling a force that small would need
        joint multipliers so large that rounding decides the result).

    Returns
    -------
    ResolvedTargets
        A named tuple ``(index, desired, labels)``:

    index : ndarray of int, shape (n_T,)
        Target muscles, in the order given.
    desired : ndarray, shape (n_T,)
        Desired forces [N] (possibly above ``fmax``: an infeasible target, not an error).
    labels : list of str
        How each target was stated, for reports (``"x0.5"``, ``"120 N"``, ``"a=0.2"``).

    Raises
    ------
    UnknownMuscleError
        For a name the model does not have (with close names).
    TargetError
        For a negative or non-finite target, or a ratio on a muscle whose nominal force
        is zero (use :class:`Force` or :class:`Activation` there).
    """
    if not isinstance(targets, Mapping) or not targets:
        raise TargetError("targets must be a non-empty mapping of muscle name -> ratio, Force or Activation")
    index, desired, labels = [], [], []
    for name, spec in targets.items():
        if not isinstance(name, str) or name not in muscles:
            raise UnknownMuscleError(name, muscles)
        j = muscles.index(name)
        if isinstance(spec, (int, float, np.floating, np.integer)) and not isinstance(spec, (bool, np.bool_)):
            g = float(spec)
            if not np.isfinite(g) or g < 0:
                raise TargetError(f"target ratio of {name!r} must be a finite number >= 0, got {spec}")
            spec = Ratio(g)
        if isinstance(spec, (Ratio, Force, Activation)):
            v = next(iter(vars(spec).values()))
            if np.ndim(v) != 0:
                raise TargetError(
                    f"target of {name!r} is {type(spec).__name__}({v!r:.60}), {np.size(v)} values; a plan takes one "
                    "value per muscle (a grid of values is for pmfc.sweep; a list of mappings plans several frames)")
        if isinstance(spec, Ratio):
            g = float(spec.gamma)
            if not np.isfinite(g) or g < 0:
                raise TargetError(f"target ratio of {name!r} must be a finite number >= 0, got {spec.gamma}")
            if nominal[j] <= zero_tol * fmax[j]:
                raise TargetError(
                    f"{name!r} carries no force in the nominal state (f0 = {nominal[j]:.3g} N), so a ratio "
                    f"x{g:g} of it means nothing; give an absolute target instead, e.g. "
                    f"{{{name!r}: pmfc.Force(50.0)}} [N] or pmfc.Activation(0.1)"
                )
            d, label = g * nominal[j], f"x{g:g}"
        elif isinstance(spec, Force):
            d = float(spec.newtons)
            if not np.isfinite(d) or d < 0:
                raise TargetError(f"target force of {name!r} must be a finite number of newtons >= 0, got {d}")
            label = f"{d:g} N"
        elif isinstance(spec, Activation):
            v = float(spec.value)
            if not np.isfinite(v) or v < 0:
                raise TargetError(f"target activation of {name!r} must be a finite number >= 0, got {v}")
            d, label = v * fmax[j], f"a={v:g}"
        else:
            raise TargetError(
                f"target of {name!r} must be a ratio (number), pmfc.Force or pmfc.Activation, "
                f"got {type(spec).__name__}"
            )
        if j in index:
            raise TargetError(f"muscle {name!r} has two targets")
        index.append(j)
        desired.append(d)
        labels.append(label)
    return ResolvedTargets(np.array(index, dtype=int), np.array(desired, dtype=float), labels)


@dataclass
class TargetSpec:
    """One muscle's target values of a sweep or a reachable-set test (:func:`target_specs`).

    Parameters
    ----------
    muscle : str
        The muscle's name.
    index : int
        Its index in the model's muscles.
    kind : {"gamma", "force", "activation"}
        Ratios to the nominal force, forces [N] or activations (``f / fmax``).
    values : ndarray, shape (n,)
        The values, in ``kind``'s unit.
    scalar : bool
        Whether one number was given (no dimension of its own in a sweep).
    """

    muscle: str
    index: int
    kind: str  # "gamma", "force", "activation"
    values: np.ndarray  # 1-D
    scalar: bool

    @property
    def dim(self) -> str:
        """The sweep dimension's name, ``<kind>_<muscle>``."""
        return f"{self.kind}_{self.muscle}"

    def spec(self, v: float) -> Any:
        """The target as ``pmfc.plan`` takes it.

        Parameters
        ----------
        v : float
            One of the values, in ``kind``'s unit (a ratio, N or an activation).
        """
        return float(v) if self.kind == "gamma" else Force(float(v)) if self.kind == "force" else Activation(float(v))


def target_specs(model: Model, targets: Any) -> list[TargetSpec]:
    """Each target muscle's values checked (numbers, 1-D, finite, >= 0), in the order given.

    Parameters
    ----------
    model : Model
        The wearer's model (the muscle names).
    targets : mapping
        Muscle name -> ratios (a number or a 1-D array, or ``pmfc.Ratio``),
        ``pmfc.Force`` [N] or ``pmfc.Activation`` of numbers or a 1-D array.

    Returns
    -------
    list of TargetSpec

    Raises
    ------
    UnknownMuscleError
        For a muscle the model does not have (with the close names).
    TargetError
        For an empty mapping, a muscle given twice, values that are not numbers, not 1-D,
        empty, negative or not finite.
    """
    if not isinstance(targets, Mapping) or not targets:
        raise TargetError("targets must be a non-empty mapping of muscle name -> ratios (numbers or an array, or "
                          "pmfc.Ratio(gammas)), pmfc.Force(newtons) or pmfc.Activation(values)")
    out: list[TargetSpec] = []
    for name, raw in targets.items():
        if not isinstance(name, str) or name not in model.muscles:
            raise UnknownMuscleError(name, model.muscles)
        if any(s.muscle == name for s in out):
            raise TargetError(f"targets: muscle {name!r} is given twice; give each target muscle once")
        kind, vals = "gamma", raw
        if isinstance(raw, Ratio):
            vals = raw.gamma
        elif isinstance(raw, Force):
            kind, vals = "force", raw.newtons
        elif isinstance(raw, Activation):
            kind, vals = "activation", raw.value
        bad_type = f"targets[{name!r}] must be numbers (ratios), pmfc.Force or pmfc.Activation of numbers, got "
        try:
            given = vals if isinstance(vals, np.ndarray) else np.asarray(vals, dtype=object)
            arr = np.asarray(vals, dtype=float)
        except (TypeError, ValueError):
            raise TargetError(bad_type + type(raw).__name__) from None
        if given.dtype.kind not in "iufO" or (given.dtype.kind == "O" and any(
                isinstance(x, (str, bytes, bool, np.bool_)) for x in given.ravel())):  # no booleans or strings
            raise TargetError(bad_type + f"{type(raw).__name__} {raw!r:.80}")
        if arr.ndim > 1:
            raise TargetError(f"targets[{name!r}] must be a number or a 1-D array, got shape {arr.shape}")
        if arr.size == 0:
            raise TargetError(f"targets[{name!r}] is empty: give at least one value")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            bad = arr[~(np.isfinite(arr) & (arr >= 0))][0]
            unit = {"gamma": "ratio", "force": "force [N]", "activation": "activation"}[kind]
            raise TargetError(f"targets[{name!r}]: every {unit} must be finite and >= 0, got {bad}")
        out.append(TargetSpec(name, model.muscle_index(name), kind, arr.reshape(-1), arr.ndim == 0))
    return out
