r"""The region map: the wearer's optimal response, piece by piece, over everything a device can do.

At one posture the device can make the torques ``D = {E p : lower <= p <= upper}``, so
the wearer may be left any torque of ``P = tau_task - D``. Write the joint multipliers
of the wearer's Crowninshield optimum as ``nu`` and each muscle's drive as
``h_j(nu) = H_j nu`` (its activation where free, ``a_j = min(max(h_j, 0), 1)``). The
``2N`` hyperplanes ``h_j = 0`` and ``h_j = 1`` cut ``nu``-space into cells; in a cell
every muscle is zero, free or saturated, and the muscle forces and the wearer's torque
``tau_h(nu) = B a(nu)`` are affine. A cell's *region* is the polyhedron of ``(nu, p)``
with ``nu`` in the closed cell, ``tau_h(nu) + E p = tau_task`` and ``p`` in its box.

:func:`regions` finds every region by a walk over the cells, and :class:`RegionMap`
answers from them: the exact set of forces chosen muscles can be made to carry
(:meth:`RegionMap.reachable`). The method and its proof of completeness are in
``docs/regions.md``; in short:

* The walk runs on a slightly enlarged torque set ``P_eps = P + [-eps, eps]^M``, which
  is full-dimensional whatever the device (unactuated joints, fewer actuators than
  joints). The multipliers whose torque lies in the interior of ``P_eps`` form a
  connected open set (``tau_h`` is the gradient of a convex function, and the inverse
  of a maximal monotone map sends a convex set to a connected one); removing the
  intersections of two or more hyperplanes leaves it connected, so every cell with an
  interior point there is reached from the start cell by crossing one hyperplane at a
  time. Coinciding hyperplanes (every muscle that crosses one joint alone has
  ``h_j = 0`` on ``nu_i = 0``) are one hyperplane: crossing it flips all its muscles.
* Each cell the walk reaches is tested at ``eps = 0``; those whose closed region is not
  empty form the map. Every multiplier of the true problem lies in one of them, and the
  forces there are the wearer's optimum (continuous across the cells' boundaries), so
  unions of their affine images are exact.
"""

from __future__ import annotations

import functools
import time
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._common import FREE, SATURATED, ZERO, readonly, real
from ..errors import PmfcError, PmfcTypeError, PmfcValueError
from ..estimation import Estimate, estimate
from ..model import Model, as_frames
from ..solvers.highs import WarmLP, solve_lp
from .inputs import check_count, check_device, check_hand_force
from .targets import TargetError, target_specs
from .task import TaskSetup

__all__ = ["regions", "RegionMap", "Region", "RegionPolytope", "Coverage", "ReachableSet", "TooManyRegionsError",
           "MAX_REGIONS", "EPS", "CONTAINS_TOL", "MERGE_TOL", "DRIVE_TOL"]

#: Default of ``max_regions``.
MAX_REGIONS = 20_000

#: The walk's enlargement of the wearer's torque set, relative to the joints' muscle
#: capacity ``max_i sum_j |B_ij|`` [-] (well above the LP's feasibility tolerance).
EPS = 1e-6

#: Activation tolerance of :meth:`ReachableSet.contains` (and of a polygon's vertices).
CONTAINS_TOL = 1e-7

#: A cell counts as reached when its margin (every muscle strictly on its side) exceeds this [activation].
_WALK_MARGIN = 1e-10

#: A muscle whose drive coefficients (scaled multipliers, the largest of any muscle 1 per joint)
#: are all below this crosses no joint for the map: it stays at zero force.
DRIVE_TOL = 1e-9

#: Hyperplanes whose unit normals and offsets (scaled multipliers) agree to this are one:
#: the cells between them, thinner than about this, are left out (their images are too).
MERGE_TOL = 1e-7

#: The LPs' primal feasibility tolerance (rows scaled to about 1).
_LP_TOL = 1e-9


class TooManyRegionsError(PmfcError, RuntimeError):
    """The walk met more than ``max_regions`` cells (it stopped; nothing is returned).

    Attributes
    ----------
    cells : int
        The cells walked when it stopped.
    """

    def __init__(self, message: str, cells: int = 0) -> None:
        super().__init__(message)
        self.cells = cells


@dataclass(frozen=True)
class Region:
    """One piece of the wearer's response: a muscle-state pattern and a point inside it.

    Attributes
    ----------
    states : ndarray of int8, shape (N,)
        Each muscle's state in the region's cell of multiplier space: ``-1`` zero, ``0``
        free, ``1`` saturated (the codes of :attr:`pmfc.Estimate.active_set`). Where the
        region lies on a boundary (``margin == 0``) its point may also be on a
        neighbouring cell's side: the states are those of the cell, whose closure holds it.
    eta : ndarray, shape (M,)
        Joint multipliers at a point of the region (the LP's point), in the units of
        :attr:`pmfc.Estimate.eta`: ``pmfc.response(model, q, eta)`` are the wearer's forces
        there [N].
    device_forces : ndarray, shape (K,)
        The device's actuator forces at that point [N] (or [N·m] for a torque actuator),
        then, where a box-bounded hand force is given, its three components [N]. An ideal
        device's torques are whatever the balance leaves: shape ``(0,)``, unless a hand
        force is given (then its joint torques [N·m] come first).
    margin : float
        The largest ``t`` with ``t <= a_j <= 1 - t`` for every free muscle at some point of
        the region [activation]; 0 where the region lies on a boundary (lower-dimensional
        in multiplier space: a face shared with other regions, or the whole region where
        the device leaves a joint's torque fixed).
    """

    states: np.ndarray
    eta: np.ndarray
    device_forces: np.ndarray
    margin: float


@dataclass(frozen=True)
class Coverage:
    """How the map's completeness is established.

    Attributes
    ----------
    method : str
        ``"walk"``: a walk across the hyperplanes of the enlarged torque set (module docstring).
    complete : bool
        Whether every piece of the response is in the map. True whenever :func:`regions`
        returns (it raises otherwise).
    hyperplanes : int
        Distinct hyperplanes ``h_j = 0``, ``h_j = 1`` (coinciding ones counted once).
    muscles_on_shared : int
        Muscles one of whose hyperplanes coincides with another muscle's.
    cells : int
        Cells the walk reached (on the enlarged set); the regions are those of them whose
        region is not empty at ``eps = 0``.
    lps : int
        Linear programmes solved.
    eps : float
        The enlargement of the torque set [N·m].
    seconds : float
        Time to build the map [s].
    """

    method: str
    complete: bool
    hyperplanes: int
    muscles_on_shared: int
    cells: int
    lps: int
    eps: float
    seconds: float


