"""The planning engine: node QPs over muscle patterns, their branch and bound, local moves.

The interface :func:`pmfc.plan` and :func:`pmfc.sweep` share (and the tests use):
a :class:`Problem` in scaled variables (built by :class:`~pmfc.planning.task.TaskSetup`),
:func:`node_qp` and :func:`solve_node` for one node of the pattern search,
:func:`branch_and_bound`, :func:`torque_search` (the bounded-device verdict of
:mod:`pmfc.planning.feasibility`) and :func:`local_improve`. Backends are called through
:mod:`pmfc.solvers`. The method is described in ``docs/planning.md``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._common import FREE, SATURATED, ZERO
from ..solvers.layout import (
    DaqpAnswer,
    NodeQP,
    SolverFailure,
    constraints_feasible,
    least_hand_force,
    solve_clarabel,
    solve_daqp,
    solve_fallback,
    violation,
)
from . import feasibility

__all__ = ["ZERO", "FREE", "SATURATED", "OPEN", "STATE_TOL", "PROXIMAL", "TORQUE_BOXES", "Problem",
           "Node", "NodeFailure", "target_state", "node_qp", "solve_node", "pattern_kkt", "inconsistency",
           "pattern_of", "branch_and_bound", "torque_search_applies", "torque_search", "local_improve", "into_ball"]

#: A muscle left open in a node of the pattern search (its activation a free variable in [0, 1]).
OPEN = 2


#: Activation tolerance of a pattern's bounds and of the consistency of a relaxed node.
STATE_TOL = 1e-9


#: Proximal weight on the variables the objective does not involve (added in node_qp).
PROXIMAL = 1e-10


#: Boxes the torque-space search may take before the pattern search gets the question
#: (where the pattern search could enumerate every pattern; see torque_search).
TORQUE_BOXES = 5000


@dataclass
class Problem:
    """The planning problem in scaled variables.

    The joint multipliers are ``nu = nu_p + Z y``: the free targets' equalities
    ``h_j(nu) = alpha_j`` are solved beforehand (``nu_p``, least norm) and ``Z`` spans
    their null space, so they hold to rounding whatever the QP solver's tolerance;
    ``h(nu) = H y + h_off``. The objective is ``sum_j w_j (a_j - ref_j)^2 + p^T Qp p``.
    """

    B: np.ndarray  # (J, N) scaled moment arms
    H: np.ndarray  # (N, D)
    h_off: np.ndarray  # (N,)
    Z: np.ndarray  # (J, D)
    nu_p: np.ndarray  # (J,)
    tau: np.ndarray  # (J,)
    E: np.ndarray  # (J, K)
    p_lo: np.ndarray
    p_hi: np.ndarray
    fixed: dict[int, float]  # target muscle -> alpha
    w: np.ndarray  # (N,)
    ref: np.ndarray  # (N,)
    Qp: np.ndarray  # (K, K)
    p_scale: np.ndarray  # (K,) actuator force = p_scale * solver variable
    hand_norm: float | None = None  # |F| <= hand_norm [N]; F = the last 3 actuator columns
    c: np.ndarray | None = None  # (N,) the wearer's cost weights, sum c_k a_k^2 (for pmfc.feasibility)

    @property
    def sizes(self) -> tuple[int, int, int]:
        """``(D, N, K)``: the multipliers' free dimension, the muscles, the actuators."""
        return self.H.shape[1], self.B.shape[1], self.E.shape[1]

    @functools.cached_property
    def signed_rows(self) -> np.ndarray:
        """(2N, D) the rows ``H_j`` and ``-H_j`` of every muscle, interleaved (a node's inequalities)."""
        rows = np.empty((2 * self.H.shape[0], self.H.shape[1]))
        rows[0::2] = self.H
        np.negative(self.H, out=rows[1::2])
        return rows

    @functools.cached_property
    def row_scales(self) -> np.ndarray:
        """(2N,) the largest entry of each of ``signed_rows``, at least 1 (their violations' scale)."""
        return np.repeat(np.maximum(np.abs(self.H).max(axis=1, initial=0.0), 1.0), 2)

    @functools.cached_property
    def outer(self) -> np.ndarray:
        """(N, D*D) every muscle's ``H_j H_j^T``, flattened (``H^T diag(w) H = (w @ outer)``)."""
        H = self.H
        return (H[:, :, None] * H[:, None, :]).reshape(H.shape[0], -1)

    @functools.cached_property
    def fixed_mask(self) -> np.ndarray:
        """(N,) whether a muscle is a target."""
        mask = np.zeros(self.B.shape[1], dtype=bool)
        mask[list(self.fixed)] = True
        return mask

    @functools.cached_property
    def fixed_alpha(self) -> np.ndarray:
        """(N,) the targets' activations (0 elsewhere)."""
        alpha = np.zeros(self.B.shape[1])
        alpha[list(self.fixed)] = list(self.fixed.values())
        return alpha


