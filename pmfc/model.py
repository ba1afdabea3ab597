"""Musculoskeletal models: muscles, coordinates, moment arms and inverse dynamics.

Conventions (see the README): SI units; ``q`` is the vector of the model's
independent coordinates in ``model.coordinates`` order [rad]; the moment arm is
``A[i, j] = -dL_j/dq_i`` [m], so that muscle forces ``f`` [N] give joint torques
``A @ f`` [N·m]; gravity and hand forces are in the world frame.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._common import as_frames, broadcast_frames, readonly, real
from .errors import (
    NoDynamicsError,
    NoPhysiologyError,
    PmfcTypeError,
    PmfcValueError,
    UnknownCoordinateError,
    UnknownMuscleError,
)
from .muscle import MusclePhysiology
from .paths import (
    ConstantMomentArms,
    Length,
    MuscleGeometric,
    MusclePiecewise,
    MusclePolynomial,
    MuscleRegions,
    PolynomialPaths,
)
from .skeleton import BodySpec, Skeleton, SkeletonSpec

__all__ = ["Model", "SPECIFIC_TENSION", "as_frames", "check_range_tol"]

#: Default specific tension eps [N/m²]: ``fmax = eps * PCSA`` (DESIGN §3.1).
SPECIFIC_TENSION = 0.7e6


def _names(names: Any, kind: str, argument: str) -> tuple[str, ...]:
    """``names`` as a tuple of distinct strings, or a PmfcTypeError/PmfcValueError naming ``argument``."""
    try:
        if isinstance(names, (str, bytes)):
            raise TypeError
        out = tuple(names)
    except TypeError:
        raise PmfcTypeError(f"{argument} must be a sequence of {kind} names (strings), got "
                            f"{type(names).__name__} {names!r:.80}") from None
    for k, n in enumerate(out):
        if not isinstance(n, str):
            raise PmfcTypeError(f"{argument}[{k}] must be a {kind} name (a string), got {type(n).__name__} {n!r:.80}")
        if not n.strip():
            raise PmfcValueError(f"{argument}[{k}] is an empty {kind} name" + (f" ({n!r})" if n else ""))
    dup = sorted({n for n in out if out.count(n) > 1})
    if dup:
        raise PmfcValueError(f"duplicate {kind} names in {argument}: {dup}")
    return out


def _hint_transposed(pcsa: Any, M: int, N: int) -> None:
    """A PmfcValueError when ``pcsa`` has one entry per row of the moment arms, not per column (A given transposed)."""
    if M == N or isinstance(pcsa, (str, bytes)):
        return
    try:
        n = np.shape(pcsa)[-1] if np.ndim(pcsa) else None
    except (TypeError, ValueError):
        return
    if n == M:
        raise PmfcValueError(f"pcsa must be {N} positive finite areas [m²], one per muscle (a column of moment_arms, "
                             f"{M} x {N}); it has {M}, one per row: is moment_arms transposed? (its rows are "
                             f"coordinates; or give moment_arms of shape ({N}, {M}))")


def _floats(x: Any, argument: str, what: str) -> np.ndarray:
    """``x`` as a read-only float array, or a PmfcValueError naming ``argument`` (not numbers, ragged)."""
    if isinstance(x, (str, bytes)):
        raise PmfcTypeError(f"{argument} must be {what}, got the string {x!r:.80}")
    try:
        return readonly(x)
    except (TypeError, ValueError) as e:
        why = "its rows have different lengths" if "inhomogeneous" in str(e) else str(e)
        raise PmfcValueError(f"{argument} must be {what}, got {type(x).__name__} {x!r:.80}: {why}") from None


class Model:
    """A musculoskeletal model.

    Most users get one from :func:`pmfc.load_model` (bundled), from
    :meth:`Model.from_file`, from :func:`pmfc.io.opensim.load` or from
    :meth:`Model.from_arrays`.

    Parameters
    ----------
    name : str
        Model name.
    coordinates : sequence of str
        Independent coordinates (joint angles), in order; ``M`` of them.
    muscles : sequence of str
        Muscle names; ``N`` of them.
    pcsa : array_like, shape (N,)
        Physiological cross-sectional areas [m²].
    paths : PolynomialPaths or ConstantMomentArms
        Muscle lengths and moment arms as functions of ``q``.
    ranges : array_like, shape (M, 2), optional
        Range of motion of each coordinate [rad]; unbounded by default.
    default_posture : array_like, shape (M,), optional
        A posture inside the ranges [rad]; zeros (clipped into the ranges) by default.
    fmax : array_like, shape (N,), optional
        Maximal muscle forces [N]; ``specific_tension * pcsa`` by default.
    specific_tension : float
        ``eps`` [N/m²] in ``fmax = eps * PCSA``.
    gravity : array_like, shape (3,), optional
        Gravity in the world frame [m/s²].
    skeleton : SkeletonSpec, optional
        Rigid bodies for inverse dynamics (Pinocchio). Without it the model has no
        dynamics and :meth:`joint_torques` raises :class:`~pmfc.errors.NoDynamicsError`.
    metadata : mapping, optional
        Provenance: source, licence, credits, fit accuracy.
    physiology : pmfc.muscle.MusclePhysiology, optional
        The muscles' Hill-type parameters (optimal fibre and tendon slack lengths,
        pennation, curve shapes), for capacities that change with the fibre length and
        velocity (``pmfc.estimate(..., physiology=True)``, :meth:`capacity_factors`).
    """

    def __init__(
        self,
        name: str,
        coordinates: Sequence[str],
        muscles: Sequence[str],
        pcsa: Any,
        paths: PolynomialPaths | ConstantMomentArms,
        *,
        ranges: Any = None,
        default_posture: Any = None,
        fmax: Any = None,
        specific_tension: float = SPECIFIC_TENSION,
        gravity: Any = None,
        skeleton: SkeletonSpec | None = None,
        metadata: Mapping[str, Any] | None = None,
        physiology: MusclePhysiology | None = None,
    ):
        self.name = str(name)
        self.coordinates: tuple[str, ...] = _names(coordinates, "coordinate", "coordinates")
        self.muscles: tuple[str, ...] = _names(muscles, "muscle", "muscles")
        M, N = len(self.coordinates), len(self.muscles)
        if M == 0 or N == 0:
            raise PmfcValueError(f"a model needs at least one coordinate and one muscle, got {M} coordinates and "
                                 f"{N} muscles")
        self.pcsa = _floats(pcsa, "pcsa", f"{N} positive finite areas [m²]")
        if self.pcsa.shape != (N,) or not np.all(np.isfinite(self.pcsa)) or np.any(self.pcsa <= 0):
            raise PmfcValueError(f"pcsa must be {N} positive finite areas [m²], got {self.pcsa!r}")
        if isinstance(specific_tension, (bool, np.bool_)) or not isinstance(
                specific_tension, (int, float, np.integer, np.floating)):
            raise PmfcTypeError(f"specific_tension must be a positive number [N/m²], got "
                                f"{type(specific_tension).__name__} {specific_tension!r:.80}")
        if not (np.isfinite(specific_tension) and specific_tension > 0):
            raise PmfcValueError(f"specific_tension must be a positive number [N/m²], got {specific_tension}")
        self.specific_tension = float(specific_tension)
        self.fmax = (readonly(self.specific_tension * self.pcsa) if fmax is None
                     else _floats(fmax, "fmax", f"{N} positive finite forces [N]"))
        if self.fmax.shape != (N,) or not np.all(np.isfinite(self.fmax)) or np.any(self.fmax <= 0):
            raise PmfcValueError(f"fmax must be {N} positive finite forces [N], got {self.fmax!r}")
        if ranges is None:
            ranges = np.tile([-np.inf, np.inf], (M, 1))
        self.ranges = _floats(ranges, "ranges", f"shape ({M}, 2) [rad]")
        if (self.ranges.shape != (M, 2) or np.any(np.isnan(self.ranges))
                or np.any(self.ranges[:, 0] >= self.ranges[:, 1])):
            raise PmfcValueError(f"ranges must have shape ({M}, 2) with lower < upper [rad]")
        if default_posture is None:
            default_posture = np.clip(np.zeros(M), self.ranges[:, 0], self.ranges[:, 1])
        self.default_posture = _floats(default_posture, "default_posture", f"{M} angles [rad]")
        if self.default_posture.shape != (M,):
            raise PmfcValueError(f"default_posture must have shape ({M},), got {self.default_posture.shape}")
        self._paths = paths
        self.gravity = None if gravity is None else _floats(gravity, "gravity", "3 finite numbers [m/s²]")
        if self.gravity is not None and (self.gravity.shape != (3,) or not np.all(np.isfinite(self.gravity))):
            raise PmfcValueError(f"gravity must be 3 finite numbers [m/s²], got {self.gravity!r}")
        self.skeleton_spec = skeleton
        geo_skeleton = getattr(paths, "skeleton", None)
        if geo_skeleton is not None and geo_skeleton.spec is not skeleton:
            # the file writer and reduce() use the model's skeleton: it must be the paths'
            raise PmfcValueError("geometric muscle paths are evaluated on a skeleton: give the model that skeleton "
                             "(skeleton= the paths' skeleton's spec)")
        self._skeleton: Skeleton | None = None
        self.metadata: dict[str, Any] = dict(metadata or {})
        if physiology is not None:
            if not isinstance(physiology, MusclePhysiology):
                raise PmfcTypeError(f"physiology must be a pmfc.muscle.MusclePhysiology, got "
                                    f"{type(physiology).__name__}")
            if len(physiology) != N:
                raise PmfcValueError(f"physiology has {len(physiology)} muscles but the model has {N}")
            if physiology.muscles != self.muscles:  # its entries are in model order
                physiology = physiology.renamed(self.muscles)
        self.physiology: MusclePhysiology | None = physiology
        self._muscle_index = {m: j for j, m in enumerate(self.muscles)}
        self._coord_index = {c: i for i, c in enumerate(self.coordinates)}
        self.check_posture(self.default_posture, "default_posture")

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        moment_arms: Any,
        *,
        pcsa: Any,
        coordinates: Sequence[str] | None = None,
        muscles: Sequence[str] | None = None,
        fmax: Any = None,
        specific_tension: float = SPECIFIC_TENSION,
        name: str = "from_arrays",
    ) -> Model:
        """Build a model from a constant moment-arm matrix (no dynamics).

        Parameters
        ----------
        moment_arms : array_like, shape (M, N)
            ``A[i, j] = -dL_j/dq_i`` [m].
        pcsa : array_like, shape (N,)
            Physiological cross-sectional areas [m²].
        coordinates, muscles : sequence of str, optional
            Names; ``q0..`` and ``m0..`` by default.
        fmax : array_like, shape (N,), optional
            Maximal forces [N]; ``specific_tension * pcsa`` by default.
        specific_tension : float
            ``eps`` [N/m²].
        name : str
            Model name.

        Returns
        -------
        Model
            A model whose moment arms do not depend on ``q`` and whose lengths are
            ``-A^T q`` [m] (relative to ``q = 0``); ``joint_torques`` raises.
        """
        A = _floats(moment_arms, "moment_arms", "a 2-D array of numbers, shape (M, N) [m]")
        if A.ndim != 2:
            raise PmfcValueError(f"moment_arms must have shape (M, N) (M coordinates, N muscles), got {A.shape}")
        M, N = A.shape
        if M == 0 or N == 0:
            raise PmfcValueError(f"moment_arms must have at least one coordinate (row) and one muscle (column), "
                                 f"got shape {A.shape}")
        coordinates = (_names(coordinates, "coordinate", "coordinates") if coordinates is not None
                       else tuple(f"q{i}" for i in range(M)))
        muscles = _names(muscles, "muscle", "muscles") if muscles is not None else tuple(f"m{j}" for j in range(N))
        bad = ~np.isfinite(A)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise PmfcValueError(f"moment_arms must be finite; the entry of coordinate {coordinates[i]!r} and "
                                 f"muscle {muscles[j]!r} (row {i}, column {j}) is {A[i, j]}"
                                 if len(coordinates) == M and len(muscles) == N else "moment_arms must be finite")
        if len(coordinates) != M:
            raise PmfcValueError(f"coordinates has {len(coordinates)} names but moment_arms has {M} rows")
        if len(muscles) != N:
            raise PmfcValueError(f"muscles has {len(muscles)} names but moment_arms has {N} columns")
        _hint_transposed(pcsa, M, N)
        return cls(
            name, coordinates, muscles, pcsa, ConstantMomentArms(A),
            fmax=fmax, specific_tension=specific_tension,
        )

    @classmethod
    def from_file(cls, path: str | Path) -> Model:
        """Load a model from a pmfc model file (format: ``data/models/README.md``)."""
        from .io.modelfile import read_model

        _check_path(path, "Model.from_file")
        return read_model(path)

    def to_file(self, path: str | Path) -> None:
        """Write the model to a pmfc model file (JSON).

        Parameters
        ----------
        path : str or Path
            The file to write (overwritten if it exists); see
            :func:`pmfc.io.modelfile.write_model`.
        """
        from .io.modelfile import write_model

        _check_path(path, "Model.to_file")
        write_model(self, path)

    def with_fmax(self, fmax: Any = None, *, specific_tension: float | None = None) -> Model:
        """A copy of the model with other maximal forces.

        Parameters
        ----------
        fmax : array_like, shape (N,), optional
            Maximal forces [N]; by default ``specific_tension * pcsa``.
        specific_tension : float, optional
            ``eps`` [N/m²]; the model's own by default. The criterion's weights stay
            ``1/PCSA``: only the bounds ``0 <= f <= fmax`` change.

        Returns
        -------
        Model
        """
        eps = self.specific_tension if specific_tension is None else specific_tension
        return Model(
            self.name, self.coordinates, self.muscles, self.pcsa, self._paths,
            ranges=self.ranges, default_posture=self.default_posture, fmax=fmax,
            specific_tension=eps, gravity=self.gravity, skeleton=self.skeleton_spec,
            metadata=self.metadata, physiology=self.physiology,
        )

    def with_capacities(self, factors: Any) -> Model:
        """A copy of the model at one frame's muscle capacities: ``fmax`` and PCSA times ``factors``.

        The wearer's model at the capacity factors ``k = fl fv cos(alpha)`` of one frame
        (:meth:`capacity_factors`), so that Crowninshield's criterion on it is the one
        ``pmfc.estimate(..., physiology=True)`` solves there. The copy carries no
        physiology (its capacities already include it) and records the factors in its
        metadata (``capacity_factors``).

        Parameters
        ----------
        factors : array_like, shape (N,)
            Positive capacity factors [-], one per muscle.

        Returns
        -------
        Model
        """
        k = np.asarray(factors, dtype=float)
        if k.shape != (self.n_muscles,) or not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise PmfcValueError(f"factors must be {self.n_muscles} positive finite capacity factors, got {k!r:.80}")
        meta = dict(self.metadata)
        meta["capacity_factors"] = dict(zip(self.muscles, k.tolist(), strict=True))
        return Model(
            self.name, self.coordinates, self.muscles, self.pcsa * k, self._paths,
            ranges=self.ranges, default_posture=self.default_posture, fmax=self.fmax * k,
            specific_tension=self.specific_tension, gravity=self.gravity, skeleton=self.skeleton_spec,
            metadata=meta,
        )

    def reduce(
        self,
        free: Sequence[str],
        fixed: Mapping[str, float] | None = None,
        *,
        muscles: Sequence[str] | None = None,
        name: str | None = None,
    ) -> Model:
        """A sub-model with some coordinates held at fixed values.

        The sub-model is exact: its muscle lengths, moment arms and dynamics at a
        posture ``q_free`` are the full model's at ``q_free`` with the other
        coordinates at their held values (and at rest), restricted to the free
        coordinates. Length polynomials are evaluated at the held values (a piecewise
        length split along a held coordinate keeps its piece there); joints of held
        coordinates (and dependent coordinates that follow them) become fixed joints.

        Parameters
        ----------
        free : sequence of str
            The coordinates the sub-model keeps, in the sub-model's order.
        fixed : mapping of str to float, optional
            Held values [rad] of the other coordinates; a coordinate given neither here
            nor in ``free`` is held at its default posture.
        muscles : sequence of str, optional
            The muscles kept, in order; by default every muscle that crosses a free
            coordinate (whose length depends on one), in the model's order.
        name : str, optional
            Name of the sub-model; ``"<name>_reduced"`` by default.

        Returns
        -------
        Model
            The sub-model. Its metadata is the model's plus ``"reduced"``: the source
            model, the free coordinates and every held value (held values of a
            sub-model of a sub-model accumulate).

        Raises
        ------
        UnknownCoordinateError, UnknownMuscleError
            For unknown names.
        ValueError
            For a coordinate both free and fixed, a repeated free coordinate, no free
            coordinate, or a held value outside the coordinate's range.
        """
        if isinstance(free, str):
            raise PmfcTypeError(f"free must be a sequence of coordinate names, got the string {free!r}; "
                                f"for one coordinate write free=[{free!r}]")
        if isinstance(muscles, str):
            raise PmfcTypeError(f"muscles must be a sequence of muscle names, got the string {muscles!r}")
        if fixed is not None and not isinstance(fixed, Mapping):
            raise PmfcTypeError(f"fixed must be a mapping of coordinate name -> angle [rad], got "
                                f"{type(fixed).__name__}")
        try:
            free = tuple(free)
        except TypeError:
            raise PmfcTypeError(f"free must be a sequence of coordinate names, got {type(free).__name__} "
                                f"{free!r:.40}") from None
        fixed = dict(fixed or {})
        for c in (*free, *fixed):
            self.coordinate_index(c)
        if not free:
            raise PmfcValueError("reduce needs at least one free coordinate")
        if len(set(free)) != len(free):
            raise PmfcValueError(f"free coordinates repeat: {list(free)}")
        both = [c for c in free if c in fixed]
        if both:
            raise PmfcValueError(f"coordinates {both} are both free and fixed")
        held: dict[str, float] = {}
        for i, c in enumerate(self.coordinates):
            if c in free:
                continue
            raw = fixed.get(c, self.default_posture[i])
            if isinstance(raw, (bool, np.bool_)) or not isinstance(raw, (int, float, np.integer, np.floating)):
                raise PmfcTypeError(f"fixed[{c!r}] must be an angle [rad] (a number), got {type(raw).__name__} "
                                    f"{raw!r:.80}")
            v = float(raw)
            lo, hi = self.ranges[i]
            if not (np.isfinite(v) and lo - 1e-9 <= v <= hi + 1e-9):
                raise PmfcValueError(
                    f"held value of {c!r} is {v:.6g} rad ({np.degrees(v):.4g}°), outside its range "
                    f"[{lo:.6g}, {hi:.6g}] rad"
                )
            held[c] = v
        fi = [self.coordinate_index(c) for c in free]
        paths = self._paths
        if muscles is None:
            if isinstance(paths, PolynomialPaths):
                keep = [j for j, p in enumerate(paths.polynomials) if set(p.coordinates) & set(free)]
            else:
                keep = [j for j in range(self.n_muscles) if np.any(paths.A[fi, j] != 0)]
        else:
            keep = [self.muscle_index(m) for m in muscles]
        if not keep:
            raise PmfcValueError(f"no muscle crosses the free coordinates {list(free)}")
        new_paths: PolynomialPaths | ConstantMomentArms
        skeleton = None if self.skeleton_spec is None else _hold_skeleton(self.skeleton_spec, held)
        if isinstance(paths, PolynomialPaths):
            lengths = [_hold_length(paths.polynomials[j], held) for j in keep]
            # geometric lengths are evaluated on the sub-model's skeleton: the held joints
            # fixed at their values, the bodies (and the points fixed in them) unchanged
            sub = None
            if any(isinstance(p, MuscleGeometric) for p in lengths):
                assert skeleton is not None and paths.skeleton is not None
                sub = Skeleton(skeleton, free, np.asarray(paths.skeleton.model.gravity.linear))
            new_paths = PolynomialPaths(free, lengths, skeleton=sub)
        else:
            hi_idx = [self.coordinate_index(c) for c in held]
            hv = np.array(list(held.values()))
            L0 = paths.L0[keep] - (hv @ paths.A[np.ix_(hi_idx, keep)] if hi_idx else 0.0)
            new_paths = ConstantMomentArms(paths.A[np.ix_(fi, keep)], L0)
        meta = dict(self.metadata)
        previous = dict(meta.get("reduced", {}))
        meta["reduced"] = {
            "from": previous.get("from", self.name),
            "free": list(free),
            "fixed": {**previous.get("fixed", {}), **held},
        }
        return Model(
            name or f"{self.name}_reduced", free, [self.muscles[j] for j in keep], self.pcsa[keep], new_paths,
            ranges=self.ranges[fi], default_posture=self.default_posture[fi], fmax=self.fmax[keep],
            specific_tension=self.specific_tension, gravity=self.gravity, skeleton=skeleton, metadata=meta,
            physiology=None if self.physiology is None else self.physiology.subset(keep),
        )

    # -- names --------------------------------------------------------------------
    @property
    def n_coordinates(self) -> int:
        """Number of coordinates ``M``."""
        return len(self.coordinates)

    @property
    def n_muscles(self) -> int:
        """Number of muscles ``N``."""
        return len(self.muscles)

    def muscle_index(self, name: str) -> int:
        """Index of a muscle in ``model.muscles``.

        Parameters
        ----------
        name : str
            Muscle name.

        Returns
        -------
        int
            Its index ``j`` (the column of the moment arms, the entry of ``fmax``).

        Raises
        ------
        UnknownMuscleError
            For an unknown name, with the close matches.
        """
        try:
            return self._muscle_index[name]
        except (KeyError, TypeError):  # TypeError: an unhashable "name"
            raise UnknownMuscleError(name, self.muscles) from None

    def coordinate_index(self, name: str) -> int:
        """Index of a coordinate in ``model.coordinates``.

        Parameters
        ----------
        name : str
            Coordinate (joint angle) name.

        Returns
        -------
        int
            Its index ``i`` (the entry of ``q`` and of the joint torques).

        Raises
        ------
        UnknownCoordinateError
            For an unknown name, with the close matches.
        """
        try:
            return self._coord_index[name]
        except (KeyError, TypeError):  # TypeError: an unhashable "name"
            raise UnknownCoordinateError(name, self.coordinates) from None

    @property
    def has_dynamics(self) -> bool:
        """Whether the model has a skeleton, so :meth:`joint_torques` works."""
        return self.skeleton_spec is not None and self.gravity is not None

    @property
    def paths(self) -> PolynomialPaths | ConstantMomentArms:
        """The muscle path representation."""
        return self._paths

    # -- kinematics ---------------------------------------------------------------
    def check_posture(self, q: Any, name: str = "q", *, tol: float = 1e-9) -> tuple[np.ndarray, bool]:
        """Validate a posture or a batch of postures.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], in ``model.coordinates`` order.
        name : str
            Name of the argument, for error messages.
        tol : float
            How far [rad] an angle may lie outside ``model.ranges`` and still pass.

        Returns
        -------
        Q : ndarray, shape (T, M)
            The posture(s) as floats, with ``T = 1`` for a single posture.
        batch : bool
            Whether ``q`` was a batch (2-D).

        Raises
        ------
        ValueError
            Naming the argument and the coordinate (and frame) for a wrong shape, a
            non-finite value or an angle outside ``model.ranges`` by more than ``tol``.
        """
        Q, batch = as_frames(q, self.n_coordinates, name, self.coordinates)
        if Q.shape[0] == 0:
            raise PmfcValueError(f"{name} is an empty batch, shape {Q.shape}; give at least one posture, shape "
                                 f"({self.n_coordinates},) or (T, {self.n_coordinates}) with T >= 1 [rad]")
        lo, hi = self.ranges[:, 0] - tol, self.ranges[:, 1] + tol
        out = (Q < lo) | (Q > hi)
        if out.any():
            t, i = np.argwhere(out)[0]
            frame = f" at frame {t}" if batch else ""
            excess = max(self.ranges[i, 0] - Q[t, i], Q[t, i] - self.ranges[i, 1])
            hint = (f" by {excess:.3g} rad; estimate() and joint_torques() accept a posture that close with "
                    f"range_tol={float(f'{excess:.1g}') * 2:g}" if excess < 0.05 else "")
            raise PmfcValueError(
                f"{name}: coordinate {self.coordinates[i]!r}{frame} is {Q[t, i]:.6g} rad "
                f"({np.degrees(Q[t, i]):.4g}°), outside its range "
                f"[{self.ranges[i, 0]:.6g}, {self.ranges[i, 1]:.6g}] rad{hint}"
            )
        return Q, batch

    def muscle_lengths(self, q: Any) -> np.ndarray:
        """Muscle-tendon lengths.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].

        Returns
        -------
        ndarray, shape (N,) or (T, N)
            Lengths [m].
        """
        Q, batch = self.check_posture(q)
        L = self._paths.lengths(Q)
        return L if batch else L[0]

    def capacity_factors(self, q: Any, qd: Any = None, *, moment_arms: np.ndarray | None = None,
                         range_tol: float = 1e-9) -> np.ndarray:
        r"""Each muscle's capacity factor ``k = fl(l) fv(v) cos(alpha)`` at postures and velocities.

        With a rigid tendon (what OpenSim's StaticOptimization with muscle physiology
        does): the fibre length comes from the muscle-tendon length ``L(q)`` and the
        fibre velocity from :math:`\dot L = -A(q)^T \dot q`
        (:meth:`pmfc.muscle.MusclePhysiology.capacity_factors`). The muscle can carry
        ``k * fmax`` at activation 1.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].
        qd : array_like, shape (M,) or (T, M), optional
            Joint velocities [rad/s]; every fibre at rest (``fv = 1``) when omitted.
        moment_arms : ndarray, shape (T, M, N), optional
            ``A(q)`` if already computed (checked postures only).
        range_tol : float
            How far [rad] a posture may lie outside ``model.ranges`` (as for
            :func:`pmfc.estimate`).

        Returns
        -------
        ndarray, shape (T, N) or (N,)
            The factors [-]; 2-D if ``q`` or ``qd`` is a batch. Each is at least
            :data:`pmfc.muscle.MIN_CAPACITY_FACTOR`, and at least what keeps the muscle's
            scaled PCSA and fmax (twice) above the estimator's smallest ones
            (:data:`pmfc.estimation.SCALE_LIMITS`): a fibre at its minimum length, or
            shortening at its maximum speed, keeps that sliver of its capacity.

        Raises
        ------
        NoPhysiologyError
            If the model carries no muscle physiology.
        """
        if self.physiology is None:
            raise NoPhysiologyError(
                f"model {self.name!r} carries no muscle physiology (optimal fibre and tendon slack lengths, "
                "pennation); import it from an OpenSim model with Thelen2003Muscle muscles "
                "(pmfc.io.opensim.load), load 'arm26', or give "
                "Model(..., physiology=pmfc.muscle.MusclePhysiology(...))")
        Q, batch = self.check_posture(q, tol=check_range_tol(range_tol))
        A = self._paths.moment_arms(Q) if moment_arms is None else moment_arms
        L = self._paths.lengths(Q)
        if qd is None:
            V = np.zeros_like(L)
        else:
            QD, qd_batch = as_frames(qd, self.n_coordinates, "qd", self.coordinates)
            T = max(Q.shape[0], QD.shape[0])
            if Q.shape[0] not in (1, T) or QD.shape[0] not in (1, T):
                raise PmfcValueError(f"q has {Q.shape[0]} frames but qd has {QD.shape[0]}")
            batch = batch or qd_batch
            V = -np.einsum("tmn,tm->tn", np.broadcast_to(A, (T,) + A.shape[1:]), np.broadcast_to(QD, (T, QD.shape[1])))
            L = np.broadcast_to(L, V.shape)
        k = self.physiology.capacity_factors(L, V)
        # the estimator checks PCSA >= 1e-10 m² and fmax >= 1e-6 N (its SCALE_LIMITS): stay above both
        k = np.maximum(k, np.maximum(2e-10 / self.pcsa, 2e-6 / self.fmax))
        return k if batch else k[0]

    def moment_arms(self, q: Any) -> np.ndarray:
        """Moment arms ``A[i, j] = -dL_j/dq_i``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].

        Returns
        -------
        ndarray, shape (M, N) or (T, M, N)
            Moment arms [m]; ``A @ f`` is the joint torque [N·m] of forces ``f`` [N].
        """
        Q, batch = self.check_posture(q)
        A = self._paths.moment_arms(Q)
        return np.array(A) if batch else np.array(A[0])

    # -- dynamics -----------------------------------------------------------------
    @property
    def skeleton(self) -> Skeleton:
        """The Pinocchio skeleton (built on first use)."""
        if not self.has_dynamics:
            raise NoDynamicsError(
                f"model {self.name!r} has no skeleton (it was built from arrays); pass the "
                "task torque directly, or load a model with dynamics such as "
                "pmfc.load_model('arm26')"
            )
        if self._skeleton is None:
            assert self.skeleton_spec is not None and self.gravity is not None  # has_dynamics
            self._skeleton = Skeleton(self.skeleton_spec, self.coordinates, self.gravity)
        return self._skeleton

    def joint_torques(self, q: Any, qd: Any = None, qdd: Any = None, hand_force: Any = None, *,
                      range_tol: float = 1e-9) -> np.ndarray:
        """Joint torques the muscles (and a device) must supply: inverse dynamics.

        ``tau = M(q) qdd + C(q, qd) qd + g(q) - J_hand(q)^T F_hand``, computed by
        Pinocchio's RNEA with ``model.gravity``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].
        qd : array_like, shape like ``q``, optional
            Coordinate velocities [rad/s]; zero by default.
        qdd : array_like, shape like ``q``, optional
            Coordinate accelerations [rad/s²]; zero by default.
        hand_force : array_like, shape (3,) or (T, 3), optional
            Force that the environment applies at the hand point [N], world frame. A
            19.8 N weight held in the hand of a y-up model is ``(0, -19.8, 0)``.
        range_tol : float
            How far [rad] a posture may lie outside ``model.ranges`` and still be used as
            it is (:meth:`check_posture`): a recorded motion filtered as OpenSim does can
            leave a range by a hair (arm26's elbow by 1e-3 rad on OpenSim's own test motion).

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            Joint torques [N·m], in ``model.coordinates`` order.
        """
        skel = self.skeleton
        Q, batch = self.check_posture(q, tol=check_range_tol(range_tol))
        T = Q.shape[0]

        Qd = broadcast_frames(qd, T, self.n_coordinates, "qd", self.coordinates)
        Qdd = broadcast_frames(qdd, T, self.n_coordinates, "qdd", self.coordinates)
        F = None if hand_force is None else broadcast_frames(hand_force, T, 3, "hand_force", ("x", "y", "z"))
        if F is not None and skel.hand_frame is None:
            raise PmfcValueError(f"model {self.name!r} has no hand point, so hand_force cannot be applied")
        tau = np.empty((T, self.n_coordinates))
        for t in range(T):
            tau[t] = skel.inverse_dynamics(Q[t], Qd[t], Qdd[t], None if F is None else F[t])
        bad = ~np.isfinite(tau)
        if bad.any():
            t, i = np.argwhere(bad)[0]
            raise PmfcValueError(
                f"inverse dynamics gave {tau[t, i]} N·m at {self.coordinates[i]!r}" + (f" (frame {t})" if batch else "")
                + ": the model's masses, inertias, the velocities or the hand force are too large for double "
                "precision")
        return tau if batch else tau[0]

    def hand_jacobian(self, q: Any) -> np.ndarray:
        """Linear Jacobian of the hand point, world frame.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].

        Returns
        -------
        ndarray, shape (3, M) or (T, 3, M)
            ``J[k, i] = dp_k/dq_i`` [m/rad] of the hand position ``p`` [m].

        Raises
        ------
        NoDynamicsError
            If the model has no dynamics (:attr:`has_dynamics` is false).
        ValueError
            For an invalid posture (see :meth:`check_posture`) or a skeleton without a
            hand point.
        """
        Q, batch = self.check_posture(q)
        if batch:
            return np.stack([self.skeleton.hand_jacobian(x) for x in Q])
        return self.skeleton.hand_jacobian(Q[0])

    def hand_position(self, q: Any) -> np.ndarray:
        """Position of the hand point, world frame.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad].

        Returns
        -------
        ndarray, shape (3,) or (T, 3)
            Hand position(s) [m].

        Raises
        ------
        NoDynamicsError
            If the model has no dynamics (:attr:`has_dynamics` is false).
        ValueError
            For an invalid posture (see :meth:`check_posture`) or a skeleton without a
            hand point.
        """
        Q, batch = self.check_posture(q)
        P = np.stack([self.skeleton.hand_position(x) for x in Q])
        return P if batch else P[0]

    # -- display ------------------------------------------------------------------
    def __repr__(self) -> str:
        dyn = "with dynamics" if self.has_dynamics else "no dynamics"
        return (
            f"<pmfc.Model {self.name!r}: {self.n_coordinates} coordinates "
            f"{list(self.coordinates)}, {self.n_muscles} muscles, {dyn}>"
        )


def check_range_tol(range_tol: Any) -> float:
    """The ``range_tol`` argument checked.

    Parameters
    ----------
    range_tol : float
        How far [rad] a posture may lie outside the model's ranges, in [0, 0.1].

    Returns
    -------
    float

    Raises
    ------
    PmfcTypeError, PmfcValueError
        For anything but a number in [0, 0.1], naming ``range_tol``.
    """
    v = real(range_tol, "range_tol", "a number of radians in [0, 0.1]")
    if not 0.0 <= v <= 0.1:  # NaN too
        raise PmfcValueError(f"range_tol must be in [0, 0.1] rad (how far a posture may leave its range), got {v!r}")
    return v


def _check_path(path: Any, where: str) -> None:
    """A PmfcTypeError unless ``path`` is a str or an ``os.PathLike`` (a model, for one, is not a path)."""
    if not isinstance(path, (str, os.PathLike)):
        raise PmfcTypeError(f"{where} takes a file path (str or pathlib.Path), got {type(path).__name__} "
                            f"{path!r:.80}")


def _hold_polynomial(p: MusclePolynomial, held: Mapping[str, float]) -> MusclePolynomial:
    """``p`` with the held coordinates replaced by their values (terms merged)."""
    keep = [k for k, c in enumerate(p.coordinates) if c not in held]
    factor = np.ones(len(p.coefficients))
    for k, c in enumerate(p.coordinates):
        if c in held:
            x = (held[c] - p.center[k]) / p.scale[k]
            factor = factor * x ** p.exponents[:, k]
    rows: dict[tuple[int, ...], float] = {}
    for e, c in zip(p.exponents[:, keep], p.coefficients * factor, strict=True):
        key = tuple(int(v) for v in e)
        rows[key] = rows.get(key, 0.0) + float(c)
    exps = np.array(list(rows), dtype=int).reshape(len(rows), len(keep))
    return MusclePolynomial(
        tuple(p.coordinates[k] for k in keep), np.asarray(p.center)[keep], np.asarray(p.scale)[keep],
        exps, np.array(list(rows.values())),
    )


def _hold_regions(p: MuscleRegions, held: Mapping[str, float]) -> MuscleRegions:
    """``p`` with the held coordinates replaced by their values.

    Switches that become constants fix their bit of the table and are dropped.
    """
    switches = [_hold_polynomial(s, held) for s in p.switches]
    table = np.asarray(p.table, int)
    keep = []
    for b, s in enumerate(switches):
        if s.coordinates:
            keep.append(b)
            continue
        bit = int(float(np.sum(s.coefficients)) >= 0)
        codes = np.arange(2 ** len(switches))
        table = table.copy()
        table[:] = table[(codes & ~(1 << b)) | (bit << b)]  # the held bit everywhere
    codes = np.arange(2 ** len(keep))
    full = np.zeros(len(codes), int)
    for n, b in enumerate(keep):
        full |= ((codes >> n) & 1) << b
    return MuscleRegions(
        tuple(c for c in p.coordinates if c not in held), tuple(_hold_polynomial(pc, held) for pc in p.pieces),
        p.roots, tuple(_hold_polynomial(rd, held) for rd in p.radicands), tuple(switches[b] for b in keep),
        table[full],
    )


def _hold_length(p: Length, held: Mapping[str, float]) -> Length:
    if isinstance(p, MuscleGeometric):  # the path itself is unchanged; the skeleton holds the joints
        return MuscleGeometric(tuple(c for c in p.coordinates if c not in held), p.sites, p.wraps, p.gear)
    if isinstance(p, MusclePolynomial):
        return _hold_polynomial(p, held)
    if isinstance(p, MuscleRegions):
        return _hold_regions(p, held)
    if p.coordinate in held:  # the piece that holds the value, as PolynomialPaths picks it
        k = int(np.searchsorted(np.asarray(p.breaks, float), held[p.coordinate], side="right"))
        return _hold_polynomial(p.pieces[k], held)
    return MusclePiecewise(p.coordinate, p.breaks, tuple(_hold_polynomial(pc, held) for pc in p.pieces))


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def _hold_skeleton(spec: SkeletonSpec, held: Mapping[str, float]) -> SkeletonSpec:
    """The skeleton with the joints of held coordinates (and of their dependents) fixed."""
    angle: dict[str, float] = dict(held)
    for d, f in spec.couplings.items():
        if f.coordinate in held:
            angle[d] = float(f.evaluate(held[f.coordinate]))
    bodies = []
    for b in spec.bodies:
        if b.joint == "revolute" and b.coordinate in angle:
            b = BodySpec(
                name=b.name, parent=b.parent, joint="fixed", coordinate=None, axis=b.axis,
                translation=b.translation,
                rotation=np.asarray(b.rotation, float) @ _axis_rotation(b.axis, angle[b.coordinate]),
                mass=b.mass, com=b.com, inertia=b.inertia,
            )
        bodies.append(b)
    couplings = {d: f for d, f in spec.couplings.items() if d not in angle}
    return SkeletonSpec(tuple(bodies), dict(spec.markers), spec.hand_body, spec.hand_point, couplings)
