r"""Pinpointed muscle force control: plans of the assist torque (DESIGN §3.3).

A plan is the assist torque that makes the wearer's own optimum hit chosen muscle
forces.

The wearer answers a joint torque with Crowninshield's optimum, which the response map
(:mod:`pmfc.response`) writes in closed form: in activations ``a = f / fmax`` and the
scaled joint multipliers ``nu`` of :mod:`pmfc.kkt`,

.. math::

    a_j(\nu) = \mathrm{clip}(h_j(\nu), 0, 1), \qquad h_j(\nu) = \frac{b_j^T \nu}{2 c_j},

where ``b_j`` is column ``j`` of ``B = A diag(fmax)``. Every ``nu`` is the wearer's
optimum for the torque ``tau_human = B a(nu)``, so planning is a single-level problem in
``nu`` (and the device's actuator forces ``p``):

.. math::

    \min_{\nu, p}\; \Phi(a(\nu), p) \quad \text{s.t.} \quad
    a_j(\nu) = \alpha_j\ (j \in T), \quad B a(\nu) + E p = \tau_{task}, \quad
    p_{min} \le p \le p_{max},

with the target activations ``alpha_j = f_d,j / fmax_j``, the device's torque set
``{E p}`` (:mod:`pmfc.device`; an ideal device acting on every joint leaves ``tau_assist``
free) and the non-target objective ``Phi`` (default ``sum_k (a_k - a0_k)^2`` over the
non-targets, i.e. ``sum ((f_k - f0_k) / fmax_k)^2``).

Inside one *pattern* -- each muscle at zero (``h_j <= 0``), free (``0 <= h_j <= 1``) or
saturated (``h_j >= 1``) -- ``a(nu)`` is linear and the problem is a convex QP. The
solver searches patterns by branch and bound: a node fixes the states of some
non-target muscles and relaxes the others to ``0 <= a_k <= 1`` with no link to ``nu``
(a superset of every pattern below it). An infeasible relaxation prunes its subtree;
a relaxed solution whose free activations happen to equal ``clip(h(nu))`` is a true
plan and the best one below its node. "Infeasible" therefore means every pattern was
excluded: a proof, not a failed search. Node problems are solved by DAQP; an infeasible
one is confirmed by HiGHS's LP before a subtree is pruned.

The default (``exact=False``) returns the first plan found, improved by moves to
neighbouring patterns while they lower ``Phi`` (optimal within its pattern, certified
by the KKT residuals of that QP); ``exact=True`` runs the branch and bound to the global
optimum of ``Phi``. Both give the same verdict.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp
from scipy.optimize import linprog

from . import kkt
from .device import IdealDevice, LinearDevice, TorqueSet
from .errors import CertificationError
from .estimation import Estimate, estimate
from .model import Model, as_frames
from .targets import resolve_targets

__all__ = ["Plan", "TargetResult", "Verification", "plan", "NONTARGET_OBJECTIVES"]

#: Non-target objectives ``nontarget=`` accepts (see :func:`plan`).
NONTARGET_OBJECTIVES = ("min_change", "relative", "min_assist")

ZERO, FREE, SAT, OPEN = -1, 0, 1, 2
_STATE_NAMES = {ZERO: "zero", FREE: "free", SAT: "saturated"}
#: Activation tolerance of a pattern's bounds and of the consistency of a relaxed node.
_TOL = 1e-9
#: Proximal weight on the variables the objective does not involve (see _plan_one).
_REG = 1e-10


@dataclass(frozen=True)
class TargetResult:
    """One target muscle: what was asked and what the plan gives.

    Attributes
    ----------
    muscle : str
    label : str
        How the target was stated (``"x0.5"``, ``"120 N"``, ``"a=0.2"``).
    nominal : float
        Nominal force ``f0`` [N].
    wanted : float
        Desired force [N].
    achieved : float
        The plan's force [N].
    """

    muscle: str
    label: str
    nominal: float
    wanted: float
    achieved: float

    @property
    def error(self) -> float:
        """``achieved - wanted`` [N]."""
        return self.achieved - self.wanted

    @property
    def relative_error(self) -> float:
        """``(achieved - wanted) / wanted`` (absolute error in fmax units where wanted is 0)."""
        return self.error / self.wanted if self.wanted > 0 else self.error


@dataclass(frozen=True)
class Verification:
    """The re-solve check of a plan: ``pmfc.estimate(model, q, tau_human)`` against it.

    Attributes
    ----------
    forces_error : float
        ``max_j |f_est,j - f_plan,j| / fmax_j``.
    target_error : float
        Largest relative target error of the re-solved forces (absolute in fmax units
        for zero targets).
    balance_error : float
        ``max_i |tau_human + tau_assist - tau_task|_i`` [N·m].
    device_error : float
        Largest violation of the device's force bounds [N], or of ``E p = tau_assist``
        [N·m].
    ok : bool
        All within tolerance: 1e-6 for forces and targets; torques balance to 1e-9
        and the device to 1e-8 of the muscles' joint capacity ``sum_j |A_ij| fmax_j``.
    """

    forces_error: float
    target_error: float
    balance_error: float
    device_error: float
    ok: bool


@dataclass(frozen=True, repr=False)
class Plan:
    """A plan: the assist torque and the wearer's resulting muscle forces.

    Attributes
    ----------
    feasible : bool
        Whether the targets are met exactly (``status == "feasible"``).
    status : str
        ``"feasible"``, ``"relaxed"`` (the nearest plan, ``relax=True``) or ``"infeasible"``.
    reasons : tuple of str
        Readable diagnostics (why infeasible, what bounds the plan).
    muscles, coordinates : tuple of str
    q : ndarray, shape (M,)
        Posture [rad].
    tau_task, tau_human, tau_assist : ndarray, shape (M,)
        Torques [N·m]: ``tau_human + tau_assist == tau_task``.
    eta : ndarray, shape (M,)
        Joint multipliers of the wearer's response (DESIGN §3.2), [N/m⁵].
    forces : ndarray, shape (N,)
        The wearer's muscle forces under the plan [N].
    nominal : Estimate
        The unassisted estimate (``tau_assist = 0``).
    ratios : ndarray, shape (N,)
        ``forces / nominal.forces`` (NaN where the nominal force is zero).
    targets : tuple of TargetResult
    nontarget_change : float
        The non-target objective's value.
    device_forces : ndarray, shape (K,)
        Actuator forces [N] (joint torques [N·m] for an ideal device).
    actuators : tuple of str
    states : ndarray of int8, shape (N,)
        Each muscle's state under the plan: -1 zero, 0 free, 1 saturated.
    certificate : dict
        KKT residuals of the plan's QP in its pattern, and search statistics.
    """

    feasible: bool
    status: str
    reasons: tuple[str, ...]
    muscles: tuple[str, ...]
    coordinates: tuple[str, ...]
    q: np.ndarray
    tau_task: np.ndarray
    tau_human: np.ndarray
    tau_assist: np.ndarray
    eta: np.ndarray
    forces: np.ndarray
    nominal: Estimate
    ratios: np.ndarray
    targets: tuple[TargetResult, ...]
    nontarget_change: float
    device_forces: np.ndarray
    actuators: tuple[str, ...]
    states: np.ndarray
    certificate: dict = field(default_factory=dict)
    _model: Model | None = None
    _torque_set: TorqueSet | None = None

    @property
    def change(self) -> np.ndarray:
        """Rate of change of every muscle, ``forces / nominal - 1`` (the seed's Fig. 7)."""
        return self.ratios - 1.0

    def verify(self) -> Verification:
        """Re-solve the wearer's problem for ``tau_human`` and compare with the plan.

        Returns
        -------
        Verification
            ``ok`` when ``pmfc.estimate(model, q, tau_human)`` gives the plan's forces
            to 1e-6·fmax, every target to 1e-6 relative, the torques balance and the
            device's limits hold.
        """
        if self._model is None or self._torque_set is None:
            raise ValueError("this plan carries no model to verify against")
        model, ts = self._model, self._torque_set
        fmax = model.fmax
        est = estimate(model, self.q, self.tau_human)
        ferr = float(np.max(np.abs(est.forces - self.forces) / fmax))
        terr = 0.0
        for t in self.targets:
            j = self.muscles.index(t.muscle)
            e = est.forces[j] - t.wanted
            terr = max(terr, abs(e) / t.wanted if t.wanted > 1e-9 * fmax[j] else abs(e) / fmax[j])
        cap = np.abs(model.moment_arms(self.q) * fmax).sum(axis=1) + 1.0
        balance = float(np.max(np.abs(self.tau_human + self.tau_assist - self.tau_task)))
        dev = float(max(
            np.max(np.abs(ts.E @ self.device_forces - self.tau_assist), initial=0.0),
            np.max(np.maximum(ts.lower - self.device_forces, 0.0), initial=0.0),
            np.max(np.maximum(self.device_forces - ts.upper, 0.0), initial=0.0),
        ))
        ok = ferr <= 1e-6 and balance <= 1e-9 * cap.max() and dev <= 1e-8 * (cap.max() + 1.0)
        if self.status == "feasible":
            ok = ok and terr <= 1e-6
        return Verification(ferr, float(terr), balance, dev, bool(ok))

    def table(self) -> str:
        """Every muscle's nominal and planned force [N] and rate of change, targets marked."""
        tnames = {t.muscle: t for t in self.targets}
        w = max(len(m) for m in self.muscles)
        lines = [f"{'muscle':<{w}}  {'nominal [N]':>11}  {'plan [N]':>9}  {'change':>8}  target"]
        for j, m in enumerate(self.muscles):
            ch = self.change[j]
            chs = f"{ch:+8.3f}" if np.isfinite(ch) else "     n/a"
            t = tnames.get(m)
            mark = f"{t.label} (wanted {t.wanted:.3f} N)" if t else ""
            lines.append(f"{m:<{w}}  {self.nominal.forces[j]:11.3f}  {self.forces[j]:9.3f}  {chs}  {mark}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        head = f"<pmfc.Plan {self.status}: tau_assist = {np.round(self.tau_assist, 4).tolist()} N·m>"
        body = "\n".join(f"  - {r}" for r in self.reasons)
        return head + ("\n" + body if body else "") + "\n" + self.table()


# -- the search -------------------------------------------------------------------------
@dataclass
class _Problem:
    """The planning problem in scaled variables ``x = [nu (M), a (N), p (K)]``."""

    B: np.ndarray  # (M, N)
    H: np.ndarray  # (N, M): h = H nu
    tau: np.ndarray  # (M,)
    E: np.ndarray  # (M, K)
    p_lo: np.ndarray
    p_hi: np.ndarray
    fixed: dict[int, float]  # target muscle -> alpha
    P: np.ndarray  # objective 1/2 x^T P x + q^T x + const
    qvec: np.ndarray
    const: float

    @property
    def sizes(self) -> tuple[int, int, int]:
        return self.B.shape[0], self.B.shape[1], self.E.shape[1]


def _target_state(alpha: float) -> int:
    if alpha <= _TOL:
        return ZERO
    if alpha >= 1.0 - _TOL:
        return SAT
    return FREE


def _node_qp(pb: _Problem, states: np.ndarray) -> qpsolvers.Problem:
    """The QP of a node: ``states[j]`` in ZERO/FREE/SAT fixes muscle j, OPEN relaxes it."""
    M, N, K = pb.sizes
    n = M + N + K
    lb = np.concatenate([np.full(M, -np.inf), np.zeros(N), pb.p_lo])
    ub = np.concatenate([np.full(M, np.inf), np.ones(N), pb.p_hi])
    A_rows, b_rows, G_rows, h_rows = [], [], [], []
    # Torque balance: B a + E p = tau.
    A_rows.append(np.hstack([np.zeros((M, M)), pb.B, pb.E]))
    b_rows.append(pb.tau)
    for j in range(N):
        s = states[j]
        if j in pb.fixed:
            lb[M + j] = ub[M + j] = pb.fixed[j]
        if s == FREE:  # a_j = h_j(nu)
            row = np.zeros(n)
            row[:M] = -pb.H[j]
            row[M + j] = 1.0
            A_rows.append(row[None])
            b_rows.append(np.zeros(1))
        elif s == ZERO:  # a_j = 0, h_j <= 0
            lb[M + j] = ub[M + j] = 0.0
            row = np.zeros(n)
            row[:M] = pb.H[j]
            G_rows.append(row[None])
            h_rows.append(np.zeros(1))
        elif s == SAT:  # a_j = 1, h_j >= 1
            lb[M + j] = ub[M + j] = 1.0
            row = np.zeros(n)
            row[:M] = -pb.H[j]
            G_rows.append(row[None])
            h_rows.append(-np.ones(1))
    A = np.vstack(A_rows)
    b = np.concatenate(b_rows)
    G = np.vstack(G_rows) if G_rows else None
    h = np.concatenate(h_rows) if h_rows else None
    return qpsolvers.Problem(pb.P, pb.qvec, G, h, A, b, lb, ub)


def _lp_feasible(problem: qpsolvers.Problem) -> bool:
    """Whether the node's constraints admit a point (HiGHS LP; exact verdict)."""
    bounds = list(zip(problem.lb, problem.ub, strict=True))
    bounds = [(None if not np.isfinite(lo) else lo, None if not np.isfinite(hi) else hi) for lo, hi in bounds]
    res = linprog(np.zeros(len(bounds)), A_ub=problem.G, b_ub=problem.h, A_eq=problem.A, b_eq=problem.b,
                  bounds=bounds, method="highs")
    return res.status == 0


def _solve_node(pb: _Problem, states: np.ndarray, stats: dict) -> tuple[float, np.ndarray, Any] | None:
    """Solve a node: (objective, x, solution) or None when the node is infeasible."""
    problem = _node_qp(pb, states)
    stats["nodes"] += 1
    try:
        sol = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-11)
    except Exception:  # noqa: BLE001 - a backend failure is decided by the LP below
        sol = None
    if sol is None or not sol.found or sol.x is None:
        if not _lp_feasible(problem):
            stats["pruned_infeasible"] += 1
            return None
        sparse = qpsolvers.Problem(*(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m
                                     for m in (problem.P, problem.q, problem.G, problem.h, problem.A,
                                               problem.b, problem.lb, problem.ub)))
        sol = qpsolvers.solve_problem(sparse, solver="clarabel")
        if sol.x is None:
            raise CertificationError("a feasible node QP could not be solved by DAQP or Clarabel")
    x = sol.x
    val = float(0.5 * x @ pb.P @ x + pb.qvec @ x + pb.const)
    return val, x, sol


def _inconsistency(pb: _Problem, states: np.ndarray, x: np.ndarray) -> np.ndarray:
    """|a_k - clip(h_k(nu))| for open muscles (0 elsewhere)."""
    M, N, _ = pb.sizes
    h = pb.H @ x[:M]
    gap = np.abs(x[M:M + N] - np.clip(h, 0.0, 1.0))
    return np.where(states == OPEN, gap, 0.0)


def _pattern_of(pb: _Problem, x: np.ndarray) -> np.ndarray:
    M, N, _ = pb.sizes
    h = pb.H @ x[:M]
    return np.where(h <= 0.0, ZERO, np.where(h >= 1.0, SAT, FREE)).astype(np.int8)


def _branch_and_bound(
    pb: _Problem, root: np.ndarray, *, exhaustive: bool, stats: dict, max_nodes: int,
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """Depth-first branch and bound over the open muscles' states."""
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    stack = [root.copy()]
    while stack:
        if stats["nodes"] >= max_nodes:
            stats["truncated"] = True
            break
        states = stack.pop()
        node = _solve_node(pb, states, stats)
        if node is None:
            continue
        val, x, _ = node
        if best is not None and val >= best[0] - 1e-12 * max(1.0, abs(best[0])):
            continue
        gap = _inconsistency(pb, states, x)
        if gap.max() <= _TOL:
            best = (val, x, np.where(states == OPEN, _pattern_of(pb, x), states).astype(np.int8))
            if not exhaustive:
                break
            continue
        k = int(np.argmax(gap))
        h = float(pb.H[k] @ x[: pb.sizes[0]])
        guess = ZERO if h <= 0.0 else SAT if h >= 1.0 else FREE
        # Children pushed so that the guessed state is explored first.
        for s in [t for t in (ZERO, FREE, SAT) if t != guess] + [guess]:
            child = states.copy()
            child[k] = s
            stack.append(child)
    return best


def _local_improve(pb: _Problem, pattern: np.ndarray, val: float, x: np.ndarray, stats: dict,
                   max_moves: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Move to neighbouring patterns (one muscle across a boundary) while Phi drops."""
    M, N, _ = pb.sizes
    for _ in range(max_moves):
        h = pb.H @ x[:M]
        moves = []
        for k in range(N):
            if k in pb.fixed:
                continue
            s = pattern[k]
            if s == FREE and h[k] <= _TOL:
                moves.append((k, ZERO))
            elif s == FREE and h[k] >= 1.0 - _TOL:
                moves.append((k, SAT))
            elif s in (ZERO, SAT) and abs(h[k] - (0.0 if s == ZERO else 1.0)) <= _TOL:
                moves.append((k, FREE))
        improved = False
        for k, s in moves:
            trial = pattern.copy()
            trial[k] = s
            node = _solve_node(pb, trial, stats)
            if node is not None and node[0] < val - 1e-12 * max(1.0, abs(val)):
                val, x, _ = node
                pattern = trial
                improved = True
                stats["moves"] += 1
                break
        if not improved:
            break
    return val, x, pattern


# -- the public function ---------------------------------------------------------------
def plan(
    model: Model,
    q: Any,
    tau_task: Any,
    targets: Mapping[str, Any],
    *,
    device: IdealDevice | LinearDevice | None = None,
    hand_force: Any = None,
    nontarget: str = "min_change",
    relax: bool | float = False,
    exact: bool = False,
    max_nodes: int = 200_000,
) -> Plan | list[Plan]:
    r"""Plan the assist torque that makes chosen muscles carry chosen forces.

    Parameters
    ----------
    model : Model
        The wearer's musculoskeletal model.
    q : array_like, shape (M,) or (T, M)
        Posture(s) [rad].
    tau_task : array_like, shape (M,) or (T, M)
        Joint torques the task needs [N·m] (e.g. ``model.joint_torques(q, hand_force=...)``);
        ``tau_human + tau_assist = tau_task``.
    targets : mapping
        Muscle name -> ratio to the nominal force (a number, ``{"BRA": 0.5}``),
        :class:`pmfc.Force` [N] or :class:`pmfc.Activation`.
    device : IdealDevice, LinearDevice or None
        The assist device; ``None`` is an ideal device acting on every joint.
    hand_force : None
        Reserved for the wearer's force on a handle as a decision variable (not yet
        supported: anything but ``None`` raises ``NotImplementedError``).
    nontarget : {"min_change", "relative", "min_assist"}
        What to minimise among the plans that hit the targets:
        ``"min_change"``: ``sum_k ((f_k - f0_k) / fmax_k)^2`` over the non-targets;
        ``"relative"``: ``sum_k ((f_k - f0_k) / max(f0_k, 0.01 fmax_k))^2``;
        ``"min_assist"``: ``sum_i tau_assist,i^2`` [N²·m²].
    relax : bool or float
        If the targets cannot be met, return the nearest plan instead (Gallagher, Ding
        & Ueda 2013): minimise ``w * sum_j ((f_j - f_d,j) / max(f_d,j, 0.01 fmax_j))^2``
        over the targets plus the non-target objective, under the same constraints;
        ``w`` is 1000 for ``True`` or the number given.
    exact : bool
        Search all patterns for the global optimum of the non-target objective
        (exponential in the worst case; meant for small models and checks). The
        verdict is exact either way.
    max_nodes : int
        Node limit of the search; reaching it raises ``RuntimeError`` rather than
        returning an unproven verdict.

    Returns
    -------
    Plan or list of Plan
        One plan, or one per frame for a batch (each with the same guarantees).

    Raises
    ------
    UnknownMuscleError
        For a target muscle the model does not have.
    pmfc.targets.TargetError
        For a malformed target, or a ratio on a muscle whose nominal force is zero.
    InfeasibleTorqueError
        If the muscles alone cannot produce ``tau_task`` (no nominal state exists).
    """
    if hand_force is not None:
        raise NotImplementedError("hand_force as a decision variable is not supported yet")
    if nontarget not in NONTARGET_OBJECTIVES:
        raise ValueError(f"nontarget must be one of {NONTARGET_OBJECTIVES}, got {nontarget!r}")
    Q, q_batch = model.check_posture(q)
    Tau, tau_batch = as_frames(tau_task, model.n_coordinates, "tau_task", model.coordinates)
    if q_batch or tau_batch:
        T = max(len(Q), len(Tau))
        if len(Q) not in (1, T) or len(Tau) not in (1, T):
            raise ValueError(f"q has {len(Q)} frames but tau_task has {len(Tau)}")
        Q = np.broadcast_to(Q, (T, Q.shape[1]))
        Tau = np.broadcast_to(Tau, (T, Tau.shape[1]))
        out, warm = [], None
        for t in range(T):
            p = _plan_one(model, Q[t], Tau[t], targets, device, nontarget, relax, exact, max_nodes, warm)
            warm = p.states
            out.append(p)
        return out
    return _plan_one(model, Q[0], Tau[0], targets, device, nontarget, relax, exact, max_nodes, None)


def _plan_one(
    model: Model, q: np.ndarray, tau: np.ndarray, targets: Mapping[str, Any],
    device: IdealDevice | LinearDevice | None, nontarget: str, relax: bool | float, exact: bool,
    max_nodes: int, warm: np.ndarray | None,
) -> Plan:
    nominal = estimate(model, q, tau)
    fmax = model.fmax
    idx, desired, labels = resolve_targets(targets, model.muscles, nominal.forces, fmax)
    dev = device if device is not None else IdealDevice()
    ts = dev.torque_set(model, q)
    M, N, K = model.n_coordinates, model.n_muscles, ts.E.shape[1]
    B = np.asarray(nominal.moment_arms) * fmax
    c = (fmax / (model.specific_tension * model.pcsa)) ** 2
    H = (B / (2.0 * c)).T
    a0 = np.asarray(nominal.activations)
    alpha = desired / fmax[idx]
    reasons: list[str] = []
    over = [model.muscles[j] for j, al in zip(idx, alpha, strict=True) if al > 1.0 + _TOL]
    if over:
        reasons.append("target beyond fmax: " + ", ".join(
            f"{m} wants {d:.4g} N > fmax {fmax[model.muscle_index(m)]:.4g} N"
            for m, d in zip([model.muscles[j] for j in idx], desired, strict=True) if m in over))

    # Objective 1/2 x^T P x + q^T x + const over x = [nu, a, p].
    n = M + N + K
    P = np.zeros((n, n))
    qv = np.zeros(n)
    const = 0.0
    nt = np.setdiff1d(np.arange(N), idx)
    if nontarget in ("min_change", "relative"):
        w = np.ones(N) if nontarget == "min_change" else 1.0 / np.maximum(a0, 0.01) ** 2
        for k in nt:
            P[M + k, M + k] += 2.0 * w[k]
            qv[M + k] += -2.0 * w[k] * a0[k]
            const += w[k] * a0[k] ** 2
    else:  # min_assist: |E p|^2, with p in N (or N·m)
        P[M + N:, M + N:] += 2.0 * ts.E.T @ ts.E
    # DAQP, the node solver, is exact for strictly convex QPs: a tiny proximal term on
    # the variables the objective leaves flat (nu, p, targets) makes it so, and picks
    # the least-norm point among equally good ones.
    P_true = P.copy()
    flat = np.diag(P) == 0.0
    P[flat, flat] = _REG
    stats = {"nodes": 0, "pruned_infeasible": 0, "moves": 0, "truncated": False}

    def search(pb: _Problem) -> tuple[float, np.ndarray, np.ndarray] | None:
        root = np.full(N, OPEN, dtype=np.int8)
        for j, al in pb.fixed.items():
            root[j] = _target_state(al)
        # First guess: the warm-start (previous frame's) or nominal pattern, targets fixed.
        guess = (warm if warm is not None else np.asarray(nominal.active_set)).astype(np.int8).copy()
        guess[list(pb.fixed)] = root[list(pb.fixed)]
        found = None
        if not exact:
            node = _solve_node(pb, guess, stats)
            if node is not None:
                found = (node[0], node[1], guess)
        if found is None:
            found = _branch_and_bound(pb, root, exhaustive=exact, stats=stats, max_nodes=max_nodes)
            if stats["truncated"]:
                raise RuntimeError(
                    f"the pattern search reached max_nodes={max_nodes} without a proof; raise max_nodes "
                    "or use fewer open muscles (exact=False)")
        if found is None:
            return None
        val, x, pattern = found
        if not exact:
            val, x, pattern = _local_improve(pb, pattern, val, x, stats, max_moves=4 * N)
        return val, x, pattern

    fixed = {int(j): float(al) for j, al in zip(idx, alpha, strict=True)}
    result = None
    status = "infeasible"
    if not over:
        pb = _Problem(B, H, tau, ts.E, ts.lower, ts.upper, fixed, P, qv, const)
        result = search(pb)
        if result is not None:
            status = "feasible"
    if result is None:
        reasons.extend(_diagnose(model, B, H, tau, ts, idx, alpha, labels, nominal))
        # The nearest plan: targets become soft.
        wt = 1000.0 if relax is True else float(relax) if relax else 1000.0
        Pr, qr, cr = P.copy(), qv.copy(), const
        for j, al in zip(idx, alpha, strict=True):
            s = 1.0 / max(al, 0.01) ** 2
            Pr[M + j, M + j] += 2.0 * wt * s
            qr[M + j] += -2.0 * wt * s * al
            cr += wt * s * al**2
        pb = _Problem(B, H, tau, ts.E, ts.lower, ts.upper, {}, Pr, qr, cr)
        result = search(pb)
        if result is None:
            reasons.append("the device cannot even keep the task without changing any muscle: "
                           "no plan satisfies its limits")
        elif relax:
            status = "relaxed"
    out = _package(model, q, tau, nominal, ts, idx, desired, labels, status, reasons, result, stats, B, H,
                   fixed if status == "feasible" else {})
    if result is not None:  # the non-target objective itself, without the proximal term
        x = np.concatenate([out.eta * 2.0 / model.specific_tension**2, out.forces / fmax, out.device_forces])
        value = float(0.5 * x @ P_true @ x + qv @ x + const)
        out.certificate["objective"] = value
        object.__setattr__(out, "nontarget_change", value)
    return out


def _diagnose(model: Model, B: np.ndarray, H: np.ndarray, tau: np.ndarray, ts: TorqueSet, idx: np.ndarray,
              alpha: np.ndarray, labels: list[str], nominal: Estimate) -> list[str]:
    """Why targets cannot be met: the consistency of the targets and the device."""
    out = []
    free = [(j, al) for j, al in zip(idx, alpha, strict=True) if _TOL < al < 1.0 - _TOL]
    if free:
        HT = H[[j for j, _ in free]]
        rhs = np.array([al for _, al in free])
        rank = np.linalg.matrix_rank(HT)
        nu, *_ = np.linalg.lstsq(HT, rhs, rcond=None)
        resid = float(np.linalg.norm(HT @ nu - rhs))
        if resid > 1e-9 * max(1.0, float(np.linalg.norm(rhs))):
            names = ", ".join(model.muscles[j] for j, _ in free)
            out.append(
                f"targets {names} are inconsistent: {len(free)} free targets but rank(A_T) = {rank}; "
                f"least-squares residual {resid:.3g} in activations")
    unact = np.flatnonzero(~np.any(ts.E != 0, axis=1))
    if unact.size:
        out.append("no assist at " + ", ".join(model.coordinates[i] for i in unact)
                   + ": the muscles must make the task torque there alone")
    if np.any(np.isfinite(ts.lower)) or np.any(np.isfinite(ts.upper)):
        out.append(f"device force limits: {np.round(ts.lower, 3).tolist()} <= p <= {np.round(ts.upper, 3).tolist()}")
    return out


def _package(model: Model, q: np.ndarray, tau: np.ndarray, nominal: Estimate, ts: TorqueSet, idx: np.ndarray,
             desired: np.ndarray, labels: list[str], status: str, reasons: list[str],
             result: tuple[float, np.ndarray, np.ndarray] | None, stats: dict, B: np.ndarray, H: np.ndarray,
             fixed: dict[int, float]) -> Plan:
    M, N, K = model.n_coordinates, model.n_muscles, ts.E.shape[1]
    fmax = model.fmax
    if result is None:  # no plan at all: report the nominal state
        a = np.asarray(nominal.activations)
        nu = np.asarray(nominal.eta) * 2.0 / model.specific_tension**2
        p = np.zeros(K)
        val = float("nan")
        pattern = np.asarray(nominal.active_set).astype(np.int8)
        tau_assist = np.zeros(M)
    else:
        val, x, pattern = result
        nu = x[:M].copy()
        # Polish: the smallest change of nu that meets the free targets' equalities
        # h_j(nu) = alpha_j to rounding (the QP meets them to its tolerance).
        free_t = [j for j, al in fixed.items() if _target_state(al) == FREE]
        if free_t:
            HT = H[free_t]
            nu += np.linalg.lstsq(HT, np.array([fixed[j] for j in free_t]) - HT @ nu, rcond=None)[0]
        a = np.clip(H @ nu, 0.0, 1.0)  # the wearer's exact response to nu
        p = x[M + N:]
        tau_assist = tau - B @ a
        # Actuator forces that make tau_assist exactly (least squares within the QP's answer).
        if K:
            dp, *_ = np.linalg.lstsq(ts.E, tau_assist - ts.E @ p, rcond=None)
            p = np.clip(p + dp, ts.lower, ts.upper)
    forces = a * fmax
    tau_human = tau - tau_assist
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(nominal.forces > 1e-9 * fmax, forces / np.asarray(nominal.forces), np.nan)
    tres = tuple(
        TargetResult(model.muscles[j], lab, float(nominal.forces[j]), float(d), float(forces[j]))
        for j, d, lab in zip(idx, desired, labels, strict=True)
    )
    if status != "feasible" and result is not None:
        for t in tres:
            if abs(t.relative_error) > 1e-6:
                reasons.append(f"{t.muscle}: wanted {t.wanted:.4g} N ({t.label}), the nearest plan gives "
                               f"{t.achieved:.4g} N ({100 * t.relative_error:+.2f} %)")
    if result is not None and K and np.any(np.isfinite(ts.lower) | np.isfinite(ts.upper)):
        at = [f"{ts.actuators[k]} at {'force_min' if abs(p[k] - ts.lower[k]) < 1e-9 else 'force_max'}"
              for k in range(K)
              if abs(p[k] - ts.lower[k]) < 1e-9 * max(1, abs(ts.lower[k])) or
              abs(p[k] - ts.upper[k]) < 1e-9 * max(1, abs(ts.upper[k]))]
        if at:
            reasons.append("device limits hit: " + ", ".join(at))
    certificate = dict(stats)
    certificate["objective"] = val
    states = np.where(a <= 0.0, kkt.ZERO, np.where(a >= 1.0, kkt.SATURATED, kkt.FREE)).astype(np.int8)
    out = Plan(
        feasible=status == "feasible", status=status, reasons=tuple(reasons), muscles=model.muscles,
        coordinates=model.coordinates, q=q.copy(), tau_task=tau.copy(), tau_human=tau_human,
        tau_assist=tau_assist, eta=model.specific_tension**2 * nu / 2.0, forces=forces, nominal=nominal,
        ratios=ratios, targets=tres, nontarget_change=val, device_forces=p, actuators=ts.actuators,
        states=states if result is not None else pattern, certificate=certificate, _model=model, _torque_set=ts,
    )
    if result is not None:
        ver = out.verify()
        certificate["verification"] = ver
        if not ver.ok:
            raise CertificationError(f"the plan failed its re-solve check: {ver}")
    return out