@dataclass
class Node:
    """A solved node: objective, ``y``, every muscle's activation, actuator forces."""

    value: float
    y: np.ndarray
    a: np.ndarray
    p: np.ndarray
    states: np.ndarray | None = None  # the node's states, when DAQP solved it (with ``solution``)
    solution: DaqpAnswer | None = None  # DAQP's answer (its residuals: ``kkt``)

    @functools.cached_property
    def kkt(self) -> dict[str, float] | None:
        """DAQP's primal and dual residuals and duality gap; None without DAQP's answer."""
        sol = self.solution
        return None if sol is None else sol.residuals()


def target_state(alpha: float) -> int:
    """A target activation's state: ZERO within :data:`STATE_TOL` of 0, SATURATED within it of 1, else FREE."""
    if alpha <= STATE_TOL:
        return ZERO
    if alpha >= 1.0 - STATE_TOL:
        return SATURATED
    return FREE


def node_qp(pb: Problem, states: np.ndarray, inequalities: bool = True,
             ) -> tuple[NodeQP, np.ndarray, np.ndarray, float]:
    """The reduced QP of a node in ``z = [y (D), a_open, p (K)]``.

    ``states[j]`` in ZERO/FREE/SATURATED fixes muscle j (its activation is then 0, h_j or 1),
    OPEN relaxes it to a variable in [0, 1] with no link to ``nu``. Returns the QP, the
    map ``a = a_const + L z`` and the objective's constant. ``inequalities=False`` leaves
    out the states' inequalities on ``y`` (the pattern iteration's relaxed QP).
    """
    D, N, K = pb.sizes
    H, h_off, W = pb.H, pb.h_off, pb.w
    is_free = states == FREE
    op = (states == OPEN).nonzero()[0]
    n_op = op.size
    nz = D + n_op + K
    free = is_free & ~pb.fixed_mask  # a_j = h_j in [0, 1]; a free target's h_j = alpha_j holds through nu_p, Z
    zero = states == ZERO  # a_j = 0, h_j <= 0
    sat = states == SATURATED  # a_j = 1, h_j >= 1
    a_const = np.where(free, h_off, np.where(is_free, pb.fixed_alpha, np.where(sat, 1.0, 0.0)))
    fw = np.where(free, 1.0, 0.0)
    L = np.zeros((N, nz))
    L[:, :D] = H * fw[:, None]
    if n_op:
        L[op, D + np.arange(n_op)] = 1.0
    # Inequalities on y, muscle by muscle: a free muscle's upper bound h_j <= 1, then its
    # lower one -h_j <= 0; h_j <= 0 at zero; -h_j <= -1 saturated. Rows of the template
    # [H_j; -H_j] (interleaved), with right-hand sides (free) - h_off_j and h_off_j - (sat).
    take = np.empty(2 * N, dtype=bool)
    if inequalities:
        take[0::2], take[1::2] = free | zero, free | sat
    else:
        take[:] = False
    rhs = np.empty(2 * N)
    rhs[0::2], rhs[1::2] = fw - h_off, h_off - sat
    # DAQP's layout, filled in place: rows [G; A] and bounds [ub, h, b] / [lb, -1e30...].
    mi, me = int(np.count_nonzero(take)), pb.B.shape[0]
    rows = np.zeros((mi + me, nz))
    rows[:mi, :D] = pb.signed_rows[take]
    A = rows[mi:]
    A[:, :D] = (pb.B * fw) @ H  # B_free H_free
    if n_op:
        A[:, D:D + n_op] = pb.B[:, op]
    A[:, D + n_op:] = pb.E
    row_scale = np.empty(mi + me)
    row_scale[:mi] = pb.row_scales[take]
    row_scale[mi:] = np.maximum(np.abs(A).max(axis=1, initial=0.0), 1.0)
    upper = np.empty(nz + mi + me)
    lower = np.empty(nz + mi + me)
    upper[:D], lower[:D] = np.inf, -np.inf
    upper[D:D + n_op], lower[D:D + n_op] = 1.0, 0.0
    upper[D + n_op:nz], lower[D + n_op:nz] = pb.p_hi, pb.p_lo
    upper[nz:nz + mi] = rhs[take]
    upper[nz + mi:] = pb.tau - pb.B @ a_const
    lower[nz:] = -1e30
    d = a_const - pb.ref
    Wd = W * d
    P = np.zeros((nz, nz))
    P[:D, :D] = (2.0 * (W * fw) @ pb.outer).reshape(D, D)  # 2 H_free^T diag(W) H_free
    P[D + n_op:, D + n_op:] = 2.0 * pb.Qp
    qv = np.zeros(nz)
    qv[:D] = 2.0 * (Wd * fw) @ H
    if n_op:
        qv[D:D + n_op] = 2.0 * Wd[op]
    const = float(Wd @ d)
    # DAQP, the node solver, is exact for strictly convex QPs: a tiny proximal term on
    # the variables the objective leaves flat makes it so. The multipliers y always get
    # it: a direction the objective reaches only through rounding (a null-space basis
    # entry of 1e-16) must not send y to 1e14, where rounding breaks the free targets.
    diag = P.reshape(-1)[::nz + 1]  # a view of P's diagonal
    if n_op:
        diag[D:D + n_op] = 2.0 * W[op]
    diag[diag <= 0.0] = PROXIMAL
    diag[:D] += PROXIMAL
    return NodeQP(P, qv, rows, upper, lower, mi, row_scale), a_const, L, const


