"""QPs in DAQP's layout and the backends that solve them: DAQP directly, HiGHS and Clarabel as fallbacks.

The planning engine's node problems (:mod:`pmfc.planning.engine`) are stored once in
DAQP's layout (bounds, inequalities, equalities as one row block) and read by every
backend from there: :func:`solve_daqp` (called directly, without qpsolvers' per-call
checks), :func:`solve_fallback` (HiGHS's active-set QP, then Clarabel, through qpsolvers),
:func:`solve_clarabel` (the cone programme of a norm-bounded hand force),
:func:`least_hand_force` and :func:`constraints_feasible` (HiGHS's LP, :func:`pmfc.solvers.lp.lp_verdict`);
:func:`daqp_solve` and :func:`clarabel_qp` are the raw calls the torque-space search
(:mod:`pmfc.planning.feasibility`) makes on problems of its own layout.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..errors import CertificationError
from .highs import silence_banner, solve_lp
from .lp import lp_verdict

__all__ = ["NodeQP", "DaqpAnswer", "DAQP_OPTIONS", "solve_daqp", "violation", "solve_fallback", "constraints_feasible",
           "socp_data", "solve_clarabel", "least_hand_force", "SolverFailure", "daqp_solve", "clarabel_qp", "Farkas",
           "farkas"]


class NodeQP:
    """A node's QP, stored in DAQP's layout (:func:`node_qp`).

    ``rows = [G; A]`` (``mi`` inequalities, then the equalities), ``upper = [ub, h, b]``
    and ``lower = [lb, -1e30...]``; ``P, q, G, h, A, b, lb, ub`` are qpsolvers' names
    for the same data (views, ``None`` for an empty block), so the fallback solvers and
    :class:`qpsolvers.Solution` read it as a :class:`qpsolvers.Problem`. ``row_scale``
    is each row's largest entry, at least 1 (:func:`violation`'s scale).
    """

    __slots__ = ("P", "q", "rows", "upper", "lower", "mi", "row_scale")

    def __init__(self, P: np.ndarray, q: np.ndarray, rows: np.ndarray, upper: np.ndarray, lower: np.ndarray,
                 mi: int, row_scale: np.ndarray) -> None:
        self.P, self.q, self.rows, self.upper, self.lower, self.mi, self.row_scale = (
            P, q, rows, upper, lower, mi, row_scale)

    @property
    def G(self) -> np.ndarray | None:
        """The inequality rows ``G`` (``G x <= h``), or None."""
        return self.rows[:self.mi] if self.mi else None

    @property
    def h(self) -> np.ndarray | None:
        """The inequalities' right-hand sides, or None."""
        n = self.q.size
        return self.upper[n:n + self.mi] if self.mi else None

    @property
    def A(self) -> np.ndarray | None:
        """The equality rows ``A`` (``A x = b``), or None."""
        return self.rows[self.mi:] if self.rows.shape[0] > self.mi else None

    @property
    def b(self) -> np.ndarray | None:
        """The equalities' right-hand sides, or None."""
        return self.upper[self.q.size + self.mi:] if self.rows.shape[0] > self.mi else None

    @property
    def lb(self) -> np.ndarray:
        """Lower bounds of the variables."""
        return self.lower[:self.q.size]

    @property
    def ub(self) -> np.ndarray:
        """Upper bounds of the variables."""
        return self.upper[:self.q.size]

    def unpack(self) -> tuple[Any, ...]:
        """The fields as ``qpsolvers.Problem.unpack`` gives them: ``(P, q, G, h, A, b, lb, ub)``."""
        return self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub

    def sense(self) -> np.ndarray:
        """DAQP's constraint types: bounds and inequalities 0, equalities 5 (a new array: DAQP writes into it)."""
        s = np.zeros(self.upper.size, dtype=np.intc)
        s[self.q.size + self.mi:] = 5
        return s


class SolverFailure(CertificationError):
    """A problem no backend could decide or solve (a node whose constraints are feasible but whose QP failed)."""


