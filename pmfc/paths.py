"""Muscle path representations: muscle-tendon lengths L(q) and moment arms -dL/dq.

Two representations share one small interface (``lengths(Q)``, ``moment_arms(Q)``
on a 2-D batch ``Q`` of shape ``(T, M)``):

* :class:`PolynomialPaths` -- each muscle's length is a polynomial in the
  (normalised) coordinates it crosses, as in polynomial musculotendon
  approximations, or such polynomials on intervals of one coordinate
  (:class:`MusclePiecewise`, for moment arms that jump), or, region by region, a
  polynomial plus square roots of polynomials (:class:`MuscleRegions`, for paths whose
  straight spans nearly vanish and whose wraps switch on, off or sides along surfaces
  in posture space); its moment arms are the exact derivative, so ``A = -dL/dq`` holds
  to rounding (inside each piece or region). A muscle can also be its exact path over
  the skeleton (:class:`MuscleGeometric`: sites and wrapping spheres and cylinders, as a
  MuJoCo spatial tendon, :mod:`pmfc.wrapping`), evaluated on the paths' skeleton.
* :class:`ConstantMomentArms` -- a constant moment-arm matrix ``A`` with the lengths
  ``L(q) = L0 - A^T q`` that it implies (for :meth:`pmfc.Model.from_arrays`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import PmfcValueError
from .skeleton import Skeleton
from .wrapping import SpatialTendons, WrapObject

__all__ = ["MusclePolynomial", "MusclePiecewise", "MuscleRegions", "MuscleGeometric", "PolynomialPaths",
           "ConstantMomentArms"]

#: Radicands below this [m²] count as this in a square root (a span of 1 µm).
ROOT_FLOOR = 1e-12


@dataclass(frozen=True)
class MusclePolynomial:
    """Length polynomial of one muscle.

    ``L(q) = sum_k c_k prod_i x_i^(e_ki)`` with ``x_i = (q_i - center_i) / scale_i``
    over the coordinates ``coordinates`` that the muscle crosses.

    Attributes
    ----------
    coordinates : tuple of str
        Names of the coordinates the muscle crosses (a subset of the model's).
    center, scale : ndarray, shape (C,)
        Normalisation of each crossed coordinate [rad].
    exponents : ndarray of int, shape (K, C)
        Exponent of each coordinate in each term.
    coefficients : ndarray, shape (K,)
        Term coefficients [m].
    """

    coordinates: tuple[str, ...]
    center: np.ndarray
    scale: np.ndarray
    exponents: np.ndarray
    coefficients: np.ndarray


@dataclass(frozen=True)
class MusclePiecewise:
    """Length of one muscle as polynomials on intervals of one coordinate.

    Piece ``k`` holds on ``breaks[k-1] <= q[coordinate] < breaks[k]`` (the first piece
    below ``breaks[0]``, the last from ``breaks[-1]`` up). It represents paths whose
    moment arm jumps at fixed angles, as OpenSim's wrapping surfaces can make it.

    Attributes
    ----------
    coordinate : str
        The coordinate whose range is split.
    breaks : ndarray, shape (K,)
        Increasing break angles [rad].
    pieces : tuple of MusclePolynomial
        ``K + 1`` polynomials over the same crossed coordinates.
    """

    coordinate: str
    breaks: np.ndarray
    pieces: tuple[MusclePolynomial, ...]

    def __post_init__(self) -> None:
        if len(self.pieces) != len(self.breaks) + 1:
            raise PmfcValueError(f"{len(self.breaks)} breaks need {len(self.breaks) + 1} pieces, "
                                 f"got {len(self.pieces)}")
        if np.any(np.diff(self.breaks) <= 0):
            raise PmfcValueError(f"breaks must increase, got {list(self.breaks)}")
        if self.coordinate not in self.pieces[0].coordinates:
            raise PmfcValueError(f"the split coordinate {self.coordinate!r} is not one the muscle crosses")

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The coordinates the muscle crosses."""
        return self.pieces[0].coordinates


@dataclass(frozen=True)
class MuscleRegions:
    """Length of one muscle, region by region: a polynomial plus square roots of polynomials.

    ``L(q) = P_r(q) + sum_{k in roots[r]} sqrt(R_k(q))`` in region ``r``, where the region
    is ``table[sum_b 2**b * (S_b(q) >= 0)]``: the signs of the switch polynomials ``S_b``
    index the table. A square root represents the length of a straight span whose
    squared length ``R_k`` is smooth while the span itself nearly vanishes somewhere (two
    attachment points passing close to each other make the length a cone there); the
    regions represent paths that wrap over an obstacle in some postures and not in
    others, or on one side or the other, when the switch between them is a surface in
    posture space rather than a fixed angle. With no switches (``table == [0]``) there
    is one region.

    Attributes
    ----------
    coordinates : tuple of str
        The coordinates the muscle crosses; every polynomial is over these or a subset.
    pieces : tuple of MusclePolynomial
        ``P_r``, one per region.
    roots : tuple of tuple of int
        For each region, the indices of the radicands whose square roots it adds.
    radicands : tuple of MusclePolynomial
        ``R_k`` [m²]; values below :data:`ROOT_FLOOR` count as that (with no moment arm).
    switches : tuple of MusclePolynomial
        ``S_b`` (dimensionless; only their signs matter).
    table : ndarray of int, shape (2**len(switches),)
        Region of each sign pattern.
    """

    coordinates: tuple[str, ...]
    pieces: tuple[MusclePolynomial, ...]
    roots: tuple[tuple[int, ...], ...]
    radicands: tuple[MusclePolynomial, ...] = ()
    switches: tuple[MusclePolynomial, ...] = ()
    table: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=int))

    def __post_init__(self) -> None:
        table = np.asarray(self.table)
        if len(self.roots) != len(self.pieces) or not self.pieces:
            raise PmfcValueError(f"{len(self.pieces)} pieces need as many root lists, got {len(self.roots)}")
        if table.shape != (2 ** len(self.switches),):
            raise PmfcValueError(f"{len(self.switches)} switches need a table of {2 ** len(self.switches)} regions, "
                             f"got shape {table.shape}")
        if table.size and (table.min() < 0 or table.max() >= len(self.pieces)):
            raise PmfcValueError(f"table entries must index the {len(self.pieces)} pieces, got {table.tolist()}")
        if any(k < 0 or k >= len(self.radicands) for r in self.roots for k in r):
            raise PmfcValueError(f"roots must index the {len(self.radicands)} radicands, got {self.roots}")
        for kind, polys in (("piece", self.pieces), ("radicand", self.radicands), ("switch", self.switches)):
            for p in polys:
                if not set(p.coordinates) <= set(self.coordinates):
                    raise PmfcValueError(f"a {kind} crosses {p.coordinates}, not a subset of {self.coordinates}")