#: A node whose constraints are feasible (HiGHS LP) but whose QP no backend solved (or
#: whose feasibility no LP method decided): the solvers' :class:`~pmfc.solvers.layout.SolverFailure`.
NodeFailure = SolverFailure


def solve_node(pb: Problem, states: np.ndarray, stats: dict, confirm: bool = True) -> Node | None:
    """Solve a node; None when it is infeasible (confirmed by HiGHS's LP).

    With ``confirm=False`` (a local move, whose failure prunes nothing: a move not taken)
    None also stands for "DAQP found no solution": no LP, no fallback solvers.
    """
    problem: Any
    problem, a_const, L, const = node_qp(pb, states)
    stats["nodes"] += 1
    D, _, K = pb.sizes
    if problem.P.shape[0] == 0:  # nothing left to choose: the node is a point
        if violation(problem, np.zeros(0)) > 1e-10:
            stats["pruned_infeasible"] += 1
            return None
        return Node(const, np.zeros(0), a_const.copy(), np.zeros(0))
    if pb.hand_norm is not None:  # a norm-bounded hand force: a second-order cone programme
        zc = solve_socp(problem, pb, stats)
        if zc is None:
            stats["pruned_infeasible"] += 1
            return None
        value = float(0.5 * zc @ problem.P @ zc + problem.q @ zc + const)
        return Node(value, zc[:D], a_const + L @ zc, zc[len(zc) - K:])
    sol: Any = solve_daqp(problem)  # a fallback's qpsolvers.Solution below
    if sol is not None and sol.found and sol.x is not None and violation(problem, sol.x) > 1e-10:
        sol = None  # an answer off its own constraints is no answer: ask HiGHS
    by_daqp = sol is not None and sol.found and sol.x is not None
    if sol is None or not sol.found or sol.x is None:
        if not confirm:
            return None
        if not constraints_feasible(problem):
            stats["pruned_infeasible"] += 1
            return None
        # DAQP gives up on some degenerate nodes: HiGHS's active-set QP is as exact,
        # Clarabel (interior point) the last resort.
        stats["fallbacks"] = stats.get("fallbacks", 0) + 1
        sol, inexact = solve_fallback(problem)
        if inexact:
            stats["inexact_nodes"] = stats.get("inexact_nodes", 0) + 1
    z: np.ndarray = np.asarray(sol.x)
    value = float(0.5 * z @ problem.P @ z + problem.q @ z + const)
    # DAQP's own answer only (its residuals: Node.kkt); a fallback's qpsolvers.Solution is
    # not kept, and pattern_kkt re-solves that pattern by DAQP.
    return Node(value, z[:D], a_const + L @ z, z[len(z) - K:] if K else np.zeros(0), states.copy(),
                 sol if by_daqp else None)