@dataclass(frozen=True)
class RegionPolytope:
    r"""One region written out in the model's units (:meth:`RegionMap.polytope`).

    Variables ``x = [eta (M), p (K)]``: the joint multipliers (units of
    :attr:`pmfc.Estimate.eta`) and the device forces [N] as in :attr:`Region.device_forces`
    (a box-bounded hand force's three components last; none for an ideal device without one). In
    the region the wearer's forces are affine, ``f = forces_const + forces_lin @ eta``
    [N], and the region is the polytope ``A_ub x <= b_ub``, ``A_eq x = b_eq``,
    ``lb <= x <= ub``: with ``g = PCSA^2 * (A^T eta)`` (the response map before its
    clip), ``0 <= g_j <= fmax_j`` for a free muscle, ``g_j <= 0`` for a zero one,
    ``g_j >= fmax_j`` for a saturated one, and the balance ``A f + E p = tau_task`` on
    the joints the device leaves to the muscles (every joint for a bounded device).

    Attributes
    ----------
    states : ndarray of int8, shape (N,)
        The region's muscle states.
    forces_const : ndarray, shape (N,)
        [N]
    forces_lin : ndarray, shape (N, M)
        [N per unit of eta]
    A_ub, b_ub : ndarray
        The cell's inequalities (one row a muscle side).
    A_eq, b_eq : ndarray
        The balance rows [N·m].
    lb, ub : ndarray, shape (M + K,)
        Bounds (``±inf`` for ``eta``; the device's force bounds for ``p``).
    joints : ndarray of int
        The balance rows' joints.
    """

    states: np.ndarray
    forces_const: np.ndarray
    forces_lin: np.ndarray
    A_ub: np.ndarray
    b_ub: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    joints: np.ndarray


@dataclass
class _Group:
    """One distinct hyperplane ``row.mu = level`` and every ``(muscle, level)`` with ``h_j = level`` on it."""

    row: np.ndarray
    level: float
    members: list[tuple[int, int]]