def constraints_feasible(problem: NodeQP) -> bool:
    """Whether a QP's constraints admit a point (HiGHS's LP; exact verdict).

    :func:`pmfc.solvers.lp.lp_verdict`: rows at unit size, so HiGHS's 1e-9 feasibility
    tolerance means the same for every row, and rows of rounding-level entries checked
    as constants and dropped. Raises :class:`SolverFailure` where no HiGHS method decides.
    """
    n = len(problem.lb)
    A = problem.A if problem.A is not None else np.zeros((0, n))
    b = problem.b if problem.b is not None else np.zeros(0)
    verdict = lp_verdict(A, b, problem.lb, problem.ub, problem.G, problem.h)
    if verdict is None:
        raise SolverFailure("HiGHS could not decide whether a node is feasible")
    return verdict


@dataclass(frozen=True)
class Farkas:
    """A Farkas certificate that a node's constraints admit no point (:func:`farkas`).

    Multipliers ``u >= 0`` of ``G x <= h``, ``v`` of ``A x = b``, ``wl, wu >= 0`` of the
    bounds ``lb <= x <= ub`` (zero where a bound is infinite) with the residual
    ``rho = G^T u + A^T v - wl + wu`` folded into ``wl, wu`` wherever the variable has the
    bound on the side needed, and at most 1e-12 elsewhere; every point of the constraints
    would give ``rho.x <= value = h.u + b.v - lb.wl + ub.wu``, so ``value < 0`` proves there
    is none wherever ``|x| < |value| / 1e-12`` on those variables (the node's scaled
    multipliers and actuator forces are of order 1).
    """

    u: np.ndarray
    v: np.ndarray
    wl: np.ndarray
    wu: np.ndarray
    value: float


def farkas(problem: NodeQP, margin: float = 1e-7) -> Farkas | None:
    """A Farkas certificate of the node's infeasibility (HiGHS's LP), or None where it finds none.

    The LP over normalised multipliers (their sum 1) minimises ``value``; the unbounded
    variables' residual is then taken out by a least-squares change of the multipliers in
    use, the bounded ones' folded into their bounds' multipliers. None where the value is
    not below ``-margin`` or a residual on an unbounded variable is left.
    """
    n = problem.P.shape[0]
    G = np.zeros((0, n)) if problem.G is None else np.asarray(problem.G)
    A = np.zeros((0, n)) if problem.A is None else np.asarray(problem.A)
    lb, ub = np.asarray(problem.lb, dtype=float), np.asarray(problem.ub, dtype=float)
    fl, fu = np.flatnonzero(np.isfinite(lb)), np.flatnonzero(np.isfinite(ub))
    mg, ma = G.shape[0], A.shape[0]
    h = np.zeros(mg) if problem.h is None else np.asarray(problem.h, dtype=float)
    b = np.zeros(ma) if problem.b is None else np.asarray(problem.b, dtype=float)
    # Variables [u (mg) >= 0, v+ (ma), v- (ma), wl (fl), wu (fu)] >= 0.
    cols = [G.T, A.T, -A.T, -np.eye(n)[:, fl], np.eye(n)[:, fu]]
    Aeq = np.vstack([np.hstack(cols), np.ones((1, mg + 2 * ma + len(fl) + len(fu)))])
    beq = np.concatenate([np.zeros(n), [1.0]])
    c = np.concatenate([h, b, -b, -lb[fl], ub[fu]])
    res = solve_lp(c, np.zeros(len(c)), np.full(len(c), np.inf), A_eq=Aeq, b_eq=beq)
    if res.status != "optimal" or res.x is None or res.fun is None or res.fun >= -margin:
        return None
    x = res.x
    u, v = x[:mg], x[mg:mg + ma] - x[mg + ma:mg + 2 * ma]
    wl, wu = np.zeros(n), np.zeros(n)
    wl[fl] = x[mg + 2 * ma:mg + 2 * ma + len(fl)]
    wu[fu] = x[mg + 2 * ma + len(fl):]
    rho = G.T @ u + A.T @ v - wl + wu
    # The unbounded variables' residual is taken out by a least-squares change of the equality
    # multipliers and of the inequality multipliers already in use (kept >= 0).
    unb = ~np.isfinite(lb) & ~np.isfinite(ub)
    if unb.any() and np.abs(rho[unb]).max() > 0:
        act = np.flatnonzero(u > 1e-12)
        Mx = np.hstack([G[act][:, unb].T, A[:, unb].T])
        if Mx.size:
            delta = np.linalg.lstsq(Mx, -rho[unb], rcond=None)[0]
            du, dv = delta[:len(act)], delta[len(act):]
            if np.all(u[act] + du >= 0):
                u = u.copy()
                u[act] += du
                v = v + dv
                rho = G.T @ u + A.T @ v - wl + wu
    # Fold the stationarity residual into the finite bounds' multipliers; where a variable is
    # unbounded on the side needed, the residual must be at rounding level.
    for i in range(n):
        if rho[i] > 0 and np.isfinite(lb[i]):
            wl[i] += rho[i]
            rho[i] = 0.0
        elif rho[i] < 0 and np.isfinite(ub[i]):
            wu[i] -= rho[i]
            rho[i] = 0.0
    if np.max(np.abs(rho), initial=0.0) > 1e-12:
        return None
    value = float(u @ h + v @ b - wl[fl] @ lb[fl] + wu[fu] @ ub[fu])
    if value >= -margin:
        return None
    return Farkas(u, v, wl, wu, value)