def solve_socp(problem: Any, pb: Problem, stats: dict) -> np.ndarray | None:
    """A node with a norm-bounded hand force, by Clarabel; None when infeasible.

    A solution is accepted when it meets the node's constraints (to 1e-8) with the hand
    force on the ball. Infeasibility is never taken from Clarabel's word: it is HiGHS's
    LP with the ball relaxed to its bounding box, or the least ``|F|`` the node's other
    constraints allow (HiGHS's QP, its duality gap checked) beyond the radius.
    """
    statuses = []
    radius = float(pb.hand_norm)  # type: ignore[arg-type]
    for tol in (1e-10, 1e-8):
        sol, _, _ = solve_clarabel(problem, pb.p_scale[-3:], radius, tol)
        status = str(sol.status)
        statuses.append(status)
        if status in ("Solved", "AlmostSolved"):
            x = np.asarray(sol.x)
            x[-3:] = into_ball(x[-3:] * pb.p_scale[-3:], radius) / pb.p_scale[-3:]
            if violation(problem, x) <= 1e-8:
                return x
        if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            break  # decided below, exactly
        stats["fallbacks"] = stats.get("fallbacks", 0) + 1
    if not constraints_feasible(problem):
        return None
    found = least_hand_force(problem, pb.p_scale[-3:])
    if found is None:
        raise NodeFailure(f"Clarabel could not decide a node with a norm-bounded hand force (status {statuses})")
    least, r_lower = found
    r_min = float(np.linalg.norm(least[-3:] * pb.p_scale[-3:]))
    if r_lower > radius * (1 + 1e-9):  # even the least hand force the node allows is outside the ball
        return None
    if r_min < radius * (1 - 1e-7):  # strictly feasible: Clarabel should have solved it
        raise NodeFailure(f"Clarabel failed on a feasible node with a norm-bounded hand force (status {statuses})")
    if r_min > radius * (1 + 1e-6):
        raise NodeFailure("a node with a norm-bounded hand force could not be decided: the least hand force is "
                           f"within [{r_lower:.9g}, {r_min:.9g}] N of the radius {radius:.9g} N")
    # The node's feasible set only touches the ball: its one point is the solution.
    least[-3:] = into_ball(least[-3:] * pb.p_scale[-3:], radius) / pb.p_scale[-3:]
    if violation(problem, least) > 1e-8:
        raise NodeFailure("a node with a norm-bounded hand force is tangent to the ball and could not be solved")
    stats["tangent_nodes"] = stats.get("tangent_nodes", 0) + 1
    return least


def into_ball(F: np.ndarray, radius: float) -> np.ndarray:
    """``F`` moved onto the ball ``|F| <= radius`` when it lies outside by rounding."""
    n = float(np.linalg.norm(F))
    return F * (radius / n) if n > radius else F