@dataclass(frozen=True)
class MuscleGeometric:
    """Length of one muscle as its path over the skeleton: sites, and wraps between them.

    The path runs through the sites in order; the span from site ``k`` to site ``k + 1``
    is straight, or wraps over ``wraps[k]`` (a sphere or cylinder fixed in a body, with an
    optional side site) as a MuJoCo spatial tendon does (:func:`pmfc.wrapping.wrap`). The
    length is ``gear`` times the path's; moment arms are ``-gear`` times its Jacobian
    (MuJoCo's ``ten_J``, through the skeleton's couplings), exactly ``-dL/dq`` about every
    coordinate (``coordinates`` names those it depends on). It is evaluated on the skeleton
    of the :class:`PolynomialPaths` that holds it.

    Attributes
    ----------
    coordinates : tuple of str
        The coordinates the muscle crosses.
    sites : tuple of (str, ndarray of shape (3,))
        Body and point in its frame [m] of each site, at least two.
    wraps : tuple of WrapObject or None
        ``len(sites) - 1`` entries: the wrap object of each span, ``None`` for straight.
    gear : float
        Factor from the path length to the muscle-tendon length (MuJoCo's actuator
        gear), positive.
    """

    coordinates: tuple[str, ...]
    sites: tuple[tuple[str, np.ndarray], ...]
    wraps: tuple[WrapObject | None, ...]
    gear: float = 1.0

    def __post_init__(self) -> None:
        if len(self.sites) < 2:
            raise PmfcValueError(f"a geometric path needs at least two sites, got {len(self.sites)}")
        if len(self.wraps) != len(self.sites) - 1:
            raise PmfcValueError(f"{len(self.sites)} sites need {len(self.sites) - 1} wrap entries, "
                                 f"got {len(self.wraps)}")
        if not (np.isfinite(self.gear) and self.gear > 0):
            raise PmfcValueError(f"gear must be a positive number, got {self.gear}")

    def bodies(self) -> set[str]:
        """The bodies that the sites, wrap geoms and side sites are fixed in."""
        out = {b for b, _ in self.sites}
        for w in self.wraps:
            if w is not None:
                out.add(w.body)
                if w.side is not None:
                    out.add(w.side[0])
        return out