def violation(problem: NodeQP, x: np.ndarray) -> float:
    """Largest violation of a node's constraints at ``x``, each row scaled by its largest entry (at least 1)."""
    n = x.size
    worst = max(0.0, float((problem.lower[:n] - x).max(initial=0.0)), float((x - problem.upper[:n]).max(initial=0.0)))
    if problem.rows.shape[0]:
        r = problem.rows @ x - problem.upper[n:]
        r[problem.mi:] = np.abs(r[problem.mi:])
        worst = max(worst, float((r / problem.row_scale).max()))
    return worst


#: DAQP's settings for node QPs (a test may ask for a tighter dual tolerance here).
DAQP_OPTIONS: dict[str, float] = {"primal_tol": 1e-11}


class DaqpAnswer:
    """DAQP's answer to a node QP: ``found``, ``x``, ``obj`` and the multipliers ``lam``.

    ``lam`` follows DAQP's rows: the bounds (``z_box``), the inequalities (``z``), the
    equalities (``y``), qpsolvers' names. :meth:`residuals` are qpsolvers'
    ``Solution.primal_residual``, ``dual_residual`` and ``duality_gap``.
    """

    __slots__ = ("problem", "found", "x", "obj", "lam")

    def __init__(self, problem: NodeQP, found: bool, x: np.ndarray | None, obj: float, lam: np.ndarray | None) -> None:
        self.problem, self.found, self.x, self.obj, self.lam = problem, found, x, obj, lam

    def residuals(self) -> dict[str, float]:
        r"""The primal and dual residuals and the duality gap, as qpsolvers defines them.

        ``primal`` :math:`\max(|A x - b|_\infty, [G x - h]^+, [lb - x]^+, [x - ub]^+)`,
        ``dual`` :math:`|P x + q + G^T z + A^T y + z_{box}|_\infty` and ``gap``
        :math:`|x^T P x + q^T x + h^T z + b^T y + lb^T z_{box}^- + ub^T z_{box}^+|`
        (finite bounds only).
        """
        pr, x, lam = self.problem, self.x, self.lam
        assert x is not None and lam is not None
        n, mi = x.size, pr.mi
        r = pr.rows @ x - pr.upper[n:]
        lb, ub = pr.lower[:n], pr.upper[:n]
        primal = max(0.0, float(r[:mi].max(initial=0.0)), float(np.abs(r[mi:]).max(initial=0.0)),
                     float((lb - x).max(initial=0.0)), float((x - ub).max(initial=0.0)))
        zb, zr = lam[:n], lam[n:]
        Px = pr.P @ x
        dual = float(np.abs(Px + pr.q + pr.rows.T @ zr + zb).max(initial=0.0))
        lo, hi = np.isfinite(lb), np.isfinite(ub)
        gap = abs(float(x @ Px + pr.q @ x + pr.upper[n:] @ zr + lb[lo] @ np.minimum(zb[lo], 0.0)
                        + ub[hi] @ np.maximum(zb[hi], 0.0)))
        return {"primal": primal, "dual": dual, "gap": gap}