def pattern_kkt(pb: Problem, pattern: np.ndarray, node: Node | None = None) -> dict[str, float]:
    """KKT residuals of the plan's QP within its pattern (DAQP's answer and duals).

    ``primal``, ``dual`` and ``gap`` are qpsolvers' primal residual, dual residual and
    duality gap of the reduced QP (scaled variables, including the proximal term);
    NaN where DAQP gave no answer for it. A ``node`` solved in that very pattern gives
    its own residuals (no second solve).
    """
    if node is not None and node.kkt is not None and node.states is not None \
            and np.array_equal(node.states, pattern):
        return dict(node.kkt)
    problem, *_ = node_qp(pb, pattern)
    nan = {"primal": float("nan"), "dual": float("nan"), "gap": float("nan")}
    if problem.P.shape[0] == 0:
        return {"primal": violation(problem, np.zeros(0)), "dual": 0.0, "gap": 0.0}
    if pb.hand_norm is not None:  # Clarabel's residuals of the cone programme
        sol, _, _ = solve_clarabel(problem, pb.p_scale[-3:], pb.hand_norm, 1e-10)
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return nan
        return {"primal": float(sol.r_prim), "dual": float(sol.r_dual),
                "gap": float(abs(sol.obj_val - sol.obj_val_dual))}
    sol = solve_daqp(problem)
    if sol is None or not sol.found or sol.x is None:
        return nan
    return sol.residuals()


def inconsistency(pb: Problem, states: np.ndarray, node: Node) -> np.ndarray:
    """|a_k - clip(h_k(nu))| for open muscles (0 elsewhere)."""
    gap = np.abs(node.a - np.clip(pb.H @ node.y + pb.h_off, 0.0, 1.0))
    return np.where(states == OPEN, gap, 0.0)


def pattern_of(pb: Problem, node: Node) -> np.ndarray:
    """The pattern of the wearer's response at a node's multipliers: each muscle's state under ``h(nu)``."""
    h = pb.H @ node.y + pb.h_off
    return np.where(h <= 0.0, ZERO, np.where(h >= 1.0, SATURATED, FREE)).astype(np.int8)


def branch_and_bound(
    pb: Problem, root: np.ndarray, *, exhaustive: bool, stats: dict, max_nodes: int,
) -> tuple[Node, np.ndarray] | None:
    """Depth-first branch and bound over the open muscles' states: (best node, its pattern).

    A node no solver can decide is split on an open muscle unsolved (its three children
    cover it); a leaf that stays undecided raises :class:`NodeFailure` at the end, unless
    a plan was found (and, with ``exhaustive``, even then: the plan may not be the best).
    """
    best: tuple[Node, np.ndarray] | None = None
    stack = [root.copy()]
    failure: NodeFailure | None = None
    while stack:
        if stats["nodes"] >= max_nodes:
            stats["truncated"] = True
            break
        states = stack.pop()
        try:
            node = solve_node(pb, states, stats)
        except NodeFailure as e:
            stats["unsolved_nodes"] = stats.get("unsolved_nodes", 0) + 1
            open_ = np.flatnonzero(states == OPEN)
            if open_.size == 0:
                failure = e
                continue
            for s in (ZERO, SATURATED, FREE):
                child = states.copy()
                child[open_[0]] = s
                stack.append(child)
            continue
        if node is None:
            continue
        if best is not None and node.value >= best[0].value - 1e-12 * max(1.0, abs(best[0].value)):
            continue
        gap = inconsistency(pb, states, node)
        if gap.max() <= STATE_TOL:
            best = (node, np.where(states == OPEN, pattern_of(pb, node), states).astype(np.int8))
            if not exhaustive:
                break
            continue
        k = int(np.argmax(gap))
        h = float(pb.H[k] @ node.y + pb.h_off[k])
        guess = ZERO if h <= 0.0 else SATURATED if h >= 1.0 else FREE
        # Children pushed so that the guessed state is explored first.
        for s in [t for t in (ZERO, FREE, SATURATED) if t != guess] + [guess]:
            child = states.copy()
            child[k] = s
            stack.append(child)
    if failure is not None and (best is None or exhaustive) and not stats.get("truncated"):
        raise failure
    return best


def torque_search_applies(pb: Problem) -> bool:
    """Whether :func:`torque_search` can decide ``pb`` (finite actuator bounds, targets, no hand-force norm)."""
    return bool(pb.c is not None and pb.E.shape[1] and pb.hand_norm is None and pb.fixed
                and np.all(np.isfinite(pb.p_lo)) and np.all(np.isfinite(pb.p_hi)))