Length = MusclePolynomial | MusclePiecewise | MuscleRegions | MuscleGeometric


class PolynomialPaths:
    """Muscle lengths as (piecewise) polynomials of the coordinates, moment arms as derivatives.

    Parameters
    ----------
    coordinates : sequence of str
        The model's coordinates, in order.
    polynomials : sequence of MusclePolynomial, MusclePiecewise, MuscleRegions or MuscleGeometric
        One per muscle, in the model's muscle order.
    skeleton : Skeleton, optional
        The skeleton (over ``coordinates``) that :class:`MuscleGeometric` lengths are
        evaluated on; required when there are any.

    Raises
    ------
    ValueError
        For geometric lengths without a skeleton, a skeleton over other coordinates, or
        a geometric length on a body the skeleton lacks.
    """

    def __init__(self, coordinates: Sequence[str], polynomials: Sequence[Length], skeleton: Skeleton | None = None):
        self.coordinates = tuple(coordinates)
        self.polynomials = tuple(polynomials)
        self.skeleton = skeleton
        index = {c: i for i, c in enumerate(self.coordinates)}
        self._geometric = [j for j, p in enumerate(self.polynomials) if isinstance(p, MuscleGeometric)]
        if self._geometric:
            self._init_geometric(skeleton)
        columns, regions = self._init_columns(index)
        self._regions = regions
        self._stack_regions(regions)
        # Sum of columns into muscles (the columns of MuscleRegions lengths are left out).
        self._gather = np.zeros((len(columns), len(self.polynomials)))
        plain = self._col_muscle >= 0
        self._gather[np.flatnonzero(plain), self._col_muscle[plain]] = 1.0
        self._init_blocks(columns, index)
        self._n_columns = len(columns)

    def _init_geometric(self, skeleton: Skeleton | None) -> None:
        """Check the skeleton of the geometric lengths and set up their evaluation."""
        if skeleton is None:
            raise PmfcValueError("geometric muscle lengths need the skeleton they are evaluated on")
        if tuple(skeleton.coordinates) != self.coordinates:
            raise PmfcValueError(f"the skeleton's coordinates {list(skeleton.coordinates)} are not the paths' "
                             f"{list(self.coordinates)}")
        known = set(skeleton.body_names())
        for j in self._geometric:
            geo = self.polynomials[j]
            assert isinstance(geo, MuscleGeometric)
            missing = sorted(geo.bodies() - known)
            if missing:
                raise PmfcValueError(f"muscle {j}'s path names bodies {missing} that the skeleton lacks")
        self._geo_bodies = sorted(set().union(*(self._geo(j).bodies() for j in self._geometric)))
        # all geometric paths evaluated together; moment arms -gear * ten_J (exact about
        # every coordinate: zero about those a path does not cross)
        self._tendons = SpatialTendons([(self._geo(j).sites, self._geo(j).wraps) for j in self._geometric])
        self._geo_gear = np.array([self._geo(j).gear for j in self._geometric])

    def _init_columns(self, index: dict[str, int]) -> tuple[list[MusclePolynomial], list[_RegionsColumns]]:
        """The columns (polynomials) to evaluate, and the MuscleRegions lengths' columns.

        Sets each column's muscle (-1 for a MuscleRegions length's), split coordinate
        and interval (``_col_muscle``, ``_col_coord``, ``_col_lo``, ``_col_hi``).
        """
        # One column per polynomial (a piece of a piecewise length is a column of its
        # own); a column counts where its split coordinate lies in [lo, hi). The
        # polynomials of a MuscleRegions length (pieces, radicands, switches) are
        # columns too, evaluated everywhere and combined per muscle afterwards.
        columns: list[MusclePolynomial] = []
        col_muscle, col_coord, col_lo, col_hi = [], [], [], []

        def add(poly: MusclePolynomial, j: int, coord: int = 0, lo: float = -np.inf, hi: float = np.inf) -> int:
            columns.append(poly)
            col_muscle.append(j)
            col_coord.append(coord)
            col_lo.append(lo)
            col_hi.append(hi)
            return len(columns) - 1

        regions: list[_RegionsColumns] = []
        for j, p in enumerate(self.polynomials):
            if isinstance(p, MusclePiecewise):
                edges = np.concatenate([[-np.inf], np.asarray(p.breaks, float), [np.inf]])
                for k, piece in enumerate(p.pieces):
                    add(piece, j, index[p.coordinate], edges[k], edges[k + 1])
            elif isinstance(p, MuscleRegions):
                pieces = [add(pc, -1) for pc in p.pieces]
                rads = [add(rd, -1) for rd in p.radicands]
                sw = [add(sc, -1) for sc in p.switches]
                active = np.zeros((len(p.pieces), len(p.radicands)))
                for r, ks in enumerate(p.roots):
                    active[r, list(ks)] = 1.0
                regions.append(_RegionsColumns(j, np.array(pieces, int), np.array(rads, int), np.array(sw, int),
                                               np.asarray(p.table, int), active))
            elif isinstance(p, MuscleGeometric):
                continue  # evaluated on the skeleton
            else:
                add(p, j)
        self._col_muscle = np.array(col_muscle, dtype=int)
        self._col_coord = np.array(col_coord, dtype=int)
        self._col_lo, self._col_hi = np.array(col_lo), np.array(col_hi)
        return columns, regions

    def _init_blocks(self, columns: list[MusclePolynomial], index: dict[str, int]) -> None:
        """Group the columns into blocks that share a table of terms (``_blocks``)."""
        # Blocks: columns over the same normalised variables (coordinate, center,
        # scale) share one table of terms; each block is evaluated on its own, so the
        # cost is the sum over blocks of T x terms x variables.
        # A piece's block also keeps its interval, and is evaluated only on the frames
        # inside it.
        blocks: dict[tuple, list[int]] = {}
        for col, poly in enumerate(columns):
            key = tuple((index[n], float(c), float(sc))
                        for n, c, sc in zip(poly.coordinates, poly.center, poly.scale, strict=True))
            interval = (int(self._col_coord[col]), float(self._col_lo[col]), float(self._col_hi[col]))
            blocks.setdefault((key, interval), []).append(col)
        self._blocks = []
        for (key, interval), cols in blocks.items():
            rows: dict[tuple[int, ...], int] = {}
            for col in cols:
                for e in columns[col].exponents:
                    rows.setdefault(tuple(int(x) for x in e), len(rows))
            exps = np.array(list(rows), dtype=int).reshape(len(rows), len(key))
            coef = np.zeros((len(rows), len(cols)))
            for k, col in enumerate(cols):
                for e, c in zip(columns[col].exponents, columns[col].coefficients, strict=True):
                    coef[rows[tuple(int(x) for x in e)], k] += c
            needed = np.flatnonzero(np.isin(np.array(cols, dtype=int), self._rg_need))
            self._blocks.append(_Block(
                coords=np.array([v[0] for v in key], dtype=int),
                center=np.array([v[1] for v in key]), scale=np.array([v[2] for v in key]),
                exponents=exps, coef=coef, columns=np.array(cols, dtype=int), interval=interval,
                needed=needed if needed.size else None,
            ))

    def _geo(self, j: int) -> MuscleGeometric:
        p = self.polynomials[j]
        assert isinstance(p, MuscleGeometric)
        return p

    def _geometric_paths(self, Q: np.ndarray, jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Lengths (T, G) and moment arms (T, M, G) of the geometric lengths."""
        assert self.skeleton is not None
        frames = self.skeleton.body_frames(Q, self._geo_bodies)
        length, J, _ = self._tendons.evaluate(frames, jacobian)
        A = None if J is None else (-self._geo_gear[:, None] * J).transpose(0, 2, 1)
        return length * self._geo_gear, A

    def _values(self, Q: np.ndarray) -> np.ndarray:
        """Column values (T, columns)."""
        cols = np.zeros((Q.shape[0], self._n_columns))
        for b in self._blocks:
            rows = b.rows(Q)
            if rows is None:
                cols[:, b.columns] = b.terms(b.powers(Q)) @ b.coef
            elif rows.size:
                cols[np.ix_(rows, b.columns)] = b.terms(b.powers(Q[rows])) @ b.coef
        return cols

    def _stack_regions(self, regions: list[_RegionsColumns]) -> None:
        """The MuscleRegions lengths' columns as padded arrays, to combine them all at once."""
        n = len(regions)
        nb = max((len(rc.switches) for rc in regions), default=0)
        npc = max((len(rc.pieces) for rc in regions), default=1)
        nk = max((len(rc.radicands) for rc in regions), default=0)
        self._rg_muscles = np.array([rc.muscle for rc in regions], dtype=int)
        self._rg_switches = np.zeros((n, nb), dtype=int)
        self._rg_switch_on = np.zeros((n, nb), dtype=bool)
        self._rg_pieces = np.zeros((n, npc), dtype=int)
        self._rg_radicands = np.zeros((n, nk), dtype=int)
        self._rg_active = np.zeros((n, npc, nk))
        offsets: list[int] = []
        tables: list[np.ndarray] = []
        start = 0
        for r, rc in enumerate(regions):
            self._rg_switches[r, :len(rc.switches)] = rc.switches
            self._rg_switch_on[r, :len(rc.switches)] = True
            self._rg_pieces[r, :len(rc.pieces)] = rc.pieces
            self._rg_radicands[r, :len(rc.radicands)] = rc.radicands
            self._rg_active[r, :len(rc.pieces), :len(rc.radicands)] = rc.active
            offsets.append(start)
            tables.append(rc.table)
            start += len(rc.table)
        self._rg_offsets = np.array(offsets, dtype=int)
        self._rg_table = np.concatenate(tables) if tables else np.zeros(0, dtype=int)
        need = np.zeros(0, dtype=int)
        if regions:
            need = np.unique(np.concatenate([np.r_[rc.radicands, rc.switches] for rc in regions]).astype(int))
        self._rg_need = need

    def _regions_of(self, V: np.ndarray) -> np.ndarray:
        """(T, R): the piece each MuscleRegions length uses in each frame, from column values ``V``."""
        bits = (V[:, self._rg_switches] >= 0) & self._rg_switch_on  # (T, R, B)
        code = (bits.astype(int) << np.arange(bits.shape[2])).sum(axis=2)
        return self._rg_table[self._rg_offsets + code]

    def _region_roots(self, piece: np.ndarray) -> np.ndarray:
        """(T, R, K): 1 where the frame's piece adds the square root of radicand k."""
        return self._rg_active[np.arange(len(self._rg_muscles)), piece]

    def lengths(self, Q: np.ndarray) -> np.ndarray:
        """Muscle-tendon lengths.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad], in ``coordinates`` order (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, N)
            Lengths [m]. A piecewise length uses, in each frame, the piece whose
            interval ``[lo, hi)`` of its split coordinate holds the posture; a
            :class:`MuscleRegions` length the region its switches' signs pick; a
            :class:`MuscleGeometric` length is its path's, on the skeleton.
        """
        cols = self._values(Q)
        out = cols @ self._gather  # a piece's column is zero outside its interval
        if self._regions:
            piece = self._regions_of(cols)  # (T, R)
            pc = np.take_along_axis(self._rg_pieces[None, :, :], piece[:, :, None], axis=2)[:, :, 0]
            roots = np.sqrt(np.maximum(cols[:, self._rg_radicands], ROOT_FLOOR))  # (T, R, K)
            use = self._region_roots(piece)
            out[:, self._rg_muscles] = np.take_along_axis(cols, pc, axis=1) + (use * roots).sum(axis=2)
        if self._geometric:
            out[:, self._geometric] = self._geometric_paths(Q, False)[0]
        return out

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """Moment arms ``A[t, i, j] = -dL_j/dq_i``, the exact derivative of :meth:`lengths`.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad], in ``coordinates`` order (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, M, N)
            Moment arms [m]; a piecewise length is differentiated inside the piece that
            holds the posture, a :class:`MuscleRegions` length inside its region; a
            :class:`MuscleGeometric` length's are its path's Jacobian (as MuJoCo's).
        """
        cols = np.zeros((Q.shape[0], len(self.coordinates), self._n_columns))
        V = np.zeros((Q.shape[0], self._n_columns)) if self._regions else None
        for b in self._blocks:
            rows = b.rows(Q)
            if rows is not None and rows.size == 0:
                continue
            P = b.powers(Q if rows is None else Q[rows])
            if V is not None and b.needed is not None:  # values of radicands and switches
                V[:, b.columns[b.needed]] = b.terms(P) @ b.coef[:, b.needed]
            for v in range(len(b.coords)):
                e = b.exponents[:, v]
                dP = e * P[:, v, np.maximum(e - 1, 0)]  # d x^e / dx
                dT = b.terms(P, skip=v) * dP / b.scale[v]
                if rows is None:
                    cols[:, b.coords[v], b.columns] -= dT @ b.coef
                else:
                    cols[rows[:, None], b.coords[v], b.columns[None, :]] -= dT @ b.coef
        out = cols @ self._gather  # (T, M, C) @ (C, N); pieces are zero outside their interval
        if V is not None:
            T = Q.shape[0]
            piece = self._regions_of(V)  # (T, R)
            pc = np.take_along_axis(self._rg_pieces[None, :, :], piece[:, :, None], axis=2)[:, :, 0]
            R = V[:, self._rg_radicands]  # (T, R, K)
            # -d sqrt(R)/dq = (-dR/dq) / (2 sqrt R); zero below the floor
            g = np.where(R > ROOT_FLOOR, 0.5 / np.sqrt(np.maximum(R, ROOT_FLOOR)), 0.0)
            use = self._region_roots(piece) * g  # (T, R, K)
            t = np.arange(T)[:, None]
            arms = cols[t, :, pc]  # (T, R, M)
            arms = arms + np.einsum("trk,trkm->trm", use, cols[t[:, :, None], :, self._rg_radicands[None]])
            out[:, :, self._rg_muscles] = arms.transpose(0, 2, 1)
        if self._geometric:
            out[:, :, self._geometric] = self._geometric_paths(Q, True)[1]
        return out


@dataclass(frozen=True)
class _RegionsColumns:
    """Where the polynomials of one MuscleRegions length sit among a PolynomialPaths' columns."""

    muscle: int
    pieces: np.ndarray  # (R,) columns
    radicands: np.ndarray  # (K,) columns
    switches: np.ndarray  # (B,) columns
    table: np.ndarray  # (2**B,) region of each sign pattern
    active: np.ndarray  # (R, K) 1 where region r adds sqrt(radicand k)


@dataclass(frozen=True)
class _Block:
    """Columns of a :class:`PolynomialPaths` over the same normalised variables."""

    coords: np.ndarray  # (V,) model coordinate of each variable
    center: np.ndarray  # (V,)
    scale: np.ndarray  # (V,)
    exponents: np.ndarray  # (K, V)
    coef: np.ndarray  # (K, columns)
    columns: np.ndarray  # (columns,) indices into the PolynomialPaths' columns
    interval: tuple[int, float, float]  # (coordinate, lo, hi): where the columns hold
    needed: np.ndarray | None = None  # positions of the columns whose values moment_arms needs

    def rows(self, Q: np.ndarray) -> np.ndarray | None:
        """Frames inside the block's interval (``None``: every frame)."""
        i, lo, hi = self.interval
        if lo == -np.inf and hi == np.inf:
            return None
        return np.flatnonzero((Q[:, i] >= lo) & (Q[:, i] < hi))

    def powers(self, Q: np.ndarray) -> np.ndarray:
        """Powers ``x_v^e``, shape (T, V, max exponent + 1)."""
        X = (Q[:, self.coords] - self.center) / self.scale
        deg = int(self.exponents.max()) if self.exponents.size else 0
        P = np.ones((Q.shape[0], X.shape[1], deg + 1))
        for e in range(1, deg + 1):
            P[:, :, e] = P[:, :, e - 1] * X
        return P

    def terms(self, P: np.ndarray, skip: int | None = None) -> np.ndarray:
        """Products ``prod_v x_v^(E[k, v])`` (T, K), leaving out variable ``skip``."""
        T = np.ones((P.shape[0], self.exponents.shape[0]))
        for v in range(self.exponents.shape[1]):
            if v != skip:
                T *= P[:, v, self.exponents[:, v]]
        return T


class ConstantMomentArms:
    """A constant moment-arm matrix and the lengths it implies.

    Parameters
    ----------
    moment_arms : array_like, shape (M, N)
        ``A[i, j] = -dL_j/dq_i`` [m].
    rest_lengths : array_like, shape (N,), optional
        ``L0``, the lengths at ``q = 0`` [m]; zero by default, so lengths are then
        relative.
    """

    def __init__(self, moment_arms: np.ndarray, rest_lengths: np.ndarray | None = None):
        try:
            self.A = np.array(moment_arms, dtype=float)
            L0 = None if rest_lengths is None else np.asarray(rest_lengths, float)
        except (TypeError, ValueError):
            raise PmfcValueError("moment_arms and rest_lengths must be arrays of numbers [m]") from None
        if self.A.ndim != 2 or not np.all(np.isfinite(self.A)):
            raise PmfcValueError(f"moment_arms must be a finite array of shape (M, N) [m], got shape {self.A.shape}")
        self.A.setflags(write=False)
        n = self.A.shape[1]
        if L0 is not None and (L0.shape != (n,) or not np.all(np.isfinite(L0))):
            raise PmfcValueError(f"rest_lengths must be {n} finite lengths [m], got shape {L0.shape}")
        self.L0 = np.zeros(n) if L0 is None else L0

    def lengths(self, Q: np.ndarray) -> np.ndarray:
        """Lengths ``L(q) = L0 - A^T q``.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad] (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, N)
            Lengths [m]; they equal ``L0`` at ``q = 0``.
        """
        return self.L0 - Q @ self.A

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """The constant moment-arm matrix, repeated over the frames.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad] (2-D, even for one posture); only ``T`` is used.

        Returns
        -------
        ndarray, shape (T, M, N)
            ``A`` [m] for each frame, as a read-only broadcast view (copy it to write).
        """
        return np.broadcast_to(self.A, (Q.shape[0],) + self.A.shape)