def solve_daqp(problem: NodeQP) -> DaqpAnswer | None:
    """DAQP's answer to a node QP, or None where DAQP raised.

    DAQP is called directly on the node's own layout (bound rows, then the inequalities,
    then the equalities), without qpsolvers' per-call checks and copies, with
    :data:`DAQP_OPTIONS`.
    """
    try:
        x, obj, exitflag, info = daqp.solve(problem.P, problem.q, problem.rows, problem.upper, problem.lower,
                                            problem.sense(), **DAQP_OPTIONS)
    except Exception:  # noqa: BLE001 - a backend failure is decided by the LP
        return None
    if exitflag > 0:
        return DaqpAnswer(problem, True, np.asarray(x), float(obj), np.asarray(info["lam"]))
    return DaqpAnswer(problem, False, None, float("nan"), None)


def socp_data(problem: Any, F_scale: np.ndarray, radius: float,
              ) -> tuple[Any, np.ndarray, Any, np.ndarray, list[Any], int]:
    """Clarabel's form of a node with ``|F| <= hand_norm``: ``A x + s = b``, ``s`` in the cones.

    Rows: the equalities (zero cone), the inequalities and finite bounds (non-negative
    cone), then ``(hand_norm, sc_F * F_scaled)`` in the second-order cone. Returns
    ``(P, q, A, b, cones, n_nonneg)``.
    """
    import clarabel

    n = problem.P.shape[0]
    eye = np.eye(n)
    blocks, rhs = [], []
    if problem.A is not None and problem.A.shape[0]:
        blocks.append(problem.A)
        rhs.append(problem.b)
    n_eq = sum(b.shape[0] for b in blocks)
    lo, hi = np.isfinite(problem.lb), np.isfinite(problem.ub)
    ineq = [problem.G] if problem.G is not None else []
    ineq_rhs = [problem.h] if problem.h is not None else []
    G = np.vstack(ineq + [-eye[lo], eye[hi]])
    h = np.concatenate(ineq_rhs + [-problem.lb[lo], problem.ub[hi]])
    blocks.append(G)
    rhs.append(h)
    F = np.arange(n - 3, n)
    cone = np.zeros((4, n))
    cone[np.arange(1, 4), F] = -F_scale
    blocks.append(cone)
    rhs.append(np.r_[radius, np.zeros(3)])
    cones = ([clarabel.ZeroConeT(n_eq)] if n_eq else []) + [clarabel.NonnegativeConeT(len(h)),
                                                             clarabel.SecondOrderConeT(4)]
    return (sp.csc_matrix(np.triu(problem.P)), np.asarray(problem.q, float), sp.csc_matrix(np.vstack(blocks)),
            np.concatenate(rhs), cones, len(h))


def solve_clarabel(problem: Any, F_scale: np.ndarray, radius: float, tol: float) -> tuple[Any, Any, np.ndarray]:
    """Clarabel's solution of a node's cone programme at tolerance ``tol``: ``(solution, A, b)``."""
    import clarabel

    P, q, A, b, cones, _ = socp_data(problem, F_scale, radius)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = 400
    settings.tol_feas = settings.tol_gap_abs = settings.tol_gap_rel = tol
    return clarabel.DefaultSolver(P, q, A, b, cones, settings).solve(), A, b