def torque_search(pb: Problem, stats: dict, max_boxes: int,
                   carry: dict[str, Any] | None = None) -> tuple[tuple[Node, np.ndarray] | None, bool]:
    """The bounded-device verdict of :func:`pmfc.feasibility.decide`: ``(plan node or None, proven infeasible)``.

    It applies to finite actuator bounds and no norm-bounded hand force (targets at zero or
    saturated are held by their rows);
    elsewhere, and when it is undecided, the pattern search decides. An infeasible verdict
    sets ``stats["proof"] = "torque boxes"``. ``carry`` (a batch's, frame to frame) holds
    the last proof's :class:`~pmfc.feasibility.SplitTree` under ``"torque_tree"``: this
    search replays it where it fits, and leaves its own there if it is a proof.
    """
    if not torque_search_applies(pb):
        return None, False
    assert pb.c is not None
    idx = np.array(list(pb.fixed), dtype=int)
    alpha = np.array([pb.fixed[j] for j in idx])
    # The pattern search that takes an undecided question may enumerate 3^(open muscles)
    # patterns: where that is within max_boxes it gets the question after TORQUE_BOXES
    # boxes; where it is not (many muscles) it could not finish, and the torque search,
    # far faster there, keeps the whole budget.
    n_open = pb.B.shape[1] - len(pb.fixed)
    small = n_open * np.log(3.0) <= np.log(max(max_boxes, 1))
    d = feasibility.decide(pb.B, pb.c, pb.nu_p, pb.Z, pb.E, pb.p_lo, pb.p_hi, pb.tau, idx, alpha,
                           max_boxes=min(max_boxes, TORQUE_BOXES) if small else max_boxes,
                           replay=None if carry is None else carry.get("torque_tree"))
    stats["torque_boxes"] = stats.get("torque_boxes", 0) + d.boxes
    if d.replayed:
        stats["torque_replayed"] = stats.get("torque_replayed", 0) + d.replayed
    stats["torque_margins"] = (d.root_bound, d.least_gap)
    if carry is not None and d.tree is not None and d.tree.proof:
        carry["torque_tree"] = d.tree
    if d.verdict == "infeasible":
        stats["proof"] = "torque boxes"
        return None, True
    if d.verdict == "feasible" and d.pattern is not None:
        states = d.pattern.astype(np.int8).copy()
        states[idx] = [target_state(al) for al in alpha]
        try:
            node = solve_node(pb, states, stats)
        except NodeFailure:
            node = None
        if node is not None:
            return (node, states), False
    return None, False


def local_improve(pb: Problem, pattern: np.ndarray, node: Node, stats: dict,
                   max_moves: int, together: bool = False) -> tuple[Node, np.ndarray]:
    """Move to neighbouring patterns (one muscle across a boundary) while Phi drops.

    With ``together``, all the moves at a pattern are tried at once first (one QP for
    what single moves take in turn: a quick descent for a guess); the moves of a plan's
    own descent are taken one at a time (greedy jumps can end in worse local optima).
    """
    for _ in range(max_moves):
        h = pb.H @ node.y + pb.h_off
        free, other = pattern == FREE, ~pb.fixed_mask
        to_zero = free & (h <= STATE_TOL) & other
        to_sat = free & (h >= 1.0 - STATE_TOL) & ~to_zero & other
        to_free = (((pattern == ZERO) & (np.abs(h) <= STATE_TOL))
                   | ((pattern == SATURATED) & (np.abs(h - 1.0) <= STATE_TOL))) & other
        target = np.where(to_zero, ZERO, np.where(to_sat, SATURATED, FREE))
        moves = [(int(k), int(target[k])) for k in np.flatnonzero(to_zero | to_sat | to_free)]
        improved = False
        tries = ([moves] if together and len(moves) > 1 else []) + [[m] for m in moves]
        for group in tries:
            trial = pattern.copy()
            for k, s in group:
                trial[k] = s
            try:
                cand = solve_node(pb, trial, stats, confirm=False)
            except NodeFailure:  # a move we cannot evaluate is a move not taken
                continue
            if cand is not None and cand.value < node.value - 1e-12 * max(1.0, abs(node.value)):
                node, pattern = cand, trial
                improved = True
                stats["moves"] += 1
                break
        if not improved:
            break
    return node, pattern