class _Geometry:
    """The map's data in scaled units: drives ``h = Hs mu``, the balance rows, the hyperplane groups."""

    def __init__(self, setup: TaskSetup) -> None:
        self.setup = setup
        B, H = setup.B, setup.H
        N, M = H.shape
        # Multipliers scaled so that every joint's largest drive coefficient is 1.
        col = np.abs(H).max(axis=0)
        self.nu_scale = np.where(col > 0, 1.0 / np.where(col > 0, col, 1.0), 1.0)
        self.Hs = H * self.nu_scale[None, :]
        self.Hs[np.abs(self.Hs) <= 1e-13] = 0.0
        ts = setup.ts
        if setup.ideal:  # the device's joints leave the balance: their torque is free
            rows = np.flatnonzero(~np.any(ts.E != 0, axis=1))
            self.E = np.zeros((len(rows), 0))
            self.lo, self.hi = np.zeros(0), np.zeros(0)
            self.p_scale = np.zeros(0)
        else:
            rows = np.arange(M)
            self.E = ts.E * setup.sc[None, :]
            self.lo, self.hi = ts.lower / setup.sc, ts.upper / setup.sc
            self.p_scale = setup.sc
        self.rows = rows
        cap = np.abs(B[rows]).sum(axis=1) + 1.0  # each balance row's scale [N·m]
        self.row_scale = 1.0 / cap
        self.B = B[rows] * self.row_scale[:, None]
        self.E = self.E * self.row_scale[:, None]
        self.tau = setup.tau[rows] * self.row_scale
        self.eps_torque = EPS * float(cap.max()) if len(rows) else 0.0
        self.eps = self.eps_torque * self.row_scale  # per scaled row
        # Muscles that cross a joint: a drive below DRIVE_TOL of the largest (per scaled multiplier)
        # counts as none (such a muscle stays at zero; its cells would be thinner than the walk's margin).
        self.active = np.abs(self.Hs).max(axis=1, initial=0.0) > DRIVE_TOL
        self.groups, self.shared = self._groups()

    def _groups(self) -> tuple[list[_Group], int]:
        """The distinct hyperplanes ``n.mu = d``, each with the muscles ``h_j = level`` on it.

        Hyperplanes whose unit normals and offsets agree to :data:`MERGE_TOL` are one (a
        union of the pairs that close): a walk that crossed them one at a time would have
        to pass a cell thinner than its margin threshold.
        """
        members: list[tuple[int, int]] = []
        keys, rows = [], []
        for j in np.flatnonzero(self.active):
            row = self.Hs[j]
            norm = float(np.linalg.norm(row))
            n = row / norm
            s = 1.0 if n[np.flatnonzero(np.abs(n) > 1e-12)[0]] > 0 else -1.0  # one sign for n and -n
            for level in (0, 1):
                members.append((int(j), level))
                keys.append(np.concatenate([s * n, [s * level / norm]]))
                rows.append((s * row, float(s * level)))
        if not members:
            return [], 0
        K = np.array(keys)
        parent = list(range(len(K)))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i in range(len(K)):
            close = np.flatnonzero(np.max(np.abs(K[i + 1:] - K[i]), axis=1) <= MERGE_TOL) + i + 1
            for k in close:
                parent[root(int(k))] = root(i)
        by_root: dict[int, _Group] = {}
        for i, m in enumerate(members):
            r = root(i)
            if r not in by_root:
                by_root[r] = _Group(rows[r][0], rows[r][1], [])
            by_root[r].members.append(m)
        groups = list(by_root.values())
        shared = {j for g in groups if len(g.members) > 1 for j, _ in g.members}
        return groups, len(shared)

    @property
    def sizes(self) -> tuple[int, int, int]:
        """``(M, K, R)``: multipliers, actuators, balance rows."""
        return self.Hs.shape[1], self.E.shape[1], len(self.rows)

    @functools.cached_property
    def lp(self) -> WarmLP:
        """Every cell's LP in one layout, whose cells differ only in bounds (HiGHS warm-starts across them).

        Variables ``x = [mu (M), a (N), p (K), s (R), t, u]``; rows, muscle by muscle:
        ``-h_j + t <= 0`` and ``h_j + t <= 1`` (free), ``h_j + u <= 0`` (zero),
        ``-h_j + u <= -1`` (saturated), ``a_j - h_j = 0`` (free), then the balance
        ``B a + E p + s = tau`` and ``t - u = 0`` (the margin on every muscle, or on the
        free ones only where this row is left free and ``u = 0``). A state switches its
        rows on (their bound) or off (``±inf``), and fixes ``a_j`` at 0 or 1.
        """
        M, K, R = self.sizes
        N = self.Hs.shape[0]
        n = M + N + K + R + 2
        it, iu = n - 2, n - 1
        A = np.zeros((5 * N + R + 1, n))
        Hs = self.Hs
        A[0:N, :M], A[0:N, it] = -Hs, 1.0
        A[N:2 * N, :M], A[N:2 * N, it] = Hs, 1.0
        A[2 * N:3 * N, :M], A[2 * N:3 * N, iu] = Hs, 1.0
        A[3 * N:4 * N, :M], A[3 * N:4 * N, iu] = -Hs, 1.0
        A[4 * N:5 * N, :M] = -Hs
        A[4 * N:5 * N, M:M + N] = np.eye(N)
        A[5 * N:5 * N + R, M:M + N] = self.B
        A[5 * N:5 * N + R, M + N:M + N + K] = self.E
        A[5 * N:5 * N + R, M + N + K:M + N + K + R] = np.eye(R)
        A[-1, it], A[-1, iu] = 1.0, -1.0
        lo, hi = self._bounds(np.full(N, ZERO, dtype=np.int8), strict=False, slack=False)
        return WarmLP(A, lo[n:], hi[n:], lo[:n], hi[:n], primal_tol=_LP_TOL)

    def _bounds(self, states: np.ndarray, *, strict: bool, slack: bool,
                fix: dict[int, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Column then row bounds of the cell ``states`` in :attr:`lp`'s layout (``fix``: ``a_j`` held there)."""
        M, K, R = self.sizes
        N = self.Hs.shape[0]
        n = M + N + K + R + 2
        act = self.active
        free, zero, sat = (states == FREE) & act, (states == ZERO) | ~act, (states == SATURATED) & act
        inf = np.inf
        lo = np.empty(n + 5 * N + R + 1)
        hi = np.empty_like(lo)
        lo[:M], hi[:M] = -inf, inf
        a_lo, a_hi = lo[M:M + N], hi[M:M + N]
        a_lo[:], a_hi[:] = np.where(free, -inf, np.where(sat, 1.0, 0.0)), np.where(free, inf, np.where(sat, 1.0, 0.0))
        if fix:
            for j, v in fix.items():
                a_lo[j] = a_hi[j] = v
        lo[M + N:M + N + K], hi[M + N:M + N + K] = self.lo, self.hi
        lo[M + N + K:n - 2], hi[M + N + K:n - 2] = (-self.eps, self.eps) if slack else (0.0, 0.0)
        lo[n - 2], hi[n - 2] = 0.0, 1.0  # t >= 0: the closed cell
        lo[n - 1], hi[n - 1] = (0.0, 1.0) if strict else (0.0, 0.0)
        r_lo, r_hi = lo[n:], hi[n:]
        r_lo[:5 * N] = -inf
        r_hi[0:N] = np.where(free, 0.0, inf)
        r_hi[N:2 * N] = np.where(free, 1.0, inf)
        r_hi[2 * N:3 * N] = np.where(zero & act, 0.0, inf)
        r_hi[3 * N:4 * N] = np.where(sat, -1.0, inf)
        r_lo[4 * N:5 * N] = np.where(free, 0.0, -inf)
        r_hi[4 * N:5 * N] = np.where(free, 0.0, inf)
        r_lo[5 * N:5 * N + R] = r_hi[5 * N:5 * N + R] = self.tau
        r_lo[-1], r_hi[-1] = (0.0, 0.0) if strict else (-inf, inf)
        return lo, hi

    def solve(self, states: np.ndarray, cost: np.ndarray, *, strict: bool, slack: bool,
              fix: dict[int, float] | None = None) -> np.ndarray | None:
        """The LP's point for ``cost`` over the cell; None where it is empty (raises where HiGHS cannot decide)."""
        lo, hi = self._bounds(states, strict=strict, slack=slack, fix=fix)
        n = self.lp.n
        res = self.lp.solve(cost, col_lo=lo[:n], col_hi=hi[:n], row_lo=lo[n:], row_hi=hi[n:])
        if res.status == "infeasible":
            return None
        if res.status != "optimal" or res.x is None:
            raise PmfcError(f"the region map's LP of a cell ended '{res.status}'; the map cannot be certified")
        return res.x

    def binding(self, states: np.ndarray, cost: np.ndarray) -> list[str]:
        """What stops the LP's optimum for ``cost`` in the closed region ``states``, most binding first.

        From the optimum's duals: an actuator at a force limit, a free muscle whose drive
        reaches 0 or 1, a zero or saturated one about to leave its bound.
        """
        lo, hi = self._bounds(states, strict=False, slack=False)
        n = self.lp.n
        res = self.lp.solve(cost, col_lo=lo[:n], col_hi=hi[:n], row_lo=lo[n:], row_hi=hi[n:], duals=True)
        if res.status != "optimal" or res.x is None or res.col_dual is None or res.row_dual is None:
            return []
        M, K, _ = self.sizes
        N = self.Hs.shape[0]
        ts, names = self.setup.ts, self.setup.model.muscles
        found: list[tuple[float, str]] = []
        cd, rd = np.abs(res.col_dual), np.abs(res.row_dual)
        tol = 1e-9 * max(1.0, float(cd.max(initial=0.0)), float(rd.max(initial=0.0)))
        for k in range(K):
            if cd[M + N + k] > tol:
                x, mid = res.x[M + N + k], 0.5 * (self.lo[k] + self.hi[k])
                side = "upper" if x >= mid else "lower"
                found.append((float(cd[M + N + k]), f"{ts.actuators[k]} at its {side} limit"))
        for offset, what in ((0, "reaches zero"), (N, "saturates"), (2 * N, "starts to pull"),
                             (3 * N, "leaves saturation")):
            for j in np.flatnonzero(rd[offset:offset + N] > tol):
                found.append((float(rd[offset + j]), f"{names[j]} {what}"))
        found.sort(key=lambda f: -f[0])
        return [label for _, label in found]

    @functools.cached_property
    def margin_cost(self) -> np.ndarray:
        """The cost ``-t`` (the margin, maximised)."""
        c = np.zeros(self.lp.n)
        c[-2] = -1.0
        return c

    def margin(self, states: np.ndarray, *, strict: bool, slack: bool) -> tuple[float, np.ndarray] | None:
        """The cell's largest margin ``t`` and the LP's point; None where the region is empty."""
        x = self.solve(states, self.margin_cost, strict=strict, slack=slack)
        return None if x is None else (float(x[-2]), x)

    def crossings(self, states: np.ndarray) -> Iterator[tuple[_Group, np.ndarray]]:
        """The cells across each hyperplane from a full-dimensional cell ``states`` (with the hyperplane)."""
        for g in self.groups:
            new = states.copy()
            ok = True
            for j, level in g.members:
                st = states[j]
                if level == 0:  # h_j = 0 between zero and free
                    if st == SATURATED:
                        ok = False
                        break
                    new[j] = FREE if st == ZERO else ZERO
                else:  # h_j = 1 between free and saturated
                    if st == ZERO:
                        ok = False
                        break
                    new[j] = SATURATED if st == FREE else FREE
            if ok:
                yield g, new

    def box(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``mu`` over the cell's enlarged closed region (``±inf`` where unbounded): 2M LPs.

        The cell's bounds are set once; the 2M solves change only the cost.
        """
        M = self.sizes[0]
        lo, hi = np.full(M, -np.inf), np.full(M, np.inf)
        b_lo, b_hi = self._bounds(states, strict=False, slack=True)
        n = self.lp.n
        for k in range(2 * M):
            i, sign = k % M, (1.0 if k < M else -1.0)
            c = np.zeros(n)
            c[i] = sign
            res = self.lp.solve(c, col_lo=b_lo[:n], col_hi=b_hi[:n], row_lo=b_lo[n:], row_hi=b_hi[n:]) if k == 0 \
                else self.lp.solve(c)
            if res.status != "optimal" or res.x is None:  # unbounded along this axis (or undecided): no pruning
                continue
            if sign > 0:
                lo[i] = res.x[i]
            else:
                hi[i] = res.x[i]
        return lo, hi

    def pattern_at(self, mu: np.ndarray) -> np.ndarray:
        """The strict pattern of the drives at ``mu`` (zero at ``h <= 0``, saturated at ``h >= 1``)."""
        h = self.Hs @ mu
        return np.where(~self.active | (h <= 0), ZERO, np.where(h >= 1, SATURATED, FREE)).astype(np.int8)


class _Walk:
    """The breadth-first walk over the cells of the enlarged torque set."""

    def __init__(self, geo: _Geometry, max_regions: int) -> None:
        self.geo, self.max_regions = geo, max_regions
        self.seen: set[bytes] = set()
        self.cells: list[np.ndarray] = []
        self.lps = 0

    def start(self, nominal: Estimate) -> np.ndarray:
        """A full-dimensional cell whose region meets the enlarged torque set."""
        geo = self.geo
        states = np.where(geo.active, np.asarray(nominal.active_set), ZERO).astype(np.int8)  # inactive: zero
        self.lps += 1
        got = geo.margin(states, strict=False, slack=True)
        if got is None:  # the nominal state needs a device torque the device cannot make: find one it can
            got = self._reachable_start()
        M = geo.sizes[0]
        mu = got[1][:M]
        rng = np.random.default_rng(0)
        for k in range(60):  # off every hyperplane, within the enlargement's slack
            step = 10.0 ** (-12 + k // 6) * rng.standard_normal(M)
            cand = geo.pattern_at(mu + step)
            self.lps += 1
            found = geo.margin(cand, strict=True, slack=True)
            if found is not None and found[0] > _WALK_MARGIN:
                return cand
        raise PmfcError("the region map found no full-dimensional cell near a feasible multiplier; the map "
                        "cannot be built (use pmfc.plan's search)")

    def _reachable_start(self) -> tuple[float, np.ndarray]:
        """A point of some region, from the cell of an estimate at a torque the device can leave."""
        geo, setup = self.geo, self.geo.setup
        M, K, R = geo.sizes
        N = setup.B.shape[1]
        # Any a in [0, 1], p in its box with B a + E p = tau (an LP), then the wearer's optimum there.
        n = N + K
        A_eq = np.hstack([geo.B, geo.E])
        res = solve_lp(np.zeros(n), np.concatenate([np.zeros(N), geo.lo]), np.concatenate([np.ones(N), geo.hi]),
                       A_eq=A_eq, b_eq=geo.tau, method="highs-ds", primal_tol=_LP_TOL)
        self.lps += 1
        if res.status != "optimal" or res.x is None:
            raise _NoRegion()
        tau_h = setup.tau.copy()
        tau_h[geo.rows] = (geo.B @ res.x[:N]) / geo.row_scale
        est = estimate(setup.model, setup.q, tau_h)
        self.lps += 1
        got = geo.margin(np.where(geo.active, np.asarray(est.active_set), ZERO).astype(np.int8), strict=False,
                         slack=True)
        if got is None:
            raise PmfcError("the region map's start cell is empty at a torque the device can leave; the map "
                            "cannot be certified")
        return got

    def run(self, first: np.ndarray) -> None:
        """Every cell reachable from ``first`` across one hyperplane group at a time."""
        geo = self.geo
        queue = deque([first])
        self.seen.add(first.tobytes())
        while queue:
            states = queue.popleft()
            self.cells.append(states)
            if len(self.cells) > self.max_regions:
                raise TooManyRegionsError(
                    f"the region map has more than max_regions={self.max_regions} cells at this posture; raise "
                    "max_regions, bound the device more tightly, or plan with method='search'", len(self.cells))
            fresh = [(g, c) for g, c in geo.crossings(states) if c.tobytes() not in self.seen]
            if len(fresh) > 2 * geo.sizes[0]:  # the hyperplanes that miss the cell's bounding box are no facets
                lo, hi = geo.box(states)
                self.lps += 2 * geo.sizes[0]
                slack = 1e-9
                with np.errstate(invalid="ignore"):
                    kept = []
                    for g, c in fresh:
                        lo_g = np.where(g.row > 0, g.row * lo, np.where(g.row < 0, g.row * hi, 0.0)).sum()
                        hi_g = np.where(g.row > 0, g.row * hi, np.where(g.row < 0, g.row * lo, 0.0)).sum()
                        if lo_g - slack <= g.level <= hi_g + slack:
                            kept.append((g, c))
                fresh = kept
            for _, cand in fresh:
                key = cand.tobytes()
                if key in self.seen:
                    continue
                self.seen.add(key)
                self.lps += 1
                got = geo.margin(cand, strict=True, slack=True)
                if got is not None and got[0] > _WALK_MARGIN:
                    queue.append(cand)


class _NoRegion(Exception):
    """No device torque leaves the wearer a torque the muscles can make (the map is empty)."""


def regions(
    model: Model,
    q: Any,
    tau_task: Any,
    *,
    device: Any = None,
    hand_force: Any = None,
    max_regions: int = MAX_REGIONS,
) -> RegionMap:
    r"""Every piece of the wearer's optimal response over everything the device can do at one posture.

    Parameters
    ----------
    model : Model
        The wearer's musculoskeletal model.
    q : array_like, shape (M,)
        Posture [rad].
    tau_task : array_like, shape (M,)
        Joint torques the task needs [N·m]; ``tau_human + tau_assist = tau_task``.
    device : IdealDevice, LinearDevice, Device, AttachedOrthosis, str or None
        The assist device, as for :func:`pmfc.plan` (``None``: ideal at every joint, which
        leaves every torque to choose: the map then has every cell of the arrangement and
        is large beyond a few muscles).
    hand_force : float or (array_like, array_like), optional
        Box bounds of a force the wearer exerts on a handle [N], as for :func:`pmfc.plan`.
        A norm bound (``pmfc.HandForceBounds(norm=...)``) makes the regions convex but
        not polyhedral and is not supported here.
    max_regions : int
        The walk stops with :class:`TooManyRegionsError` beyond this many cells [-].

    Returns
    -------
    RegionMap
        ``len(map)`` regions, each a :class:`Region`; ``map.coverage`` says how
        completeness was established; :meth:`RegionMap.reachable` gives the exact set of
        forces chosen muscles can be made to carry.

    Raises
    ------
    TooManyRegionsError
        Beyond ``max_regions`` cells walked (no partial map is returned; the cells walked
        are always at least the regions found).
    PmfcValueError
        For a posture or torque of the wrong shape or not finite, or a norm-bounded hand force.
    PmfcTypeError
        For a model that is not a :class:`pmfc.Model`, or ``max_regions`` not an integer.
    InfeasibleTorqueError
        Where the muscles cannot make ``tau_task`` unassisted (the nominal state, which
        the map starts from and reports, does not exist), as for :func:`pmfc.plan`.
    PmfcError
        Where HiGHS cannot decide one of the map's LPs (the map cannot be certified).

    Examples
    --------
    >>> import numpy as np, pmfc
    >>> model = pmfc.load_model("arm26")
    >>> q = np.radians([0.0, 90.0])
    >>> tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    >>> m = pmfc.regions(model, q, tau, device=pmfc.load_device("orthosis4"))
    >>> len(m) > 0, m.coverage.complete
    (True, True)
    """
    t0 = time.perf_counter()
    if not isinstance(model, Model):
        raise PmfcTypeError(f"model must be a pmfc.Model, got {type(model).__name__}")
    hand = check_hand_force(hand_force)
    if hand is not None and hand[2] is not None:
        raise PmfcValueError("pmfc.regions takes a box-bounded hand force only; a norm bound "
                             "(HandForceBounds(norm=...)) is planned by pmfc.plan(..., method='search')")
    max_regions = check_count(max_regions, "max_regions")
    device = check_device(device)
    Q, q_batch = model.check_posture(q)
    Tau, tau_batch = as_frames(tau_task, model.n_coordinates, "tau_task", model.coordinates)
    if q_batch or tau_batch:
        raise PmfcValueError(f"pmfc.regions maps one posture and one task torque; got q of shape {np.shape(q)} and "
                             f"tau_task of shape {np.shape(tau_task)} (build one map per frame)")
    nominal = estimate(model, Q[0], Tau[0])
    setup = TaskSetup.build(model, Q[0], Tau[0], nominal, device, "min_change", hand)
    return map_of_setup(setup, max_regions, t0)


def map_of_setup(setup: TaskSetup, max_regions: int = MAX_REGIONS, t0: float | None = None) -> RegionMap:
    """The region map of a planner's task data (:func:`regions` after its checks; ``pmfc.plan(method="regions")``).

    ``t0`` is when the caller's clock started (the map's ``coverage.seconds``).
    """
    t0 = time.perf_counter() if t0 is None else t0
    if setup.hand is not None and setup.hand[2] is not None:
        raise PmfcValueError("a region map takes a box-bounded hand force only, not a norm bound")
    geo = _Geometry(setup)
    walk = _Walk(geo, max_regions)
    found: list[Region] = []
    ts = setup.ts
    crossed = np.flatnonzero(ts.lower > ts.upper)
    reasons: tuple[str, ...] = ()
    try:
        if crossed.size:  # as pmfc.plan says it
            reasons = ("the device cannot be used at this posture: " + "; ".join(
                ts.notes[k] if ts.notes else f"{ts.actuators[k]}: {ts.lower[k]:.4g} N > {ts.upper[k]:.4g} N"
                for k in crossed),)
        else:
            walk.run(walk.start(setup.nominal))
    except _NoRegion:
        reasons = ("no device command leaves the wearer a torque the muscles can make at this posture",)
    M, K, _ = geo.sizes
    for states in walk.cells:
        walk.lps += 1
        got = geo.margin(states, strict=False, slack=False)
        if got is None:
            continue
        t, x = got
        N = geo.Hs.shape[0]
        p = (x[M + N:M + N + K] * geo.p_scale) if K else np.zeros(0)
        eta = 0.5 * setup.model.specific_tension ** 2 * geo.nu_scale * x[:M]  # h = H nu, nu = nu_scale mu
        found.append(Region(readonly(states, np.int8), readonly(eta), readonly(p), max(t, 0.0)))
    coverage = Coverage("walk", True, len(geo.groups), geo.shared, len(walk.cells), walk.lps, geo.eps_torque,
                        time.perf_counter() - t0)
    return RegionMap(setup.model, setup.q.copy(), setup.tau.copy(), setup, geo, tuple(found), coverage, reasons)


@dataclass(frozen=True, eq=False)
class RegionMap:
    """The wearer's response region by region at one posture (:func:`regions`).

    Attributes
    ----------
    model : Model
        The wearer's model.
    q : ndarray, shape (M,)
        The posture [rad].
    tau_task : ndarray, shape (M,)
        The task torque [N·m].
    regions : tuple of Region
        The pieces (``len(map)`` of them; also ``map[i]`` and iteration).
    coverage : Coverage
        How completeness is established, with the walk's counts and time.
    setup : TaskSetup
        The planner's setup of this task (device torque set, balance rows, nominal state).
    reasons : tuple of str
        Why the map is empty, where it is (the device cannot be used at the posture, or no
        device command leaves a torque the muscles can make); empty otherwise.
    """

    model: Model
    q: np.ndarray
    tau_task: np.ndarray
    setup: TaskSetup = field(repr=False)
    _geo: _Geometry = field(repr=False)
    regions: tuple[Region, ...]
    coverage: Coverage
    reasons: tuple[str, ...] = ()
    #: The reachable sets asked for, by muscle indices: their per-region images are computed once.
    _reach: dict[tuple[int, ...], ReachableSet] = field(default_factory=dict, init=False, repr=False)

    def __len__(self) -> int:
        return len(self.regions)

    def __iter__(self) -> Iterator[Region]:
        return iter(self.regions)

    def __getitem__(self, i: int) -> Region:
        return self.regions[i]

    def __repr__(self) -> str:
        c = self.coverage
        n, cells = len(self), c.cells
        return (f"RegionMap({n} region{'s' if n != 1 else ''}, {self.model.n_muscles} muscles x "
                f"{self.model.n_coordinates} joints; {cells} cell{'s' if cells != 1 else ''} walked, {c.lps} LPs, "
                f"{c.seconds:.3g} s)")

    @property
    def nominal(self) -> Estimate:
        """The wearer's nominal estimate (no assist) at this posture and task torque."""
        return self.setup.nominal

    def reachable(self, muscles: str | Sequence[str]) -> ReachableSet:
        """The exact set of forces the named muscles can be made to carry together.

        Parameters
        ----------
        muscles : str or sequence of str
            One or more of the model's muscles.

        Returns
        -------
        ReachableSet
            ``.contains(targets)`` for any number of muscles; ``.intervals`` for one,
            ``.polygons`` for two.
        """
        try:
            given: tuple[Any, ...] = (muscles,) if isinstance(muscles, str) else tuple(muscles)
        except TypeError:
            given = (muscles,)
        if not all(isinstance(m, str) for m in given):
            raise PmfcTypeError(f"reachable takes a muscle name or a sequence of names, got {muscles!r:.80}")
        names: tuple[str, ...] = given
        if not names:
            raise PmfcValueError("reachable needs at least one muscle name")
        idx = []
        for n in names:
            idx.append(self.model.muscle_index(n))  # UnknownMuscleError with close names
        if len(set(idx)) != len(idx):
            raise PmfcValueError(f"reachable: a muscle is named twice in {list(names)}")
        key = tuple(idx)
        if key not in self._reach:
            self._reach[key] = ReachableSet(self, names, np.array(idx, dtype=int))
        return self._reach[key]

    def polytope(self, i: int) -> RegionPolytope:
        """Region ``i`` as a polytope in ``(eta, p)`` with its affine force map, in the model's units.

        Parameters
        ----------
        i : int
            The region's index in the map.

        Returns
        -------
        RegionPolytope
            ``map[i].eta`` and ``map[i].device_forces`` are a point of it.
        """
        n = len(self.regions)
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) or not -n <= i < n:
            raise PmfcValueError(f"i must be a region's index, an integer in 0..{n - 1}, got {i!r}" if n else
                                 f"the map has no region ({'; '.join(self.reasons) or 'none'}); got i={i!r}")
        r = self.regions[i]
        model, setup, geo = self.model, self.setup, self._geo
        A = np.asarray(setup.nominal.moment_arms)  # (M, N)
        M, N = A.shape
        G = (model.pcsa ** 2)[:, None] * A.T  # g = G eta
        free, zero, sat = r.states == FREE, r.states == ZERO, r.states == SATURATED
        lin = np.where(free[:, None], G, 0.0)
        const = np.where(sat, model.fmax, 0.0)
        E = np.zeros((M, 0)) if setup.ideal else np.asarray(setup.ts.E)
        K = E.shape[1]
        rows, rhs = [], []
        for mask, sign, level in ((free, -1.0, 0.0), (free, 1.0, 1.0), (zero, 1.0, 0.0), (sat, -1.0, -1.0)):
            j = np.flatnonzero(mask)
            rows.append(np.hstack([sign * G[j], np.zeros((len(j), K))]))
            rhs.append(level * model.fmax[j])
        joints = np.asarray(geo.rows)
        A_eq = np.hstack([A[joints] @ lin, E[joints]])
        b_eq = setup.tau[joints] - A[joints] @ const
        lo = np.concatenate([np.full(M, -np.inf), [] if setup.ideal else setup.ts.lower])
        hi = np.concatenate([np.full(M, np.inf), [] if setup.ideal else setup.ts.upper])
        return RegionPolytope(r.states, readonly(const), readonly(lin), readonly(np.vstack(rows)),
                              readonly(np.concatenate(rhs)), readonly(A_eq), readonly(b_eq), readonly(lo),
                              readonly(hi), readonly(joints))

    def known_images(self, index: np.ndarray) -> ReachableSet | None:
        """The reachable set of these muscle indices (any order) whose region images are already computed.

        None where none is: the planner then tries every region rather than paying for
        the images (a single plan); a sweep computes them once for all its points.

        Parameters
        ----------
        index : ndarray of int
            Muscle indices in the model's order.
        """
        want = sorted(int(j) for j in index)
        for key, rs in self._reach.items():
            if sorted(key) == want and rs.images_known:
                return rs
        return None


@dataclass(frozen=True, eq=False)
class ReachableSet:
    """The forces chosen muscles can be made to carry (:meth:`RegionMap.reachable`).

    The union over the map's regions of the affine image of each region's polytope: a
    union of convex polytopes in activation space (``a = f / fmax``), exact up to the
    LPs' tolerance (:data:`CONTAINS_TOL`).

    Attributes
    ----------
    map : RegionMap
        The map it answers from.
    muscles : tuple of str
        The muscles, in order.
    index : ndarray of int
        Their indices in the model's muscles.
    """

    map: RegionMap
    muscles: tuple[str, ...]
    index: np.ndarray

    def __repr__(self) -> str:
        n = len(self.map)
        return f"ReachableSet({', '.join(self.muscles)}; {n} region{'s' if n != 1 else ''})"

    def _extreme(self, states: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
        """The point of the region's image farthest along ``direction`` (activations); None if empty."""
        geo = self.map._geo
        M = geo.sizes[0]
        c = np.zeros(geo.lp.n)
        c[M + self.index] = -np.asarray(direction, dtype=float)
        x = geo.solve(states, c, strict=False, slack=False)
        return None if x is None else x[M + self.index]

    @property
    def intervals(self) -> np.ndarray:
        """For one muscle: the reachable forces as disjoint closed intervals, shape ``(n, 2)`` [N], sorted."""
        if len(self.muscles) != 1:
            raise PmfcValueError(f"intervals are for one muscle; this set has {len(self.muscles)} "
                                 f"({', '.join(self.muscles)}): use .polygons or .contains")
        return self._intervals_act() * float(self.map.model.fmax[self.index[0]])

    def _region_intervals(self) -> list[tuple[float, float]]:
        """Each region's image for one muscle: (lowest, highest) activation (a listed region is never empty)."""
        cached = self.__dict__.get("_riv")
        if cached is not None:
            return cached
        out: list[tuple[float, float]] = []
        for r in self.map.regions:
            lo = self._extreme_of_region(r.states, np.array([-1.0]))
            hi = self._extreme_of_region(r.states, np.array([1.0]))
            out.append((float(lo[0]), float(hi[0])))
        object.__setattr__(self, "_riv", out)
        return out

    @property
    def images_known(self) -> bool:
        """Whether every region's image is computed (one or two muscles, after a first use)."""
        return "_riv" in self.__dict__ or "_pg" in self.__dict__

    def regions_reaching(self, activations: np.ndarray, tol: float = CONTAINS_TOL) -> np.ndarray:
        """Which regions' images hold each point: shape ``(P, len(map))`` of bool.

        Conservative: a region whose image lies farther than ``tol`` (in activation) from
        a point is left out for it, none that holds it. For one or two muscles (their
        images are computed on the first call).

        Parameters
        ----------
        activations : ndarray, shape (P, n)
            Target activations of this set's ``n`` muscles, in order.
        tol : float
            Activation tolerance [-].
        """
        A = self._checked_activations(activations)
        tol = real(tol, "tol", "a number >= 0 [activation]")
        if not tol >= 0:  # NaN too
            raise PmfcValueError(f"tol must be a number >= 0 [activation], got {tol!r}")
        R = len(self.map.regions)
        out = np.zeros((len(A), R), dtype=bool)
        if len(self.muscles) == 1:
            for k, (lo, hi) in enumerate(self._region_intervals()):
                out[:, k] = (A[:, 0] >= lo - tol) & (A[:, 0] <= hi + tol)
            return out
        if len(self.muscles) == 2:
            for k, V in enumerate(self._polygons_act()):
                if V is not None:
                    out[:, k] = _in_polygon(V, A, tol)
            return out
        raise PmfcValueError(f"regions_reaching is for one or two muscles; this set has {len(self.muscles)}")

    def _intervals_act(self) -> np.ndarray:
        cached = self.__dict__.get("_iv")
        if cached is not None:
            return cached
        pieces = sorted(self._region_intervals())
        merged: list[list[float]] = []
        for a, b in pieces:
            if merged and a <= merged[-1][1] + CONTAINS_TOL:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        out = np.array(merged, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "_iv", out)
        return out

    @property
    def polygons(self) -> list[dict[str, np.ndarray]]:
        """For two muscles: one convex polygon per region (many overlap), counter-clockwise.

        Each is a mapping with ``"activations"`` (vertices, shape ``(n, 2)``, ``a = f /
        fmax``), ``"forces"`` [N], ``"ratios"`` (forces / nominal, NaN for a muscle whose
        nominal force is zero) and ``"states"`` (the region's states of the two muscles).
        A region whose image is a segment or a point has two or one vertices.
        """
        if len(self.muscles) != 2:
            raise PmfcValueError(f"polygons are for two muscles; this set has {len(self.muscles)} "
                                 f"({', '.join(self.muscles)}): use .intervals or .contains")
        fmax = self.map.model.fmax[self.index]
        f0 = np.asarray(self.map.nominal.forces)[self.index]
        out = []
        for r, V in zip(self.map.regions, self._polygons_act(), strict=True):
            if V is None:
                continue
            F = V * fmax
            with np.errstate(divide="ignore", invalid="ignore"):
                ratios = np.where(f0 > 0, F / np.where(f0 > 0, f0, 1.0), np.nan)
            out.append({"activations": V, "forces": readonly(F), "ratios": readonly(ratios),
                        "states": readonly(r.states[self.index].copy())})
        return out

    def _polygons_act(self) -> list[np.ndarray | None]:
        cached = self.__dict__.get("_pg")
        if cached is not None:
            return cached
        out = [None if V is None else readonly(np.asarray(V, dtype=float)) for V in
               (self._polygon(r.states) for r in self.map.regions)]
        object.__setattr__(self, "_pg", out)
        return out

    def _polygon(self, states: np.ndarray) -> np.ndarray | None:
        """The region's image in two activations: exact vertices by support-function refinement.

        Each edge of the hull of the extreme points found so far gets one LP along its
        outward normal: a point beyond it (by more than :data:`CONTAINS_TOL`) is a new
        vertex, else the edge is final. About two LPs a vertex; none for a muscle whose
        state fixes its activation (0 or 1).
        """
        st = states[self.index]
        if np.all(st != FREE):  # both at a bound: one point (the region is not empty)
            return np.where(st == SATURATED, 1.0, 0.0)[None, :]
        pts: list[np.ndarray] = []
        axes = [k for k in range(2) if st[k] == FREE]
        for k in axes:
            for sign in (1.0, -1.0):
                d = np.zeros(2)
                d[k] = sign
                pts.append(self._extreme_of_region(states, d))
        if len(axes) == 1:  # the other activation is fixed: a segment along this one
            return _hull(np.array(pts))
        final: set[tuple[float, ...]] = set()
        for _ in range(1000):
            V = _hull(np.array(pts))
            if len(V) == 1:
                return V
            edges = [(V[0], V[1]), (V[1], V[0])] if len(V) == 2 else [(V[k], V[(k + 1) % len(V)])
                                                                       for k in range(len(V))]
            todo = [(a, b) for a, b in edges if (*a, *b) not in final]
            if not todo:
                return V
            a, b = todo[0]
            e = b - a
            n = np.array([e[1], -e[0]]) / float(np.linalg.norm(e))  # outward for a counter-clockwise hull
            x = self._extreme_of_region(states, n)
            grown = _hull(np.array(pts + [x]))
            if n @ (x - a) > CONTAINS_TOL and not (len(grown) == len(V) and np.array_equal(grown, V)):
                pts.append(x)
            else:  # nothing beyond the edge (or only within the hull's rounding): the edge is final
                final.add((*a, *b))
        raise PmfcError(f"the polygon of a region ({', '.join(self.muscles)}) did not close in 1000 LPs; the "
                        "reachable set cannot be certified")

    def _extreme_of_region(self, states: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """:meth:`_extreme` of a region the map lists (never empty: an empty LP there is an error)."""
        x = self._extreme(states, direction)
        if x is None:
            raise PmfcError("a region of the map came out empty in its image's LP; the reachable set cannot be "
                            "certified")
        return x

    def boundary(self) -> list[dict[str, Any]]:
        """For two muscles: the pieces of the reachable set's boundary, each with what bounds it.

        The boundary of the union of the regions' polygons (holes included), as straight
        pieces that run with the set on their left (counter-clockwise outside, clockwise
        around holes), each lying on an edge of one region's polygon; what bounds it comes
        from that region's LP along the edge's outward normal (its binding constraints, by
        the duals; where several hold at once, those the LP's duals name): an actuator at
        a force limit, or a muscle that reaches zero, saturates, starts to pull or leaves
        saturation there. Regions whose image is a segment or a
        point have no area and add no piece. Needs ``shapely`` (extra ``plot``).

        Returns
        -------
        list of dict
            Each with ``"activations"`` (the piece's two ends, shape ``(2, 2)``),
            ``"forces"`` [N], ``"ratios"`` (NaN for a muscle whose nominal force is zero),
            ``"bound"`` (what bounds it, most binding first; empty where the duals name
            nothing), ``"label"`` (the first two of them, or ``"?"``) and ``"region"`` (the
            index of its region in the map; -1 where no region's edge holds the piece to
            ``10 x CONTAINS_TOL``, an artefact of the union's arithmetic).
        """
        if len(self.muscles) != 2:
            raise PmfcValueError(f"boundary is for two muscles; this set has {len(self.muscles)} "
                                 f"({', '.join(self.muscles)})")
        try:
            from shapely.geometry import Polygon
            from shapely.geometry.polygon import orient
            from shapely.ops import unary_union
        except ImportError as e:  # pragma: no cover - shapely comes with the plot and test extras
            raise ImportError("ReachableSet.boundary needs shapely: pip install 'pmfc[plot]'") from e
        areal = [(k, V) for k, V in enumerate(self._polygons_act()) if V is not None and len(V) >= 3]
        if not areal:
            return []
        union = unary_union([Polygon(V) for _, V in areal])
        rings = []
        for poly in getattr(union, "geoms", [union]):
            if poly.geom_type != "Polygon" or poly.is_empty:
                continue
            poly = orient(poly, 1.0)  # the set on the left of every ring: outward is to the right
            rings.append(np.asarray(poly.exterior.coords))
            # Holes thinner than the tolerance are slivers between edges that coincide up to the
            # vertices' rounding, not unreachable targets: left out.
            rings += [np.asarray(r.coords) for r in poly.interiors
                      if not Polygon(r).buffer(-10 * CONTAINS_TOL).is_empty]
        # Each region polygon's edges, for finding the one a boundary piece lies on (same direction).
        edges = [(k, V[i], V[(i + 1) % len(V)]) for k, V in areal for i in range(len(V))]
        starts = np.array([e[1] for e in edges])
        dirs = np.array([e[2] - e[1] for e in edges])
        lens = np.linalg.norm(dirs, axis=1)
        units = dirs / lens[:, None]
        geo, M = self.map._geo, self.map._geo.sizes[0]
        fmax = self.map.model.fmax[self.index]
        f0 = np.asarray(self.map.nominal.forces)[self.index]
        labels: dict[tuple[int, int], list[str]] = {}
        out: list[dict[str, Any]] = []
        tol = 10 * CONTAINS_TOL
        for ring in rings:
            for a, b in zip(ring[:-1], ring[1:], strict=True):
                d = b - a
                length = float(np.linalg.norm(d))
                if length <= tol:
                    continue
                u = d / length
                along_a, along_b = (a - starts) @ u, (b - starts) @ u
                off_a = np.abs(units[:, 0] * (a - starts)[:, 1] - units[:, 1] * (a - starts)[:, 0])
                off_b = np.abs(units[:, 0] * (b - starts)[:, 1] - units[:, 1] * (b - starts)[:, 0])
                on = np.flatnonzero((units @ u > 1.0 - 1e-9) & (off_a <= tol) & (off_b <= tol)
                                    & (np.minimum(along_a, along_b) >= -tol)
                                    & (np.maximum(along_a, along_b) <= lens + tol))
                region, bound = -1, []
                if on.size:
                    edge = int(on[0])
                    region = edges[edge][0]
                    key = (region, edge)
                    if key not in labels:
                        normal = np.array([u[1], -u[0]])
                        cost = np.zeros(geo.lp.n)
                        cost[M + self.index] = -normal
                        found = geo.binding(self.map.regions[region].states, cost)
                        # A piece along a target's own bound is that bound (the duals may name
                        # another constraint that holds there too).
                        for c, name in enumerate(self.muscles):
                            for level, what in ((0.0, "reaches zero"), (1.0, "saturates")):
                                if abs(a[c] - level) <= tol and abs(b[c] - level) <= tol:
                                    found = [f"{name} {what}"] + [x for x in found if x != f"{name} {what}"]
                        labels[key] = found
                    bound = labels[key]
                ends = np.array([a, b])
                F = ends * fmax
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratios = np.where(f0 > 0, F / np.where(f0 > 0, f0, 1.0), np.nan)
                out.append({"activations": ends, "forces": F, "ratios": ratios, "bound": bound,
                            "label": ", ".join(bound[:2]) if bound else "?", "region": region})
        return out

    def contains(self, targets: Mapping[str, Any]) -> Any:
        """Whether targets can be met: vectorised over many points.

        Parameters
        ----------
        targets : mapping
            Each of this set's muscles -> its target values, as for :func:`pmfc.sweep`:
            ratios to the nominal force (numbers or a 1-D array, or ``pmfc.Ratio``),
            ``pmfc.Force`` [N] or ``pmfc.Activation``; arrays of one length (or numbers)
            are zipped into points.

        Returns
        -------
        bool or ndarray of bool
            Per point (a bool where every value is a number): whether some device
            command makes the wearer's optimum carry those forces, within
            :data:`CONTAINS_TOL` in activation.
        """
        A, scalar = self._activations(targets)
        hit = self.contains_activations(A)
        return bool(hit[0]) if scalar else hit

    def contains_activations(self, activations: np.ndarray) -> np.ndarray:
        """:meth:`contains` for target activations given directly.

        Parameters
        ----------
        activations : ndarray, shape (P, n)
            Each point's target activations ``f / fmax`` of this set's ``n`` muscles, in order.

        Returns
        -------
        ndarray of bool, shape (P,)
        """
        A = self._checked_activations(activations)
        if len(self.muscles) == 1:
            iv = self._intervals_act()
            a = A[:, 0]
            return np.any((a[:, None] >= iv[:, 0] - CONTAINS_TOL) & (a[:, None] <= iv[:, 1] + CONTAINS_TOL), axis=1)
        if len(self.muscles) == 2:
            hit = np.zeros(len(A), dtype=bool)
            for V in self._polygons_act():
                if V is not None:
                    hit |= _in_polygon(V, A, CONTAINS_TOL)
            return hit
        return np.array([self._contains_lp(a) for a in A], dtype=bool)

    def _checked_activations(self, activations: Any) -> np.ndarray:
        """``activations`` as a finite float array of shape ``(P, n)`` (a PmfcValueError otherwise)."""
        try:
            A = np.asarray(activations, dtype=float)
        except (TypeError, ValueError):
            raise PmfcValueError(f"activations must be numbers, shape (P, {len(self.muscles)}); got "
                                 f"{type(activations).__name__}") from None
        if A.ndim != 2 or A.shape[1] != len(self.muscles):
            raise PmfcValueError(f"activations must have shape (P, {len(self.muscles)}) for {list(self.muscles)}, "
                                 f"got {A.shape}")
        bad = np.flatnonzero(~np.isfinite(A).all(axis=1))
        if bad.size:
            raise PmfcValueError(f"activations must be finite; point {int(bad[0])} is {A[bad[0]].tolist()}")
        return A

    def _contains_lp(self, a: np.ndarray) -> bool:
        """One point against every region (an LP each, until one holds): three or more muscles."""
        geo = self.map._geo
        zero = np.zeros(geo.lp.n)
        for r in self.map.regions:
            st = r.states[self.index]
            if np.any((st == ZERO) & (np.abs(a) > CONTAINS_TOL)) or np.any(
                    (st == SATURATED) & (np.abs(a - 1.0) > CONTAINS_TOL)):
                continue
            fix = {int(j): float(v) for j, v, s in zip(self.index, a, st, strict=True) if s == FREE}
            if geo.solve(r.states, zero, strict=False, slack=False, fix=fix) is not None:
                return True
        return False

    def _activations(self, targets: Mapping[str, Any]) -> tuple[np.ndarray, bool]:
        """The points' activations, shape ``(P, |T|)``, and whether every value was a number."""
        if not isinstance(targets, Mapping):
            raise TargetError("contains takes a mapping of muscle name -> target values (ratios, pmfc.Force or "
                              "pmfc.Activation)")
        specs = target_specs(self.map.model, targets)
        names = [s.muscle for s in specs]
        if sorted(names) != sorted(self.muscles):
            raise TargetError(f"contains needs a target for each of {list(self.muscles)} and no other; got "
                              f"{names}")
        by = {s.muscle: s for s in specs}
        lengths = {len(by[m].values) for m in self.muscles if not by[m].scalar}
        if len(lengths) > 1:
            raise TargetError(f"contains zips the target arrays into points; they have lengths {sorted(lengths)}")
        P = lengths.pop() if lengths else 1
        fmax = self.map.model.fmax
        f0 = np.asarray(self.map.nominal.forces)
        cols = []
        for m, j in zip(self.muscles, self.index, strict=True):
            s = by[m]
            v = np.broadcast_to(s.values, (P,))
            if s.kind == "gamma":
                if f0[j] <= 1e-6 * fmax[j]:
                    raise TargetError(f"{m!r} carries no force in the nominal state (f0 = {f0[j]:.3g} N), so a ratio "
                                      "of it means nothing; give pmfc.Force or pmfc.Activation there")
                cols.append(v * f0[j] / fmax[j])
            elif s.kind == "force":
                cols.append(v / fmax[j])
            else:
                cols.append(np.asarray(v, dtype=float))
        return np.column_stack(cols), all(by[m].scalar for m in self.muscles)


def _hull(P: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain), near-duplicates merged."""
    P = np.unique(np.round(P / CONTAINS_TOL) * CONTAINS_TOL, axis=0) if len(P) else P
    if len(P) <= 2:
        return P
    pts = sorted(map(tuple, P))

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= CONTAINS_TOL ** 2:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= CONTAINS_TOL ** 2:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _in_polygon(V: np.ndarray, X: np.ndarray, tol: float) -> np.ndarray:
    """Whether points ``X`` (P, 2) lie within ``tol`` of the convex polygon (or segment, point) ``V``."""
    if len(V) == 1:
        return np.max(np.abs(X - V[0]), axis=1) <= tol
    if len(V) == 2:
        a, b = V
        e = b - a
        L2 = float(e @ e)
        s = np.clip(((X - a) @ e) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(X))
        d = X - (a + s[:, None] * e)
        return np.linalg.norm(d, axis=1) <= tol
    inside = np.ones(len(X), dtype=bool)
    for k in range(len(V)):
        a, b = V[k], V[(k + 1) % len(V)]
        e = b - a
        n = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        inside &= (X - a) @ n <= tol
    return inside