def least_hand_force(problem: Any, F_scale: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The point of a node (ball relaxed to its box) with the least ``|F|``, and a lower bound of that least.

    A convex QP whose Hessian weighs the hand force only, by HiGHS (Clarabel as a
    fallback), accepted with its constraints met to 1e-9 and a duality gap below 1e-6 of
    its value; the bound ``sqrt(|F|^2 - gap)`` [N] holds by weak duality.
    """
    n = problem.P.shape[0]
    P = np.zeros((n, n))
    P[np.arange(n - 3, n), np.arange(n - 3, n)] = F_scale ** 2
    dense = (P, np.zeros(n), problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub)
    qp = qpsolvers.Problem(*(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m for m in dense))
    silence_banner()
    attempts: tuple[tuple[str, dict[str, Any]], ...] = (("highs", {"output_flag": False}), ("clarabel", {}))
    for solver, opts in attempts:
        try:
            sol = qpsolvers.solve_problem(qp, solver=solver, **opts)
        except Exception:  # noqa: BLE001 - try the next one
            continue
        if not sol.found or sol.x is None or violation(problem, sol.x) > 1e-9:
            continue
        r2 = float(np.sum((sol.x[-3:] * F_scale) ** 2))
        gap = abs(float(sol.duality_gap()))
        if gap <= 1e-6 * max(1.0, r2):
            return np.asarray(sol.x), float(np.sqrt(max(r2 - gap, 0.0)))
    return None


def solve_fallback(problem: Any) -> tuple[Any, bool]:
    """A QP DAQP gave up on, by HiGHS's active-set QP and then Clarabel: ``(solution, inexact)``.

    The first answer that meets the constraints to 1e-9 (:func:`violation`) is taken;
    failing that the best one within 1e-6 (``inexact``: it still guides a search whose
    pruning rests on the LP, and whatever plan comes out is re-verified). Call it only for
    a problem whose constraints are feasible (:func:`constraints_feasible`): where no backend
    answers, that is :class:`SolverFailure`. The solution is a :class:`qpsolvers.Solution`.
    """
    silence_banner()
    sparse = qpsolvers.Problem(*(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m
                                 for m in (problem.P, problem.q, problem.G, problem.h, problem.A,
                                           problem.b, problem.lb, problem.ub)))
    best: tuple[float, Any] = (np.inf, None)
    fallbacks: tuple[tuple[str, dict[str, Any]], ...] = (
        ("highs", {"output_flag": False, "time_limit": 0.5}), ("clarabel", {}))
    for name, opts in fallbacks:
        try:
            with warnings.catch_warnings():  # Clarabel warns of every status it reports
                warnings.simplefilter("ignore")
                cand = qpsolvers.solve_problem(sparse, solver=name, **opts)
        except Exception:  # noqa: BLE001 - try the next one
            continue
        if cand is None or cand.x is None or not np.all(np.isfinite(cand.x)):
            continue
        v = violation(problem, cand.x)
        if v <= 1e-9:
            return cand, False
        best = min(best, (v, cand), key=lambda t: t[0])
    if best[1] is None or best[0] > 1e-6:
        raise SolverFailure(
            "a node QP whose constraints are feasible could not be solved by DAQP, HiGHS or Clarabel; "
            "the targets may be numerically ill-posed (e.g. a muscle nearly redundant with another)")
    return best[1], True


def daqp_solve(H: np.ndarray, f: np.ndarray, A: np.ndarray, bupper: np.ndarray, blower: np.ndarray,
               sense: np.ndarray, **options: float) -> tuple[Any, float, int, Any]:
    """DAQP's ``solve`` on a problem already in its layout: ``(x, obj, exitflag, info)``.

    ``min x^T H x / 2 + f^T x`` s.t. ``blower <= [x; A x] <= bupper`` with the row types
    ``sense`` (DAQP writes its final active set into it). Where DAQP raises, the answer is
    ``(None, nan, 0, None)``: no solution, which every caller treats as undecided.
    """
    try:
        return daqp.solve(H, f, A, bupper, blower, sense, **options)
    except Exception:  # noqa: BLE001 - no answer; the caller decides by other means
        return None, float("nan"), 0, None


def clarabel_qp(P: np.ndarray, q: np.ndarray, A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """Clarabel's (interior point) ``(x, y)`` for ``min x^T P x / 2 + q^T x``, ``A x = b``, ``lb <= x <= ub``.

    ``y`` are the equality multipliers (qpsolvers' sign convention); None where Clarabel
    finds no solution or raises.
    """
    prob = qpsolvers.Problem(sp.csc_matrix(P), q, None, None, sp.csc_matrix(A), b, lb, ub)
    try:
        with warnings.catch_warnings():  # Clarabel warns of every status it reports
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(prob, solver="clarabel")
    except Exception:  # noqa: BLE001 - no answer
        return None
    if sol.found and sol.x is not None and sol.y is not None:
        return np.asarray(sol.x), np.asarray(sol.y)
    return None
