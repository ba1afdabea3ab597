r"""Whether bounded device forces can make the wearer's optimum hit the targets: a proof either way.

:func:`decide` answers the planner's question for a device with finite force bounds by a
branch and bound over the *wearer's torque* (:class:`TorqueSearch`), whose bounds of the
gap ``f(a) - m(Z^T B a)`` tighten quadratically with a box's size: "infeasible" when
every box is pruned (a proof), "feasible" with a pattern that is a plan, or "undecided"
at its box limit (the pattern search then decides). A batch replays the last proof's
:class:`SplitTree`. The method, its bounds and why they are sound: ``docs/planning.md``.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._common import FREE, SATURATED, ZERO
from ..solvers.highs import solve_lp
from ..solvers.layout import clarabel_qp, daqp_solve
from ..solvers.lp import lp_feasible, lp_verdict, point_exists

#: The name this module gave ``SATURATED`` (:class:`pmfc._common.MuscleState`) before the states had one home.
SAT = SATURATED
_REG = 1e-10  # proximal weight on the variables the bound's QP leaves flat (DAQP needs it)
_ACT_TOL = 1e-9  # an activation this close to 0 or 1 is at the bound
_REGION_TOL = 1e-10  # slack of a pattern's region test at a box's vertices
_SIGNS = np.array([[1.0], [-1.0]])  # both sign conventions of a solver's multipliers, as rows
_amax = np.maximum.reduce  # the largest entry of a non-empty array: one ufunc call, without np.max's wrapper
_INTERIOR = 1e-7  # margin of a region test that lets an exact box be pruned on its LP
_REPLAY_MARGIN = 1e-7  # a replayed split is taken unexamined where the box's bound was below -1e-7 of the scale
_MAX_TIGHTEN = 200  # boxes shrunk to their balance (vertices outside m's domain) before "undecided"


@dataclass(frozen=True)
class Decision:
    """The verdict of :func:`decide`.

    Attributes
    ----------
    verdict : str
        ``"feasible"``, ``"infeasible"`` or ``"undecided"``.
    pattern : numpy.ndarray or None
        ``(N,)`` muscle states (ZERO -1, FREE 0, SATURATED 1) of a reachable wearer's answer,
        with ``"feasible"``.
    boxes : int
        Boxes of ``s`` examined (bounded, shrunk to their balance, found empty, or decided
        by their pattern's LP).
    exact_boxes : int
        Boxes where one pattern held at every vertex (searched for a plan by one LP).
    replayed : int
        Boxes split as an earlier search split them, without being examined (``replay``).
    tree : SplitTree or None
        This search's splits, for the next frame's search to replay.
    root_bound : float
        The root box's lower bound of the gap ``f(a) - m(Z^T B a)``, relative to the gap's
        scale (NaN where no box was bounded).
    least_gap : float
        The least gap met at the points of the bound QPs of the boxes that were not pruned,
        relative to the gap's scale (up to the solvers' tolerances; ``inf`` where there
        was none): an upper bound of the gap's minimum over the balance. A proof's
        bounds, all positive, err by less than this at the box holding that minimum, so
        ``root_bound`` against ``least_gap`` tells how far they had to tighten.
    """

    verdict: str
    pattern: np.ndarray | None
    boxes: int
    exact_boxes: int
    replayed: int = 0
    tree: SplitTree | None = None
    root_bound: float = float("nan")
    least_gap: float = float("inf")


@dataclass(frozen=True)
class SplitTree:
    """The splits of one torque search, which the next frame's search may replay (:func:`decide`).

    A box is named by its path from the root box: one entry per split above it, 0 for
    the upper half and 1 for the lower one. Every split halves its box along one edge,
    so the tree fits any root box: the next frame's, from its own balance.

    Attributes
    ----------
    W : numpy.ndarray
        ``(D, r)`` the basis of the box coordinates ``t`` the splits are in.
    splits : dict
        Path of each box that was split -> the edge (coordinate of ``t``) it was halved along.
    active : dict
        Path of each bounded box -> DAQP's states of its bound QP's box rows (a warm start).
    bounds : dict
        Path of each bounded box -> its lower bound of the gap, relative to the gap's scale.
    lo, hi : numpy.ndarray
        ``(r,)`` the root box.
    tau, alpha : numpy.ndarray
        The search's task torque and target activations.
    sizes : tuple of int
        ``(N, K, J)``: muscles, actuator variables and joints of the search's problem.
    proof : bool
        Whether the search ended "infeasible" (only such a tree is replayed: a feasible
        search's stops where it met its plan).
    size : int
        Boxes in the tree (examined or replayed).
    fresh : int
        Boxes examined by the first search of this chain of replays.
    """

    W: np.ndarray
    splits: dict[tuple[int, ...], int]
    active: dict[tuple[int, ...], np.ndarray]
    bounds: dict[tuple[int, ...], float]
    lo: np.ndarray
    hi: np.ndarray
    tau: np.ndarray
    alpha: np.ndarray
    sizes: tuple[int, int, int]
    proof: bool
    size: int
    fresh: int

    def fits(self, sizes: tuple[int, int, int], W: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray,
             alpha: np.ndarray) -> bool:
        """Whether a search in coordinates ``W`` from the root box ``[lo, hi]`` should replay this tree.

        Only a proof's tree, and only a close problem's, helps (another task's may be far
        finer than this one needs): the same sizes, the coordinates within 0.1 entry by
        entry, each end of the root box within 0.1 of this one's width along each edge,
        the task torque within 10 % (in norm) and each target activation within 10 % of
        the largest; and the tree at most 1.5 times its chain's first search's (a tree
        coarsens only where its bounds rise past -1e-7: a chain whose problems grow harder
        refreshes it now and then).

        Parameters
        ----------
        sizes : tuple of int
            ``(N, K, J)`` of the search's problem.
        W : numpy.ndarray
            ``(D, r)`` the search's box coordinates.
        lo, hi : numpy.ndarray
            ``(r,)`` its root box.
        tau : numpy.ndarray
            ``(J,)`` its task torque [N·m].
        alpha : numpy.ndarray
            Its target activations.

        Returns
        -------
        bool
        """
        if (not self.proof or self.sizes != sizes or self.W.shape != W.shape or self.alpha.shape != alpha.shape
                or self.tau.shape != tau.shape or not np.isfinite(W).all()
                or not np.abs(self.W - W).max(initial=0.0) <= 0.1):
            return False
        slack = 0.1 * (self.hi - self.lo)
        near = bool(np.all(np.abs(lo - self.lo) <= slack) and np.all(np.abs(hi - self.hi) <= slack)
                    and np.linalg.norm(tau - self.tau) <= 0.1 * np.linalg.norm(self.tau)
                    and np.abs(alpha - self.alpha).max(initial=0.0) <= 0.1 * np.abs(self.alpha).max(initial=0.0))
        return near and self.size <= 1.5 * self.fresh


class TorqueSearch:
    """The torque-space branch and bound's data and its bounds for one problem (:func:`decide` runs it).

    Built from the planner's scaled problem (the arguments of :func:`decide`); it gives
    ``f``, the value function ``m`` (:meth:`m`), the root box, each box's lower bound of
    the gap and a pattern's affine law and balance test.
    """

    def __init__(self, B: np.ndarray, c: np.ndarray, nu_p: np.ndarray, Z: np.ndarray, E: np.ndarray,
                 p_lo: np.ndarray, p_hi: np.ndarray, tau: np.ndarray, idx: np.ndarray, alpha: np.ndarray):
        self.B, self.c, self.Z, self.E = B, c, Z, E
        # Targets at zero or saturated (alpha at 0 or 1) are held by their rows a_j = alpha_j
        # alone: the multipliers L are those of the free targets (Z, nu_p).
        self.fixed_state = (alpha <= _ACT_TOL) | (alpha >= 1.0 - _ACT_TOL)
        alpha = np.where(alpha <= _ACT_TOL, 0.0, np.where(alpha >= 1.0 - _ACT_TOL, 1.0, alpha))
        self.p_lo, self.p_hi, self.tau, self.idx, self.alpha = p_lo, p_hi, tau, idx, alpha
        self.N, self.K, self.D = B.shape[1], E.shape[1], Z.shape[1]
        self.g = B.T @ nu_p  # f(a) = sum c a^2 - g^T a
        self.BZ = B.T @ Z  # (N, D): s = BZ^T a
        # The balance keeps s = Z^T (tau - E p) in an affine set of dimension r = rank(Z^T E):
        # s = s_tau + W t with W orthonormal. The boxes live in t.
        U_, sv, _ = np.linalg.svd(Z.T @ E, full_matrices=False) if self.D else (np.zeros((0, 0)), np.zeros(0), None)
        self.r = int(np.sum(sv > 1e-12 * max(1.0, float(sv.max(initial=0.0)))))
        self.W = U_[:, :self.r]
        zt = Z.T @ tau
        self.s_tau = zt - self.W @ (self.W.T @ zt)
        # m's least curvature: every pattern's Hessian is (X_F^T X_F)^-1 >= (X^T X)^-1 = G, with
        # X = (2C)^-1/2 BZ; f(a) - q(BZ^T a) has the Hessian S (I - Q Q^T) S >= 0 (S = (2C)^1/2, X = Q R).
        S_ = np.sqrt(2.0 * c)
        X = self.BZ / S_[:, None]
        self.G = np.zeros((self.D, self.D))
        self.P_a = np.diag(2.0 * c)
        self.R: np.ndarray | None = None
        self.Rit = np.zeros((0, 0))  # R^-T (formed once by triangular solves): q(v) = |R^-T v|^2 / 2
        if self.D:
            Q_, R_ = np.linalg.qr(X)
            sv = np.linalg.svd(R_, compute_uv=False)
            # q(v) through the explicit R^-T: ~cond^2 eps relative a priori (measured ~1e-11 at
            # cond 1e5), far below the pruning tolerance.
            if sv.min() > 1e-5 * sv.max():
                self.R = R_
                self.Rit = _forward(R_, np.eye(self.D))
                Ri = np.linalg.inv(R_)
                self.G = Ri @ Ri.T  # for the split rule only
                SQ = S_[:, None] * Q_
                self.P_a = self.P_a - SQ @ SQ.T
        self.scale = 1.0 + float(np.sum(c)) + float(np.abs(self.g).sum())  # bounds |f| on the box
        self.cache: dict[bytes, tuple[float, np.ndarray | None]] = {}
        self._m_data: tuple[np.ndarray, ...] | None = None
        self._m_sense = np.zeros(0, dtype=np.intc)  # DAQP's states of m's rows: the next solve's start
        self._m_warm = False  # whether _m_sense holds an earlier solve's active set
        self._laws: dict[bytes, dict[str, Any] | None] = {}
        self.tried: set[bytes] = set()
        self.last_active: np.ndarray | None = None
        self._bound_cache: dict[int, tuple[np.ndarray, ...]] = {}
        self._q_head = np.concatenate([-self.g, np.zeros(self.K)])  # the bound QP's linear term on [a, p]

    def f(self, a: np.ndarray) -> float:
        """``f(a) = sum_k c_k a_k^2 - nu_p^T B a`` (the wearer's cost less the fixed multiplier's work)."""
        return float(self.c @ a**2 - self.g @ a)

    # -- m(s): the wearer's least cost with the Z-part of the torque fixed ---------------
    def m(self, s: np.ndarray) -> tuple[float, np.ndarray | None]:
        """``(upper bound of m(s), its minimiser)``; ``(inf, None)`` outside m's domain or unsolved."""
        key = s.tobytes()  # s: a float array (a box's vertex, or BZ^T a)
        if key in self.cache:
            return self.cache[key]
        N = self.N
        if self.D == 0:  # no equality: the box QP is separable
            a = np.clip(self.g / (2.0 * self.c), 0.0, 1.0)
            self.cache[key] = (self.f(a), a)
            return self.cache[key]
        # DAQP called directly (the same problem qpsolvers would pass it, without its per-call
        # set-up): box rows 0 <= a <= 1, then the D equality rows Z^T B a = s. Each solve
        # starts from the last one's active set (the vertices asked for in turn are a box's:
        # neighbours); the QP is strictly convex, so the start changes the work, not the answer.
        if self._m_data is None:
            self._m_data = (np.diag(2.0 * self.c), -self.g, np.ascontiguousarray(self.BZ.T),
                            np.concatenate([np.ones(N), np.zeros(self.D)]),
                            np.concatenate([np.zeros(N), np.full(self.D, -1e30)]))
            self._m_sense = np.concatenate([np.zeros(N, dtype=np.intc), np.full(self.D, 5, dtype=np.intc)])
        Hm, fm, Am, upper, blower = self._m_data
        bupper = upper.copy()
        bupper[N:] = s
        out: tuple[float, np.ndarray | None] = (np.inf, None)
        sense = self._m_sense.copy()
        warm = self._m_warm
        # Each check below is one ufunc call (np.clip and the reductions' wrappers cost more
        # than the arithmetic at these sizes).
        tol = 1e-11 * (1.0 + _amax(np.abs(s)))
        while True:
            # No answer (exitflag 0 where DAQP raised): no value, the box is split, never pruned on it.
            x, _, exitflag, info = daqp_solve(Hm, fm, Am, bupper, blower, sense, primal_tol=1e-11)
            if exitflag > 0:
                a = np.minimum(np.maximum(x, 0.0), 1.0)
                # An upper bound of m(s) only at a point that makes s (to rounding): else no value.
                if _amax(np.abs(Am @ a - s)) <= tol:
                    out = (self.f(a), a)
                    lam = info["lam"][:N]
                    nxt = self._m_sense[:N]  # the box rows' states for the next solve (the equalities stay 5)
                    nxt[:] = 0
                    nxt[lam > 0] = 1
                    nxt[lam < 0] = 3
                    self._m_warm = True
            if out[1] is not None or not warm:
                break
            warm = False  # no value from the warm start: a cold one
            sense = self._m_sense.copy()
            sense[:N] = 0
        self.cache[key] = out
        return out

    # -- the root box ----------------------------------------------------------------------
    def balance_system(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, b, lb, ub)`` of the balance in ``x = [a, p]``: ``B a + E p = tau``, ``a_T = alpha``, boxes."""
        N, K, T = self.N, self.K, len(self.idx)
        A = np.zeros((self.B.shape[0] + T, N + K))
        A[:self.B.shape[0], :N] = self.B
        A[:self.B.shape[0], N:] = self.E
        A[self.B.shape[0] + np.arange(T), self.idx] = 1.0
        b = np.concatenate([self.tau, self.alpha])
        return A, b, np.concatenate([np.zeros(N), self.p_lo]), np.concatenate([np.ones(N), self.p_hi])

    def root_box(self) -> tuple[np.ndarray, np.ndarray] | str:
        """Bounds of ``t`` over the balance with free activations; "infeasible" / "undecided"."""
        if self.r == 0:  # no t at all: one feasibility LP
            verdict = lp_verdict(*self.balance_system())
            return "infeasible" if verdict is False else "undecided" if verdict is None else (np.zeros(0), np.zeros(0))
        return self.tighten(None, None)

    def tighten(self, lo: np.ndarray | None, hi: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | str:
        """The bounding box of ``t`` over the balance (within ``[lo, hi]`` when given): 2 r LPs."""
        A, b, lb, ub = self.balance_system()
        BW = self.BZ @ self.W  # t = W^T (s - s_tau) = BW^T a, as W^T s_tau = 0
        rows = np.hstack([BW.T, np.zeros((self.r, self.K))])
        G = hh = None
        if lo is not None and hi is not None:
            G, hh = np.vstack([rows, -rows]), np.concatenate([hi, -lo])
        # Emptiness is decided once, by the scaled feasibility LP (an optimisation LP's
        # "infeasible" under presolve is not trusted); the bounds are widened past HiGHS's
        # default 1e-7 tolerances so that no point of the balance falls outside.
        verdict = lp_verdict(A, b, lb, ub, G, hh)
        if verdict is False:
            return "infeasible"
        if verdict is None:
            return "undecided"
        out_lo, out_hi = np.zeros(self.r), np.zeros(self.r)
        for i in range(self.r):
            for sign, out in ((1.0, out_lo), (-1.0, out_hi)):
                res = solve_lp(sign * rows[i], lb, ub, A_ub=G, b_ub=hh, A_eq=A, b_eq=b)
                if res.status != "optimal" or res.fun is None:
                    return "undecided"
                v = sign * res.fun
                out[i] = v - 1e-6 * (1.0 + abs(v)) * sign
        if lo is not None and hi is not None:
            out_lo, out_hi = np.maximum(out_lo, lo), np.minimum(out_hi, hi)
        return out_lo, out_hi

    # -- bounds ----------------------------------------------------------------------------
    def _bound_data(self, nV: int) -> tuple[np.ndarray, ...]:
        """The parts of :meth:`lower_bound`'s QP in ``x = [a, p, lambda]`` that do not depend on the box.

        ``(P0, P, A, b, lb, ub, bupper, blower, sense)`` for boxes of ``nV`` vertices: the
        objective's Hessian without and with the proximal term, the equality rows with the
        vertices' block left zero, their right-hand side, the bounds, and DAQP's form of the
        rows (box rows, then equalities). Callers copy ``A`` and ``sense`` before filling them.
        """
        data = self._bound_cache.get(nV)
        if data is None:
            B, E, N, K, D = self.B, self.E, self.N, self.K, self.D
            n = N + K + nV
            J, T = B.shape[0], len(self.idx)
            P0 = np.zeros((n, n))
            P0[:N, :N] = self.P_a
            A = np.zeros((J + T + D + 1, n))
            A[:J, :N], A[:J, N:N + K] = B, E
            A[J + np.arange(T), self.idx] = 1.0
            A[J + T:J + T + D, :N] = self.BZ.T
            A[-1, N + K:] = 1.0
            b = np.concatenate([self.tau, self.alpha, np.zeros(D), [1.0]])
            lb = np.concatenate([np.zeros(N), self.p_lo, np.zeros(nV)])
            ub = np.concatenate([np.ones(N), self.p_hi, np.ones(nV)])
            sense = np.concatenate([np.zeros(n, dtype=np.intc), np.full(len(b), 5, dtype=np.intc)])
            data = (P0, P0 + _REG * np.eye(n), A, b, lb, ub, np.concatenate([ub, b]),
                    np.concatenate([lb, np.full(len(b), -1e30)]), sense)
            self._bound_cache[nV] = data
        return data

    def lower_bound(self, V: np.ndarray, mv: np.ndarray,
                    warm: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
        """A valid lower bound of ``f(a) - m(s)`` on the box with vertices ``V``, and the QP's ``a``.

        ``warm`` (DAQP's sense flags of the box rows) starts the QP from a parent box's
        active set; its active set is left in ``last_active``.

        ``m = q + (m - q)`` with ``q(s) = s^T G s / 2`` its least curvature; ``m - q`` is
        convex and lies below the concave envelope of its vertex values (weights
        ``lambda``), while ``f(a) - q(Z^T B a)`` stays convex. ``(inf, None)`` when the box
        holds no point of the balance (HiGHS's verdict).
        """
        N, K, D = self.N, self.K, self.D
        nV = len(V)
        n = N + K + nV
        J, T = self.B.shape[0], len(self.idx)
        P0, P, A0, b, lb, ub, bupper, blower, sense0 = self._bound_data(nV)
        if self.R is not None:  # q(v) = |R^-T v|^2 / 2
            Y = V @ self.Rit.T
            rv = mv - 0.5 * (Y * Y).sum(axis=1)
        else:
            rv = mv
        q = np.concatenate((self._q_head, -rv))
        A = A0.copy()
        A[J + T:J + T + D, N + K:] = -V.T
        # DAQP first (called directly: box rows, then the equality rows); where it finds no
        # point, HiGHS's LP says whether the box is empty (pruned) and, where it is not, the
        # interior-point Clarabel tries (the bound below holds for any point and
        # multipliers: an inexact solve costs tightness only).
        found: tuple[np.ndarray, np.ndarray] | None = None
        sense = sense0.copy()
        if warm is not None:
            sense[:n] = warm
        x_, _, exitflag, info = daqp_solve(P, q, A, bupper, blower, sense)
        if info is not None and exitflag <= 0 and warm is not None:  # a cold start before Clarabel
            sense[:n] = 0
            x2, _, flag2, info2 = daqp_solve(P, q, A, bupper, blower, sense)
            if info2 is not None:  # where the cold start raised, the warm start's exit flag stands
                x_, exitflag, info = x2, flag2, info2
        if exitflag > 0:
            lam = info["lam"]
            found = (x_, lam[n:])
            active = np.zeros(n, dtype=np.intc)  # DAQP's states: 1 at the upper bound, 3 at the lower
            active[lam[:n] > 0] = 1
            active[lam[:n] < 0] = 3
            self.last_active = active
        lp_checked = False
        if found is None and exitflag == -1:  # DAQP: no point; an empty box is HiGHS's call, before Clarabel
            if not lp_feasible(A, b, lb, ub):
                return np.inf, None
            lp_checked = True
        if found is None:
            found = clarabel_qp(P, q, A, b, lb, ub)
        if found is None:
            if not lp_checked and not lp_feasible(A, b, lb, ub):
                return np.inf, None
            return -np.inf, None
        # The objective phi (with P0, no proximal term) is convex: for every x of the box with
        # A x = b and any multipliers y,
        #   phi(x) >= phi(x^) + (grad phi(x^) + A^T y)^T (x - x^) - y^T (b - A x^),
        # and the linear term's least value over the box is a sum of endpoint minima.
        x = np.minimum(np.maximum(found[0], lb), ub)
        y = found[1]
        Px = P0 @ x
        phi = float(0.5 * x @ Px + q @ x)
        ry = float(y @ (b - A @ x))
        # Either sign convention of the multipliers (rows +1, -1): both bounds are valid.
        d = (Px + q) + _SIGNS * (A.T @ y)
        lin = np.minimum(d * (lb - x), d * (ub - x)).sum(axis=1)
        return max(phi + float(lin[0]) - ry, phi + float(lin[1]) + ry), x[:N]

    # -- one pattern ------------------------------------------------------------------------
    def affine(self, pattern: np.ndarray) -> dict[str, Any] | None:
        """The wearer's answer ``h(s) = Hs s + h0`` inside the region of one pattern (None if degenerate)."""
        key = pattern.tobytes()
        if key in self._laws:
            return self._laws[key]
        free, sat, zero = pattern == FREE, pattern == SATURATED, pattern == ZERO
        BZf = self.BZ[free]
        K_f = (BZf.T / (2.0 * self.c[free])) @ BZf  # (D, D)
        law: dict[str, Any] | None = None
        # numpy's matrix_rank test (singular values above the largest times D eps), inline.
        sv = np.linalg.svd(K_f, compute_uv=False) if self.D else np.zeros(0)
        if not self.D or bool((sv > sv[0] * self.D * np.finfo(float).eps).all()):
            Ki = np.linalg.inv(K_f) if self.D else np.zeros((0, 0))
            # s = BZ_sat^T 1 + BZ_f^T (2 C_f)^-1 (g_f + BZ_f y)  =>  y = Ki (s - s0)
            s0 = self.BZ[sat].sum(axis=0) + BZf.T @ (self.g[free] / (2.0 * self.c[free]))
            Hs = (self.BZ @ Ki) / (2.0 * self.c)[:, None]
            h0 = (self.g - self.BZ @ (Ki @ s0)) / (2.0 * self.c)
            law = {"pattern": pattern, "curvature": self.W.T @ (Ki - self.G) @ self.W,  # of m - q, in t
                   "free": free, "sat": sat, "zero": zero, "Hs": Hs, "h0": h0,
                   "As": np.where(free[:, None], Hs, 0.0), "a0": np.where(free, h0, np.where(sat, 1.0, 0.0))}
        self._laws[key] = law
        return law

    @staticmethod
    def covers(law: dict[str, Any], V: np.ndarray) -> bool:
        """Whether the pattern's region holds every vertex of a box (then the whole box: it is convex)."""
        h = V @ law["Hs"].T + law["h0"]
        free, zero, sat = law["free"], law["zero"], law["sat"]
        return bool(np.all(h[:, free] >= -_REGION_TOL) and np.all(h[:, free] <= 1.0 + _REGION_TOL)
                    and np.all(h[:, zero] <= _REGION_TOL) and np.all(h[:, sat] >= 1.0 - _REGION_TOL))

    @staticmethod
    def inside(law: dict[str, Any], V: np.ndarray, A: np.ndarray) -> bool:
        """Whether the pattern's region holds every vertex with a margin, its law agreeing with the minimisers ``A``.

        Then the box lies inside the region (it is convex) by far more than rounding, and
        the wearer's answer on the box is the law's: the box holds a plan iff the
        pattern's LP finds one in it.
        """
        h = V @ law["Hs"].T + law["h0"]
        free, zero, sat = law["free"], law["zero"], law["sat"]
        a = np.where(free, h, np.where(sat, 1.0, 0.0))
        return bool(np.all(h[:, free] >= _INTERIOR) and np.all(h[:, free] <= 1.0 - _INTERIOR)
                    and np.all(h[:, zero] <= -_INTERIOR) and np.all(h[:, sat] >= 1.0 + _INTERIOR)
                    and np.abs(a - A).max(initial=0.0) <= 1e-9)

    def points(self, T: np.ndarray) -> np.ndarray:
        """``s = s_tau + W t`` for the rows of ``T``."""
        return self.s_tau + T @ self.W.T

    def balances(self, pattern: np.ndarray, lo: np.ndarray | None = None, hi: np.ndarray | None = None,
                 quick: bool = False) -> bool:
        """Whether the wearer's answer in one pattern balances somewhere (with ``t`` in ``[lo, hi]`` if given).

        An LP in the free multipliers and the actuators, ``x = [y, p]``, built from the
        data alone (no inverse, so a pattern with a singular ``K_F`` is as good as any):
        with ``h(y) = (g + BZ y) / 2c`` each muscle's activation is ``h`` (free), 0 or 1,
        its state's inequalities hold, ``B a(y) + E p = tau``, and ``lo <= BW^T a(y) <= hi``.
        The targets take their own states; free targets need no row (``BZ_T = 0``:
        ``h_T = alpha_T`` for every ``y``). True only on HiGHS's verdict that a point exists:
        the pattern is then a plan. With ``quick`` (a guess, whose "no" prunes nothing) DAQP's
        least-norm point answers first: where it finds none meeting every row to 1e-9 the
        answer is "no" without HiGHS, and its "yes" is HiGHS's to confirm.
        """
        pat = pattern.astype(np.int8).copy()
        pat[self.idx] = np.where(self.fixed_state, np.where(self.alpha >= 0.5, SATURATED, ZERO), FREE)
        free, zero, sat = pat == FREE, pat == ZERO, pat == SATURATED
        rows = free.copy()  # the free muscles' rows 0 <= h_j <= 1, free targets left out (constants)
        rows[self.idx[~self.fixed_state]] = False
        hY, h0 = self.BZ / (2.0 * self.c)[:, None], self.g / (2.0 * self.c)
        Af = np.where(free[:, None], hY, 0.0)  # a(y) = Af y + af
        af = np.where(free, h0, np.where(sat, 1.0, 0.0))
        K = self.K
        A = np.hstack([self.B @ Af, self.E])
        b = self.tau - self.B @ af
        Gy = [hY[rows], -hY[rows], hY[zero], -hY[sat]]
        hh = [1.0 - h0[rows], h0[rows], -h0[zero], h0[sat] - 1.0]
        if lo is not None and hi is not None and self.r:
            BW = self.BZ @ self.W
            T_ = BW.T @ Af  # t(y) = T_ y + t0
            t0 = BW.T @ af
            Gy += [T_, -T_]
            hh += [hi - t0, t0 - lo]
        Gs = np.vstack(Gy)
        G = np.hstack([Gs, np.zeros((len(Gs), K))])
        lb = np.concatenate([np.full(self.D, -np.inf), self.p_lo])
        ub = np.concatenate([np.full(self.D, np.inf), self.p_hi])
        h = np.concatenate(hh)
        if quick and not point_exists(A, b, lb, ub, G, h):
            return False
        return lp_verdict(A, b, lb, ub, G, h) is True


def _forward(R: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``R^-T V`` for an upper-triangular ``R`` by forward substitution (as LAPACK's trsm).

    ``R`` is small (D <= J): a loop over its rows. A search forms ``R^-T`` once with it.
    """
    X = np.empty_like(V, dtype=float)
    for i in range(R.shape[0]):
        X[i] = (V[i] - R[:i, i] @ X[:i]) / R[i, i]
    return X


def activation_pattern(a: np.ndarray) -> np.ndarray:
    """Each activation's state: ZERO (-1) within 1e-9 of 0, SATURATED (1) within 1e-9 of 1, else FREE (0)."""
    return (a >= 1.0 - _ACT_TOL).astype(np.int8) - (a <= _ACT_TOL)


def decide(B: np.ndarray, c: np.ndarray, nu_p: np.ndarray, Z: np.ndarray, E: np.ndarray, p_lo: np.ndarray,
           p_hi: np.ndarray, tau: np.ndarray, idx: np.ndarray, alpha: np.ndarray, *,
           max_boxes: int = 20_000, replay: SplitTree | None = None) -> Decision:
    r"""Decide whether the targets are reachable (the method: ``docs/planning.md``).

    Parameters
    ----------
    B : numpy.ndarray
        ``(J, N)`` scaled moment arms ``A diag(fmax)`` [N·m per unit activation].
    c : numpy.ndarray
        ``(N,)`` weights of the wearer's cost ``sum c_k a_k^2`` (``(fmax / (sigma PCSA))^2``).
    nu_p : numpy.ndarray
        ``(J,)`` the least-norm multiplier meeting the free targets (orthogonal to ``Z``).
    Z : numpy.ndarray
        ``(J, D)`` orthonormal basis of the multipliers the targets leave free.
    E : numpy.ndarray
        ``(J, K)`` device torque per unit of its (scaled) actuator variables.
    p_lo, p_hi : numpy.ndarray
        ``(K,)`` finite bounds of the actuator variables.
    tau : numpy.ndarray
        ``(J,)`` task torque [N·m].
    idx : numpy.ndarray
        Target muscles' indices. Free targets (``0 < alpha < 1``) define ``nu_p`` and
        ``Z``; a target at zero or saturated (``alpha`` within 1e-9 of 0 or 1) is held by
        the constraint ``a_j = alpha_j`` alone (the wearer's optimum then has it there).
    alpha : numpy.ndarray
        Their target activations.
    max_boxes : int
        Boxes examined before the verdict is "undecided".
    replay : SplitTree, optional
        An earlier proof's splits (the previous frame's :attr:`Decision.tree`): a box
        below the root that it halved where its bound was below -1e-7 of the gap's scale
        (or had none: its vertices left m's domain) is halved along the same edge without
        being examined; the root, the other boxes it halved (which the change may let
        prune: the tree coarsens) and the boxes it left whole are examined as usual, from
        that search's warm starts, and halved along its edges. Any splitting leaves the
        verdict sound (every box that ends the search is pruned on its own bound, or
        holds a plan); a close problem (the next frame of a motion) then skips the boxes
        that would be split again (0.44 of the trajectory benchmark's boxes). Ignored
        unless the tree fits this search (:meth:`SplitTree.fits`).

    Returns
    -------
    Decision
    """
    S = TorqueSearch(B, c, nu_p, Z, E, p_lo, p_hi, tau, np.asarray(idx, dtype=int), np.asarray(alpha, dtype=float))
    root = S.root_box()
    if root == "infeasible":
        return Decision("infeasible", None, 0, 0)
    if isinstance(root, str):
        return Decision("undecided", None, 0, 0)
    return _BoxSearch(S, root[0], root[1], replay).run(max_boxes)


#: A heap entry of :class:`_BoxSearch`: (parent's bound, order, lo, hi, tight, the box's path in the tree).
_Box = tuple[float, int, np.ndarray, np.ndarray, bool, tuple[int, ...]]


class _BoxSearch:
    """One :func:`decide` run: the heap of boxes, the split tree it records, its counters.

    Best first: the box whose parent's bound is least (a plan, where there is one, lies in
    boxes whose bound is <= 0); an infeasible verdict needs every box pruned whatever the
    order. A box is replayed (halved unexamined along the earlier proof's edge), pruned on
    its bound, decided by its one pattern's LP, or halved.
    """

    def __init__(self, S: TorqueSearch, lo0: np.ndarray, hi0: np.ndarray, replay: SplitTree | None) -> None:
        self.S, self.lo0, self.hi0 = S, lo0, hi0
        self.width0 = np.where(hi0 - lo0 > 0, hi0 - lo0, 1.0)
        self.tol = 1e-9 * S.scale
        self.sizes = (S.N, S.K, S.B.shape[0])
        self.old = replay if replay is not None and replay.fits(self.sizes, S.W, lo0, hi0, S.tau, S.alpha) else None
        self.splits: dict[tuple[int, ...], int] = {}
        self.active: dict[tuple[int, ...], np.ndarray] = {}
        self.bounds: dict[tuple[int, ...], float] = {}
        self.order = itertools.count()
        self.heap: list[_Box] = [(-np.inf, next(self.order), lo0, hi0, True, ())]
        self.boxes = self.exact = self.tightened = self.replayed = 0
        self.warms: dict[int, np.ndarray] = {}
        # Which end of each edge every vertex takes (lo False, hi True), in itertools.product's order.
        self.corners = np.array(list(itertools.product((False, True), repeat=S.r)), dtype=bool).reshape(2**S.r, S.r)
        self.replayed_paths: list[tuple[int, ...]] = []
        self.least_gap = float("inf")  # Decision.least_gap (the root's bound is bounds[()])

    def old_edge(self, path: tuple[int, ...]) -> int | None:
        """The edge the earlier search halved this box along, if it did."""
        k = self.old.splits.get(path) if self.old is not None else None
        return k if k is not None and 0 <= k < self.S.r else None

    def done(self, verdict: str, pattern: np.ndarray | None = None) -> Decision:
        """The decision, with the split tree recorded (a replayed box's bound carried forward)."""
        S, old, bounds = self.S, self.old, self.bounds
        # A replayed box keeps its old bound moved by the least change of its halves' bounds
        # since then (deepest first, so that a change climbs the tree): where the problem
        # grew easier, that rises past -1e-7 and the next search examines the box.
        was = old.bounds if old is not None else {}
        for path in sorted(self.replayed_paths, key=len, reverse=True):
            moved = [bounds[h] - was[h] for h in (path + (0,), path + (1,))
                     if h in bounds and h in was and np.isfinite(bounds[h]) and np.isfinite(was[h])]
            if len(moved) == 2 and np.isfinite(bounds[path]):
                bounds[path] += min(moved)
        tree = SplitTree(S.W, self.splits, self.active, bounds, self.lo0, self.hi0, S.tau, S.alpha, self.sizes,
                         verdict == "infeasible", self.boxes + self.replayed,
                         old.fresh if old is not None else self.boxes)
        return Decision(verdict, pattern, self.boxes, self.exact, self.replayed, tree, bounds.get((), float("nan")),
                        self.least_gap)

    def split(self, lo: np.ndarray, hi: np.ndarray, k: int, bound: float, path: tuple[int, ...],
              warm: np.ndarray | None) -> None:
        """Halve the box along edge ``k``; ``bound`` orders its halves, ``warm`` starts their bound QPs."""
        self.splits[path] = k
        upper_lo, lower_hi = lo.copy(), hi.copy()
        upper_lo[k] = lower_hi[k] = 0.5 * (lo[k] + hi[k])
        for side, child in enumerate(((upper_lo, hi), (lo, lower_hi))):
            cid = next(self.order)
            if warm is not None:  # the parent's active set starts the child's bound QP
                self.warms[cid] = warm
            heapq.heappush(self.heap, (bound, cid, child[0], child[1], False, path + (side,)))

    def run(self, max_boxes: int) -> Decision:
        """Examine boxes until none is left ("infeasible"), a plan is found, or ``max_boxes``."""
        old = self.old
        while self.heap:
            if self.boxes >= max_boxes:
                return self.done("undecided")
            parent_bound, box_id, lo, hi, tight, path = heapq.heappop(self.heap)
            k_old = self.old_edge(path)
            if path and k_old is not None and old is not None and old.bounds.get(path, -np.inf) < -_REPLAY_MARGIN:
                # The earlier search halved this box, whose bound there was clearly negative
                # (that bound is kept: the one it was last examined with).
                self.replayed += 1
                self.replayed_paths.append(path)
                self.bounds[path] = old.bounds.get(path, -np.inf)
                self.split(lo, hi, k_old, parent_bound, path, None)
                continue
            decision = self.examine((parent_bound, box_id, lo, hi, tight, path), k_old)
            if decision is not None:
                return decision
        return self.done("infeasible")

    def examine(self, box: _Box, k_old: int | None) -> Decision | None:
        """One box: shrunk, pruned, decided by its pattern's LP, or halved; a Decision where it ends the search."""
        S = self.S
        parent_bound, box_id, lo, hi, tight, path = box
        self.boxes += 1
        V = S.points(np.where(self.corners, hi, lo))  # the box's vertices in s
        vals = [S.m(v) for v in V]
        mv = np.array([v for v, _ in vals])
        finite = bool(np.isfinite(mv).all())
        if not tight and not finite:
            # A vertex outside m's domain gives no bound: first shrink the box to the balance.
            # Where that keeps happening (the balance hugs the domain's boundary: 2 r + 1 LPs
            # a box and little pruning) the pattern search is the better tool: "undecided".
            self.tightened += 1
            if self.tightened > _MAX_TIGHTEN:
                return self.done("undecided")
            shrunk = S.tighten(lo, hi)
            if shrunk == "infeasible":
                return None
            if not isinstance(shrunk, str):  # the same box of the tree, smaller
                heapq.heappush(self.heap, (parent_bound, next(self.order), shrunk[0], shrunk[1], True, path))
                return None
        minimisers = np.array([a for _, a in vals]) if all(a is not None for _, a in vals) else None
        verdict = self.one_pattern(V, minimisers, lo, hi)
        if verdict is not None:
            return self.done("feasible", verdict) if isinstance(verdict, np.ndarray) else None
        bound, child_warm, curv = parent_bound, None, None
        if finite:
            found = self.bound(V, mv, box_id, path)
            if isinstance(found, Decision) or found is None:
                return found  # a plan at the bound's point, or pruned
            bound, child_warm, curv = found
        if S.r == 0:  # a single point that is neither pruned nor decided
            return self.done("undecided")
        if k_old is not None:  # the earlier search's edge: its halves' splits still apply
            k = k_old
        elif curv is not None:
            k = int(np.argmax(np.abs(curv) * (hi - lo) ** 2))
        else:
            k = int(np.argmax((hi - lo) / self.width0))
        self.split(lo, hi, k, bound, path, child_warm)
        return None

    def one_pattern(self, V: np.ndarray, minimisers: np.ndarray | None, lo: np.ndarray,
                    hi: np.ndarray) -> np.ndarray | str | None:
        """A box with one pattern at every vertex: its plan's pattern, ``"pruned"``, or None (undecided).

        There ``m`` is one quadratic on the box (or a singular pattern holds at every
        vertex), so a plan is an LP away; the box is pruned on that LP only where the
        region holds with a margin (else that one pattern holds on the whole box is known
        only to the vertex test's tolerance, and the bound decides the box).
        """
        S = self.S
        pats = None if minimisers is None else activation_pattern(minimisers)
        if minimisers is None or pats is None or not (pats == pats[0]).all():
            return None
        pat = pats[0].copy()
        law = S.affine(pat)
        if law is None or S.covers(law, V):
            self.exact += 1
            if S.balances(pat, lo, hi):
                return pat
            if law is not None and S.inside(law, V, minimisers):
                return "pruned"
        return None

    def bound(self, V: np.ndarray, mv: np.ndarray, box_id: int, path: tuple[int, ...],
              ) -> tuple[float, np.ndarray | None, np.ndarray | None] | Decision | None:
        """The box's lower bound of the gap: ``(bound, the children's warm start, curvature)`` to split on.

        None where the box is pruned (bound above tolerance); a Decision where the bound's
        point gives a pattern that is a plan. The curvature (of that pattern's law, where
        there is one) says where the envelope errs most.
        """
        S, old = self.S, self.old
        S.last_active = None
        warm = self.warms.pop(box_id, None)
        if warm is None and old is not None:  # a box the earlier search bounded too
            warm = old.active.get(path)
            if warm is not None and len(warm) != S.N + S.K + len(V):
                warm = None
        bound, a = S.lower_bound(V, mv, warm)
        self.bounds[path] = bound / S.scale
        child_warm = None
        if S.last_active is not None:
            child_warm = self.active[path] = S.last_active
        if bound > self.tol:
            return None
        curv = None
        if a is not None:  # the bound's point: is its wearer's pattern a plan somewhere?
            m_a, a_m = S.m(S.BZ.T @ a)
            if a_m is not None:
                self.least_gap = min(self.least_gap, (S.f(a) - m_a) / S.scale)
                pat = activation_pattern(a_m)
                law = S.affine(pat)
                if pat.tobytes() not in S.tried:
                    S.tried.add(pat.tobytes())
                    if S.balances(pat, quick=True):
                        return self.done("feasible", pat)
                if law is not None:  # split where the envelope errs most
                    curv = np.diag(law["curvature"])
        return bound, child_warm, curv
