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
excluded: a proof, not a failed search. Node problems are solved by DAQP (HiGHS's
active-set QP where DAQP gives up) with a 1e-10 proximal term on the multipliers and on
the variables the objective leaves flat; an infeasible one is confirmed by HiGHS's LP
(rows scaled to unit size, 1e-9 tolerance) before a subtree is pruned. With a
norm-bounded hand force a node is a second-order cone programme, solved by Clarabel;
it is pruned only on HiGHS's verdict for its box relaxation or on the least hand force
its other constraints allow (a QP with its duality gap checked). Free targets are met
through a null-space basis of their equalities, so they hold to rounding.

The default (``exact=False``) first tries the nominal (or previous frame's) pattern, then
guesses by pattern iteration (a pattern's QP without its inequalities; its multipliers'
own pattern is the next guess), on the targets' problem and then on the soft-target
problem, then a pattern from a descent on the soft-target problem. If none is a plan
and the device is bounded (finite actuator limits, no norm-bounded hand force), the
question goes to :func:`pmfc.feasibility.decide`, a branch and bound over the wearer's
torque whose bounds tighten quadratically with the box size: it proves infeasibility,
or returns a pattern that is a plan. Elsewhere, or where it reaches its limit, the
pattern search above looks for the first plan. The plan found is then improved by moves
to neighbouring patterns while they lower ``Phi`` (the node QP's optimum within its
pattern). ``exact=True`` runs the pattern branch and bound alone, to the global optimum
of ``Phi`` (up to the proximal term). Both give the same verdict (property tests check
it). Every plan returned has passed :meth:`Plan.verify`. Both searches are exponential
in the worst case: with bounded devices on large models a barely infeasible case can
take seconds, and a search can stop at ``max_nodes`` (an error, never an unproven
verdict).
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import daqp
import numpy as np
import qpsolvers
import scipy.sparse as sp
from scipy.linalg.lapack import dgesdd

from . import feasibility, kkt
from .device import Device, IdealDevice, TorqueDevice, TorqueSet, _bounded_lsq
from .errors import CertificationError, UnknownMuscleError
from .estimation import Estimate, _estimate_model, _newton_frame, _scaled_problem, estimate
from .model import Model, as_frames
from .solvers.highs import silence_banner, solve_lp
from .targets import resolve_targets

__all__ = ["Plan", "TargetResult", "Verification", "HandForceBounds", "plan", "NONTARGET_OBJECTIVES"]

#: Non-target objectives ``nontarget=`` accepts (see :func:`plan`).
NONTARGET_OBJECTIVES = ("min_change", "relative", "min_assist")


def _check_nontarget(model: Model, nontarget: Any) -> str | np.ndarray:
    """``nontarget=`` checked: one of :data:`NONTARGET_OBJECTIVES`, or per-muscle weights ``(N,)``.

    A mapping ``{muscle: weight}`` gives the weighted change: weights are dimensionless,
    finite and >= 0, and muscles it does not name weigh 1.
    """
    if isinstance(nontarget, str):
        if nontarget not in NONTARGET_OBJECTIVES:
            raise ValueError(f"nontarget must be one of {NONTARGET_OBJECTIVES} or a mapping muscle -> weight, "
                             f"got {nontarget!r}")
        return nontarget
    if isinstance(nontarget, np.ndarray) and nontarget.shape == (model.n_muscles,) and nontarget.dtype.kind == "f":
        if not np.all(np.isfinite(nontarget) & (nontarget >= 0)):  # per-muscle weights, in the model's order
            raise ValueError("nontarget weights must be finite and >= 0, one per muscle")
        return nontarget
    if not isinstance(nontarget, Mapping):
        raise ValueError(f"nontarget must be one of {NONTARGET_OBJECTIVES} or a mapping muscle -> weight, "
                         f"got {type(nontarget).__name__}")
    w = np.ones(model.n_muscles)
    for name, val in nontarget.items():
        if name not in model.muscles:
            raise UnknownMuscleError(name, model.muscles)
        try:
            v = float(val)
        except (TypeError, ValueError):
            raise ValueError(f"nontarget[{name!r}] must be a weight (a number >= 0), got {val!r}") from None
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"nontarget[{name!r}] must be a finite weight >= 0, got {v}")
        w[model.muscle_index(name)] = v
    return w


def _nontarget_label(nontarget: str | np.ndarray, muscles: tuple[str, ...]) -> str:
    """A one-line name of the non-target objective (for reports and file attributes)."""
    if isinstance(nontarget, str):
        return nontarget
    named = {m: float(w) for m, w in zip(muscles, nontarget, strict=True) if w != 1.0}
    return "weighted " + ", ".join(f"{m}={w:g}" for m, w in named.items()) if named else "weighted (all 1)"

ZERO, FREE, SAT, OPEN = -1, 0, 1, 2
_STATE_NAMES = {ZERO: "zero", FREE: "free", SAT: "saturated"}
#: Activation tolerance of a pattern's bounds and of the consistency of a relaxed node.
_TOL = 1e-9
#: Proximal weight on the variables the objective does not involve (see _plan_one).
_REG = 1e-10
#: Boxes the torque-space search may take before the pattern search gets the question
#: (where the pattern search could enumerate every pattern; see _torque_search).
_TORQUE_BOXES = 5000
#: Steps of the pattern iteration that guesses a plan's pattern after the nominal one.
_RELAXED_STEPS = 3
#: Steps of the same iteration on the soft-target problem, the next guess.
_SOFT_STEPS = 8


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
        Largest relative target error of the re-solved forces beyond the estimator's
        certified accuracy, ``max(|f_est - f_d| - 1e-9 fmax, 0) / f_d`` (in fmax units
        for zero targets).
    balance_error : float
        ``max_i`` of ``|A f_plan - tau_human|_i`` and ``|tau_human + tau_assist -
        tau_task|_i`` [N·m].
    device_error : float
        Largest violation of the device's force bounds [N], or of ``E p = tau_assist``
        [N·m].
    ok : bool
        All within tolerance: 1e-6 for forces and targets; torques balance to 1e-9
        and the device to 1e-8 of the muscles' joint capacity ``sum_j |A_ij| fmax_j``;
        a hand force within its bounds to 1e-9 [N] and ``tau_task = tau_given + J^T F``
        to 1e-9 of that capacity.
    hand_error : float
        With a hand force: the largest of its box or norm bound's violation [N] and of
        ``|tau_task - tau_given - J(q)^T F| / max_i cap_i`` for the task torque
        ``tau_given`` given to :func:`plan`; 0 without one.
    """

    forces_error: float
    target_error: float
    balance_error: float
    device_error: float
    ok: bool
    hand_error: float = 0.0


def _verification_errors(model: Model, est_forces: np.ndarray, A: np.ndarray, forces: np.ndarray, idx: np.ndarray,
                         wanted: np.ndarray, tau_task: np.ndarray, tau_human: np.ndarray, tau_assist: np.ndarray,
                         device_forces: np.ndarray, ts: TorqueSet) -> tuple[np.ndarray, ...]:
    """The re-solve check's errors of ``n`` plans at once (``Verification``'s fields), and the capacity.

    ``est_forces`` (n, N) are the estimator's forces for ``tau_human`` (n, M), ``A`` its
    moment arms ((M, N) or (n, M, N)); ``forces`` (n, N), ``wanted`` (n, T) at muscles
    ``idx``, ``device_forces`` (n, K) of the device torque set ``ts``. Returns arrays over
    the plans: ``(forces_error, target_error, balance_error, device_error, cap)`` with
    ``cap = max_i sum_j |A_ij| fmax_j + 1`` [N·m].
    """
    fmax = model.fmax
    ferr = (np.abs(est_forces - forces) / fmax).max(axis=1)
    # Target errors relative to the wanted force, counting the estimator's own certified
    # accuracy (1e-9 fmax): a target of a nearly idle muscle cannot be checked closer.
    e = np.maximum(np.abs(est_forces[:, idx] - wanted) - 1e-9 * fmax[idx], 0.0)
    terr = np.where(wanted > 0, e / np.where(wanted > 0, wanted, 1.0), e / fmax[idx]).max(axis=1, initial=0.0)
    cap = np.zeros_like(ferr) + (np.abs(A * fmax).sum(axis=-1).max(axis=-1) + 1.0)  # (n,)
    balance = np.maximum(np.abs(tau_human + tau_assist - tau_task).max(axis=1),
                         np.abs(np.matmul(A, forces[..., None])[..., 0] - tau_human).max(axis=1))
    P = device_forces
    dev = np.maximum.reduce([
        np.abs(P @ ts.E.T - tau_assist).max(axis=1, initial=0.0),
        (ts.lower - P).max(axis=1, initial=0.0),
        (P - ts.upper).max(axis=1, initial=0.0)])
    return ferr, terr, balance, dev, cap


def _verification_ok(ferr: Any, terr: Any, balance: Any, dev: Any, cap: Any, check_targets: bool = True) -> Any:
    """``Verification.ok``'s tolerances (elementwise): see :class:`Verification`."""
    ok = (ferr <= 1e-6) & (balance <= 1e-9 * cap) & (dev <= 1e-8 * (cap + 1.0))
    return ok & (terr <= 1e-6) if check_targets else ok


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
    hand_force : ndarray, shape (3,), or None
        With ``hand_force`` bounds given: the force the wearer exerts on the handle [N],
        world frame, chosen by the plan (``tau_task`` then includes ``J^T F``).
    pressures : ndarray, shape (K,), or None
        With a pneumatic :class:`~pmfc.Device`: the pressure command of each actuator
        [Pa] that makes ``device_forces`` at this posture (``device.pressures``).
    certificate : dict
        Search statistics (nodes solved, pruned as infeasible, pattern moves, backend
        fallbacks, ``relaxed_qps`` of the pattern iteration and ``soft_qps`` of its run on
        the soft-target problem, ``first_pattern``: which step found the first pattern of
        the returned plan (the nearest plan's where the targets cannot be met) --
        ``"nominal"`` or ``"warm start"``, ``"pattern iteration"``, ``"soft pattern
        iteration"``, ``"soft targets"``, ``"torque search"``, ``"pattern search"`` --,
        ``torque_boxes`` of :mod:`pmfc.feasibility` (the boxes it examined;
        ``torque_replayed``: the boxes of a batch's frame split as the previous frame's
        search split them, unexamined; ``torque_margins``: its last search's root bound
        of the gap and the least gap it met, relative to the gap's scale, which show how
        near a proof's problem came to a plan: :class:`~pmfc.feasibility.Decision`) and
        ``proof`` when it proved the verdict),
        ``pattern_qp_kkt`` (the KKT residuals of the plan's QP within its pattern: primal,
        dual, duality gap) and ``pattern_qp_optimal`` (they are at most 1e-7, 1e-6, 1e-6:
        the plan is optimal within its pattern), the non-target objective and the
        :class:`Verification`.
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
    hand_force: np.ndarray | None = None
    pressures: np.ndarray | None = None
    _model: Model | None = None
    _torque_set: TorqueSet | None = None
    _tau_given: np.ndarray | None = None  # the task torque given to plan(), before the hand force
    _hand_bounds: tuple[np.ndarray, np.ndarray, float | None] | None = None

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
        # The estimator at the plan's posture, with the moment arms its nominal state used
        # there, its Newton method started at the plan's multipliers: whatever the start,
        # its answer is the wearer's optimum for tau_human, certified by its KKT residuals.
        model = self._model
        Q, _ = model.check_posture(self.q)
        A = np.asarray(self.nominal.moment_arms)
        tau = np.asarray(self.tau_human, float)[None]
        # The estimator's one-frame Newton method and certificate (those of pmfc.estimate);
        # the general way where they do not certify.
        B, cap, c = _scaled_problem(A[None], model.fmax, model.pcsa, model.specific_tension, 2.0)
        one = _newton_frame(B[0], tau, c, 2.0, cap, np.asarray(self.eta)[None], model.specific_tension,
                            kkt.DEFAULT_TOL)
        if one is not None:
            return self._compare(one[0] * model.fmax, A)
        est = _estimate_model(model, Q, False, A[None], self.tau_human, eta0=np.asarray(self.eta)[None])
        return self._compare(np.asarray(est.forces), A)

    def _compare(self, est_forces: np.ndarray, A: np.ndarray) -> Verification:
        """The verification against ``est_forces`` (N,): the estimator's forces for ``tau_human`` at ``A``."""
        assert self._model is not None and self._torque_set is not None
        model, ts = self._model, self._torque_set
        wanted = np.array([t.wanted for t in self.targets])
        idx = np.array([self.muscles.index(t.muscle) for t in self.targets], dtype=int)
        e = _verification_errors(model, est_forces[None], A, self.forces[None], idx, wanted[None],
                                 self.tau_task[None], self.tau_human[None], self.tau_assist[None],
                                 np.asarray(self.device_forces)[None], ts)
        ferr, terr, balance, dev, cap = (float(v[0]) for v in e)
        hand = 0.0
        if self.hand_force is not None:
            if self._hand_bounds is None or self._tau_given is None:
                raise ValueError("this plan's hand force carries no bounds to verify against")
            lo, hi, norm = self._hand_bounds
            F = np.asarray(self.hand_force)
            J = model.hand_jacobian(self.q)
            hand = float(max(np.max(np.maximum(lo - F, 0.0)), np.max(np.maximum(F - hi, 0.0)),
                             0.0 if norm is None else max(float(np.linalg.norm(F)) - norm, 0.0)))
            task = float(np.max(np.abs(self.tau_task - self._tau_given - J.T @ F)))
            hand = max(hand, task / cap)  # bounds in N, the task relative to the capacity
        ok = bool(_verification_ok(ferr, terr, balance, dev, cap, self.status == "feasible")) and hand <= 1e-9
        return Verification(ferr, float(terr), balance, dev, bool(ok), hand)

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
class _Node:
    """A solved node: objective, ``y``, every muscle's activation, actuator forces."""

    value: float
    y: np.ndarray
    a: np.ndarray
    p: np.ndarray
    states: np.ndarray | None = None  # the node's states, when DAQP solved it (with ``solution``)
    solution: _DaqpAnswer | None = None  # DAQP's answer (its residuals: ``kkt``)

    @functools.cached_property
    def kkt(self) -> dict[str, float] | None:
        """DAQP's primal and dual residuals and duality gap; None without DAQP's answer."""
        sol = self.solution
        return None if sol is None else sol.residuals()


def _target_state(alpha: float) -> int:
    if alpha <= _TOL:
        return ZERO
    if alpha >= 1.0 - _TOL:
        return SAT
    return FREE


class _NodeQP:
    """A node's QP, stored in DAQP's layout (:func:`_node_qp`).

    ``rows = [G; A]`` (``mi`` inequalities, then the equalities), ``upper = [ub, h, b]``
    and ``lower = [lb, -1e30...]``; ``P, q, G, h, A, b, lb, ub`` are qpsolvers' names
    for the same data (views, ``None`` for an empty block), so the fallback solvers and
    :class:`qpsolvers.Solution` read it as a :class:`qpsolvers.Problem`. ``row_scale``
    is each row's largest entry, at least 1 (:func:`_violation`'s scale).
    """

    __slots__ = ("P", "q", "rows", "upper", "lower", "mi", "row_scale")

    def __init__(self, P: np.ndarray, q: np.ndarray, rows: np.ndarray, upper: np.ndarray, lower: np.ndarray,
                 mi: int, row_scale: np.ndarray) -> None:
        self.P, self.q, self.rows, self.upper, self.lower, self.mi, self.row_scale = (
            P, q, rows, upper, lower, mi, row_scale)

    @property
    def G(self) -> np.ndarray | None:
        return self.rows[:self.mi] if self.mi else None

    @property
    def h(self) -> np.ndarray | None:
        n = self.q.size
        return self.upper[n:n + self.mi] if self.mi else None

    @property
    def A(self) -> np.ndarray | None:
        return self.rows[self.mi:] if self.rows.shape[0] > self.mi else None

    @property
    def b(self) -> np.ndarray | None:
        return self.upper[self.q.size + self.mi:] if self.rows.shape[0] > self.mi else None

    @property
    def lb(self) -> np.ndarray:
        return self.lower[:self.q.size]

    @property
    def ub(self) -> np.ndarray:
        return self.upper[:self.q.size]

    def unpack(self) -> tuple[Any, ...]:
        """The fields as ``qpsolvers.Problem.unpack`` gives them: ``(P, q, G, h, A, b, lb, ub)``."""
        return self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub

    def sense(self) -> np.ndarray:
        """DAQP's constraint types: bounds and inequalities 0, equalities 5 (a new array: DAQP writes into it)."""
        s = np.zeros(self.upper.size, dtype=np.intc)
        s[self.q.size + self.mi:] = 5
        return s


def _node_qp(pb: _Problem, states: np.ndarray, inequalities: bool = True,
             ) -> tuple[_NodeQP, np.ndarray, np.ndarray, float]:
    """The reduced QP of a node in ``z = [y (D), a_open, p (K)]``.

    ``states[j]`` in ZERO/FREE/SAT fixes muscle j (its activation is then 0, h_j or 1),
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
    sat = states == SAT  # a_j = 1, h_j >= 1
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
    diag[diag <= 0.0] = _REG
    diag[:D] += _REG
    return _NodeQP(P, qv, rows, upper, lower, mi, row_scale), a_const, L, const


def _lp_feasible(problem: Any) -> bool:
    """Whether the node's constraints admit a point (HiGHS LP; exact verdict).

    Rows are scaled to a largest entry of 1, so HiGHS's absolute feasibility tolerance
    (set to 1e-9) means the same for every row: a row of small moment arms must not
    pass a point that violates it by a large multiple of its own scale.
    """
    def scaled(M: Any, v: Any) -> tuple[Any, Any]:
        if M is None or M.shape[0] == 0:
            return None, None
        s = np.abs(M).max(axis=1)
        s = np.where(s > 0, s, 1.0)
        return M / s[:, None], v / s

    G, h = scaled(problem.G, problem.h)
    A, b = scaled(problem.A, problem.b)
    # Without presolve first; then with it, by interior point, and by dual simplex.
    for method, presolve in (("highs", False), ("highs", True), ("highs-ipm", True), ("highs-ds", False)):
        res = solve_lp(np.zeros(len(problem.lb)), problem.lb, problem.ub, A_ub=G, b_ub=h, A_eq=A, b_eq=b,
                       method=method, presolve=presolve, primal_tol=1e-9)
        if res.status in ("optimal", "infeasible"):  # solved / proved infeasible
            return res.status == "optimal"
    raise _NodeFailure(f"HiGHS could not decide whether a node is feasible ({res.status})")


class _NodeFailure(CertificationError):
    """A node whose constraints are feasible (HiGHS LP) but whose QP no backend solved."""


def _violation(problem: _NodeQP, x: np.ndarray) -> float:
    """Largest violation of a node's constraints at ``x``, each row scaled by its largest entry (at least 1)."""
    n = x.size
    worst = max(0.0, float((problem.lower[:n] - x).max(initial=0.0)), float((x - problem.upper[:n]).max(initial=0.0)))
    if problem.rows.shape[0]:
        r = problem.rows @ x - problem.upper[n:]
        r[problem.mi:] = np.abs(r[problem.mi:])
        worst = max(worst, float((r / problem.row_scale).max()))
    return worst


def _solve_node(pb: _Problem, states: np.ndarray, stats: dict, confirm: bool = True) -> _Node | None:
    """Solve a node; None when it is infeasible (confirmed by HiGHS's LP).

    With ``confirm=False`` (a local move, whose failure prunes nothing: a move not taken)
    None also stands for "DAQP found no solution": no LP, no fallback solvers.
    """
    problem: Any
    problem, a_const, L, const = _node_qp(pb, states)
    stats["nodes"] += 1
    D, _, K = pb.sizes
    if problem.P.shape[0] == 0:  # nothing left to choose: the node is a point
        if _violation(problem, np.zeros(0)) > 1e-10:
            stats["pruned_infeasible"] += 1
            return None
        return _Node(const, np.zeros(0), a_const.copy(), np.zeros(0))
    if pb.hand_norm is not None:  # a norm-bounded hand force: a second-order cone programme
        zc = _solve_socp(problem, pb, stats)
        if zc is None:
            stats["pruned_infeasible"] += 1
            return None
        value = float(0.5 * zc @ problem.P @ zc + problem.q @ zc + const)
        return _Node(value, zc[:D], a_const + L @ zc, zc[len(zc) - K:])
    sol: Any = _daqp(problem)  # a fallback's qpsolvers.Solution below
    if sol is not None and sol.found and sol.x is not None and _violation(problem, sol.x) > 1e-10:
        sol = None  # an answer off its own constraints is no answer: ask HiGHS
    by_daqp = sol is not None and sol.found and sol.x is not None
    if sol is None or not sol.found or sol.x is None:
        if not confirm:
            return None
        if not _lp_feasible(problem):
            stats["pruned_infeasible"] += 1
            return None
        # DAQP gives up on some degenerate nodes: HiGHS's active-set QP is as exact,
        # Clarabel (interior point) the last resort.
        silence_banner()
        stats["fallbacks"] = stats.get("fallbacks", 0) + 1
        sparse = qpsolvers.Problem(*(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m
                                     for m in (problem.P, problem.q, problem.G, problem.h, problem.A,
                                               problem.b, problem.lb, problem.ub)))
        sol = None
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
            v = _violation(problem, cand.x)
            if v <= 1e-9:
                sol = cand
                break
            best = min(best, (v, cand), key=lambda t: t[0])
        if sol is None:
            # An answer to 1e-6 still guides the search (pruning rests on the LP, and the
            # plan that comes out is re-verified); worse is no answer.
            if best[1] is None or best[0] > 1e-6:
                raise _NodeFailure(
                    "a node QP whose constraints are feasible could not be solved by DAQP, HiGHS or Clarabel; "
                    "the targets may be numerically ill-posed (e.g. a muscle nearly redundant with another)")
            sol = best[1]
            stats["inexact_nodes"] = stats.get("inexact_nodes", 0) + 1
    z: np.ndarray = np.asarray(sol.x)
    value = float(0.5 * z @ problem.P @ z + problem.q @ z + const)
    # DAQP's own answer only (its residuals: _Node.kkt); a fallback's qpsolvers.Solution is
    # not kept, and _pattern_kkt re-solves that pattern by DAQP.
    return _Node(value, z[:D], a_const + L @ z, z[len(z) - K:] if K else np.zeros(0), states.copy(),
                 sol if by_daqp else None)


#: DAQP's settings for node QPs (a test may ask for a tighter dual tolerance here).
_DAQP_OPTIONS: dict[str, float] = {"primal_tol": 1e-11}


class _DaqpAnswer:
    """DAQP's answer to a node QP: ``found``, ``x``, ``obj`` and the multipliers ``lam``.

    ``lam`` follows DAQP's rows: the bounds (``z_box``), the inequalities (``z``), the
    equalities (``y``), qpsolvers' names. :meth:`residuals` are qpsolvers'
    ``Solution.primal_residual``, ``dual_residual`` and ``duality_gap``.
    """

    __slots__ = ("problem", "found", "x", "obj", "lam")

    def __init__(self, problem: _NodeQP, found: bool, x: np.ndarray | None, obj: float, lam: np.ndarray | None) -> None:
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


def _daqp(problem: _NodeQP) -> _DaqpAnswer | None:
    """DAQP's answer to a node QP, or None where DAQP raised.

    DAQP is called directly on the node's own layout (bound rows, then the inequalities,
    then the equalities), without qpsolvers' per-call checks and copies, with
    :data:`_DAQP_OPTIONS`.
    """
    try:
        x, obj, exitflag, info = daqp.solve(problem.P, problem.q, problem.rows, problem.upper, problem.lower,
                                            problem.sense(), **_DAQP_OPTIONS)
    except Exception:  # noqa: BLE001 - a backend failure is decided by the LP
        return None
    if exitflag > 0:
        return _DaqpAnswer(problem, True, np.asarray(x), float(obj), np.asarray(info["lam"]))
    return _DaqpAnswer(problem, False, None, float("nan"), None)


def _socp_data(problem: Any, pb: _Problem) -> tuple[Any, np.ndarray, Any, np.ndarray, list[Any], int]:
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
    cone[np.arange(1, 4), F] = -pb.p_scale[-3:]
    blocks.append(cone)
    rhs.append(np.r_[pb.hand_norm, np.zeros(3)])
    cones = ([clarabel.ZeroConeT(n_eq)] if n_eq else []) + [clarabel.NonnegativeConeT(len(h)),
                                                             clarabel.SecondOrderConeT(4)]
    return (sp.csc_matrix(np.triu(problem.P)), np.asarray(problem.q, float), sp.csc_matrix(np.vstack(blocks)),
            np.concatenate(rhs), cones, len(h))


def _clarabel(problem: Any, pb: _Problem, tol: float) -> tuple[Any, Any, np.ndarray]:
    """Clarabel's solution of a node's cone programme at tolerance ``tol``: ``(solution, A, b)``."""
    import clarabel

    P, q, A, b, cones, _ = _socp_data(problem, pb)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = 400
    settings.tol_feas = settings.tol_gap_abs = settings.tol_gap_rel = tol
    return clarabel.DefaultSolver(P, q, A, b, cones, settings).solve(), A, b


def _solve_socp(problem: Any, pb: _Problem, stats: dict) -> np.ndarray | None:
    """A node with a norm-bounded hand force, by Clarabel; None when infeasible.

    A solution is accepted when it meets the node's constraints (to 1e-8) with the hand
    force on the ball. Infeasibility is never taken from Clarabel's word: it is HiGHS's
    LP with the ball relaxed to its bounding box, or the least ``|F|`` the node's other
    constraints allow (HiGHS's QP, its duality gap checked) beyond the radius.
    """
    statuses = []
    radius = float(pb.hand_norm)  # type: ignore[arg-type]
    for tol in (1e-10, 1e-8):
        sol, _, _ = _clarabel(problem, pb, tol)
        status = str(sol.status)
        statuses.append(status)
        if status in ("Solved", "AlmostSolved"):
            x = np.asarray(sol.x)
            x[-3:] = _into_ball(x[-3:] * pb.p_scale[-3:], radius) / pb.p_scale[-3:]
            if _violation(problem, x) <= 1e-8:
                return x
        if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
            break  # decided below, exactly
        stats["fallbacks"] = stats.get("fallbacks", 0) + 1
    if not _lp_feasible(problem):
        return None
    found = _least_hand_force(problem, pb)
    if found is None:
        raise _NodeFailure(f"Clarabel could not decide a node with a norm-bounded hand force (status {statuses})")
    least, r_lower = found
    r_min = float(np.linalg.norm(least[-3:] * pb.p_scale[-3:]))
    if r_lower > radius * (1 + 1e-9):  # even the least hand force the node allows is outside the ball
        return None
    if r_min < radius * (1 - 1e-7):  # strictly feasible: Clarabel should have solved it
        raise _NodeFailure(f"Clarabel failed on a feasible node with a norm-bounded hand force (status {statuses})")
    if r_min > radius * (1 + 1e-6):
        raise _NodeFailure("a node with a norm-bounded hand force could not be decided: the least hand force is "
                           f"within [{r_lower:.9g}, {r_min:.9g}] N of the radius {radius:.9g} N")
    # The node's feasible set only touches the ball: its one point is the solution.
    least[-3:] = _into_ball(least[-3:] * pb.p_scale[-3:], radius) / pb.p_scale[-3:]
    if _violation(problem, least) > 1e-8:
        raise _NodeFailure("a node with a norm-bounded hand force is tangent to the ball and could not be solved")
    stats["tangent_nodes"] = stats.get("tangent_nodes", 0) + 1
    return least


def _least_hand_force(problem: Any, pb: _Problem) -> tuple[np.ndarray, float] | None:
    """The point of a node (ball relaxed to its box) with the least ``|F|``, and a lower bound of that least.

    A convex QP whose Hessian weighs the hand force only, by HiGHS (Clarabel as a
    fallback), accepted with its constraints met to 1e-9 and a duality gap below 1e-6 of
    its value; the bound ``sqrt(|F|^2 - gap)`` [N] holds by weak duality.
    """
    n = problem.P.shape[0]
    P = np.zeros((n, n))
    P[np.arange(n - 3, n), np.arange(n - 3, n)] = pb.p_scale[-3:] ** 2
    dense = (P, np.zeros(n), problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub)
    qp = qpsolvers.Problem(*(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m for m in dense))
    silence_banner()
    attempts: tuple[tuple[str, dict[str, Any]], ...] = (("highs", {"output_flag": False}), ("clarabel", {}))
    for solver, opts in attempts:
        try:
            sol = qpsolvers.solve_problem(qp, solver=solver, **opts)
        except Exception:  # noqa: BLE001 - try the next one
            continue
        if not sol.found or sol.x is None or _violation(problem, sol.x) > 1e-9:
            continue
        r2 = float(np.sum((sol.x[-3:] * pb.p_scale[-3:]) ** 2))
        gap = abs(float(sol.duality_gap()))
        if gap <= 1e-6 * max(1.0, r2):
            return np.asarray(sol.x), float(np.sqrt(max(r2 - gap, 0.0)))
    return None


def _into_ball(F: np.ndarray, radius: float) -> np.ndarray:
    """``F`` moved onto the ball ``|F| <= radius`` when it lies outside by rounding."""
    n = float(np.linalg.norm(F))
    return F * (radius / n) if n > radius else F


def _pattern_kkt(pb: _Problem, pattern: np.ndarray, node: _Node | None = None) -> dict[str, float]:
    """KKT residuals of the plan's QP within its pattern (DAQP's answer and duals).

    ``primal``, ``dual`` and ``gap`` are qpsolvers' primal residual, dual residual and
    duality gap of the reduced QP (scaled variables, including the proximal term);
    NaN where DAQP gave no answer for it. A ``node`` solved in that very pattern gives
    its own residuals (no second solve).
    """
    if node is not None and node.kkt is not None and node.states is not None \
            and np.array_equal(node.states, pattern):
        return dict(node.kkt)
    problem, *_ = _node_qp(pb, pattern)
    nan = {"primal": float("nan"), "dual": float("nan"), "gap": float("nan")}
    if problem.P.shape[0] == 0:
        return {"primal": _violation(problem, np.zeros(0)), "dual": 0.0, "gap": 0.0}
    if pb.hand_norm is not None:  # Clarabel's residuals of the cone programme
        sol, _, _ = _clarabel(problem, pb, 1e-10)
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return nan
        return {"primal": float(sol.r_prim), "dual": float(sol.r_dual),
                "gap": float(abs(sol.obj_val - sol.obj_val_dual))}
    sol = _daqp(problem)
    if sol is None or not sol.found or sol.x is None:
        return nan
    return sol.residuals()


def _inconsistency(pb: _Problem, states: np.ndarray, node: _Node) -> np.ndarray:
    """|a_k - clip(h_k(nu))| for open muscles (0 elsewhere)."""
    gap = np.abs(node.a - np.clip(pb.H @ node.y + pb.h_off, 0.0, 1.0))
    return np.where(states == OPEN, gap, 0.0)


def _pattern_of(pb: _Problem, node: _Node) -> np.ndarray:
    h = pb.H @ node.y + pb.h_off
    return np.where(h <= 0.0, ZERO, np.where(h >= 1.0, SAT, FREE)).astype(np.int8)


def _branch_and_bound(
    pb: _Problem, root: np.ndarray, *, exhaustive: bool, stats: dict, max_nodes: int,
) -> tuple[_Node, np.ndarray] | None:
    """Depth-first branch and bound over the open muscles' states: (best node, its pattern).

    A node no solver can decide is split on an open muscle unsolved (its three children
    cover it); a leaf that stays undecided raises :class:`_NodeFailure` at the end, unless
    a plan was found (and, with ``exhaustive``, even then: the plan may not be the best).
    """
    best: tuple[_Node, np.ndarray] | None = None
    stack = [root.copy()]
    failure: _NodeFailure | None = None
    while stack:
        if stats["nodes"] >= max_nodes:
            stats["truncated"] = True
            break
        states = stack.pop()
        try:
            node = _solve_node(pb, states, stats)
        except _NodeFailure as e:
            stats["unsolved_nodes"] = stats.get("unsolved_nodes", 0) + 1
            open_ = np.flatnonzero(states == OPEN)
            if open_.size == 0:
                failure = e
                continue
            for s in (ZERO, SAT, FREE):
                child = states.copy()
                child[open_[0]] = s
                stack.append(child)
            continue
        if node is None:
            continue
        if best is not None and node.value >= best[0].value - 1e-12 * max(1.0, abs(best[0].value)):
            continue
        gap = _inconsistency(pb, states, node)
        if gap.max() <= _TOL:
            best = (node, np.where(states == OPEN, _pattern_of(pb, node), states).astype(np.int8))
            if not exhaustive:
                break
            continue
        k = int(np.argmax(gap))
        h = float(pb.H[k] @ node.y + pb.h_off[k])
        guess = ZERO if h <= 0.0 else SAT if h >= 1.0 else FREE
        # Children pushed so that the guessed state is explored first.
        for s in [t for t in (ZERO, FREE, SAT) if t != guess] + [guess]:
            child = states.copy()
            child[k] = s
            stack.append(child)
    if failure is not None and (best is None or exhaustive) and not stats.get("truncated"):
        raise failure
    return best


def _torque_search_applies(pb: _Problem) -> bool:
    """Whether :func:`_torque_search` can decide ``pb`` (finite actuator bounds, targets, no hand-force norm)."""
    return bool(pb.c is not None and pb.E.shape[1] and pb.hand_norm is None and pb.fixed
                and np.all(np.isfinite(pb.p_lo)) and np.all(np.isfinite(pb.p_hi)))


def _torque_search(pb: _Problem, stats: dict, max_boxes: int,
                   carry: dict[str, Any] | None = None) -> tuple[tuple[_Node, np.ndarray] | None, bool]:
    """The bounded-device verdict of :func:`pmfc.feasibility.decide`: ``(plan node or None, proven infeasible)``.

    It applies to finite actuator bounds and no norm-bounded hand force (targets at zero or
    saturated are held by their rows);
    elsewhere, and when it is undecided, the pattern search decides. An infeasible verdict
    sets ``stats["proof"] = "torque boxes"``. ``carry`` (a batch's, frame to frame) holds
    the last proof's :class:`~pmfc.feasibility.SplitTree` under ``"torque_tree"``: this
    search replays it where it fits, and leaves its own there if it is a proof.
    """
    if not _torque_search_applies(pb):
        return None, False
    assert pb.c is not None
    idx = np.array(list(pb.fixed), dtype=int)
    alpha = np.array([pb.fixed[j] for j in idx])
    # The pattern search that takes an undecided question may enumerate 3^(open muscles)
    # patterns: where that is within max_boxes it gets the question after _TORQUE_BOXES
    # boxes; where it is not (many muscles) it could not finish, and the torque search,
    # far faster there, keeps the whole budget.
    n_open = pb.B.shape[1] - len(pb.fixed)
    small = n_open * np.log(3.0) <= np.log(max(max_boxes, 1))
    d = feasibility.decide(pb.B, pb.c, pb.nu_p, pb.Z, pb.E, pb.p_lo, pb.p_hi, pb.tau, idx, alpha,
                           max_boxes=min(max_boxes, _TORQUE_BOXES) if small else max_boxes,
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
        states[idx] = [_target_state(al) for al in alpha]
        try:
            node = _solve_node(pb, states, stats)
        except _NodeFailure:
            node = None
        if node is not None:
            return (node, states), False
    return None, False


def _local_improve(pb: _Problem, pattern: np.ndarray, node: _Node, stats: dict,
                   max_moves: int, together: bool = False) -> tuple[_Node, np.ndarray]:
    """Move to neighbouring patterns (one muscle across a boundary) while Phi drops.

    With ``together``, all the moves at a pattern are tried at once first (one QP for
    what single moves take in turn: a quick descent for a guess); the moves of a plan's
    own descent are taken one at a time (greedy jumps can end in worse local optima).
    """
    for _ in range(max_moves):
        h = pb.H @ node.y + pb.h_off
        free, other = pattern == FREE, ~pb.fixed_mask
        to_zero = free & (h <= _TOL) & other
        to_sat = free & (h >= 1.0 - _TOL) & ~to_zero & other
        to_free = (((pattern == ZERO) & (np.abs(h) <= _TOL)) | ((pattern == SAT) & (np.abs(h - 1.0) <= _TOL))) & other
        target = np.where(to_zero, ZERO, np.where(to_sat, SAT, FREE))
        moves = [(int(k), int(target[k])) for k in np.flatnonzero(to_zero | to_sat | to_free)]
        improved = False
        tries = ([moves] if together and len(moves) > 1 else []) + [[m] for m in moves]
        for group in tries:
            trial = pattern.copy()
            for k, s in group:
                trial[k] = s
            try:
                cand = _solve_node(pb, trial, stats, confirm=False)
            except _NodeFailure:  # a move we cannot evaluate is a move not taken
                continue
            if cand is not None and cand.value < node.value - 1e-12 * max(1.0, abs(node.value)):
                node, pattern = cand, trial
                improved = True
                stats["moves"] += 1
                break
        if not improved:
            break
    return node, pattern


# -- the public function ---------------------------------------------------------------
def plan(
    model: Model,
    q: Any,
    tau_task: Any,
    targets: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    *,
    device: TorqueDevice | None = None,
    hand_force: Any = None,
    nontarget: str | Mapping[str, float] = "min_change",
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
    targets : mapping, or sequence of mappings (one per frame)
        Muscle name -> ratio to the nominal force (a number, ``{"BRA": 0.5}``),
        :class:`pmfc.Force` [N] or :class:`pmfc.Activation`. A sequence gives each
        frame of a batch its own targets (a ramp over a motion, or independent tasks
        planned in one call); with one posture and one task torque it makes a batch of
        ``len(targets)`` frames of that task.
    device : IdealDevice, LinearDevice, Device, AttachedOrthosis or None
        The assist device (anything with ``torque_set(model, q)``, the
        :class:`~pmfc.device.TorqueDevice` protocol); ``None`` is an ideal device acting
        on every joint. With a
        pneumatic :class:`~pmfc.Device` the force bounds are those its actuators can
        pull at this posture (pressure range and rating), and the plan carries their
        pressure commands.
    hand_force : float, (array_like, array_like) or HandForceBounds, optional
        Bounds of a force the wearer exerts on a handle [N], world frame, chosen by the
        plan (the "motor task" of Ueda et al. 2010): a number ``r`` is the box
        ``|F_i| <= r``, a pair gives ``(lower, upper)`` 3-vectors, and
        ``pmfc.HandForceBounds(norm=r)`` the ball ``|F| <= r`` (optionally with a box;
        the search's node problems are then second-order cone programmes, solved and
        certified by Clarabel). It enters the task as
        ``tau_task + J_hand(q)^T F``; the model needs a skeleton with a hand point.
        ``None`` (default): no such force.
    nontarget : {"min_change", "relative", "min_assist"} or mapping
        What to minimise among the plans that hit the targets:
        ``"min_change"``: ``sum_k ((f_k - f0_k) / fmax_k)^2`` over the non-targets;
        ``"relative"``: ``sum_k ((f_k - f0_k) / max(f0_k, 0.01 fmax_k))^2``;
        ``"min_assist"``: ``sum_i tau_assist,i^2`` [N²·m²];
        a mapping ``{muscle: w}``: ``sum_k w_k ((f_k - f0_k) / fmax_k)^2`` over the
        non-targets, with dimensionless weights ``w_k >= 0`` (1 for muscles not named;
        0 leaves a muscle free to change).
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
        Node limit of the pattern search. The torque-space search for bounded devices
        comes first, with at most ``min(max_nodes, 5000)`` boxes where the pattern search
        could enumerate every pattern (``3**n_open <= max_nodes``, ``n_open`` the
        non-target muscles) and ``max_nodes`` boxes elsewhere. Reaching the limit raises
        ``RuntimeError`` rather than returning an unproven verdict.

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
    CertificationError
        If a plan fails its re-solve check or a node problem cannot be solved (never a
        silent answer).
    RuntimeError
        If the search reaches ``max_nodes`` without a verdict.

    Examples
    --------
    >>> import numpy as np, pmfc
    >>> model = pmfc.load_model("arm26")
    >>> q = np.radians([0.0, 90.0])
    >>> tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    >>> p = pmfc.plan(model, q, tau, {"BIClong": 0.5})
    >>> p.status, p.verify().ok
    ('feasible', True)
    >>> round(p.targets[0].achieved / p.targets[0].nominal, 6)
    0.5
    >>> pmfc.plan(model, q, tau, {"BIClong": 0.5}, device=pmfc.load_device("orthosis4")).status
    'infeasible'
    """
    hand = _hand_bounds(hand_force)
    objective = _check_nontarget(model, nontarget)
    Q, q_batch = model.check_posture(q)
    Tau, tau_batch = as_frames(tau_task, model.n_coordinates, "tau_task", model.coordinates)
    per_frame = _per_frame_targets(targets)
    if q_batch or tau_batch or per_frame is not None:
        T = max(len(Q), len(Tau))
        if len(Q) not in (1, T) or len(Tau) not in (1, T):
            raise ValueError(f"q has {len(Q)} frames but tau_task has {len(Tau)}")
        if per_frame is not None and T == 1:  # one task, a batch of target sets
            T = len(per_frame)
        if per_frame is not None and len(per_frame) != T:
            raise ValueError(f"targets has {len(per_frame)} mappings (one per frame) but q and tau_task have "
                             f"{T} frames")
        frame_targets = per_frame if per_frame is not None else [cast(Mapping[str, Any], targets)] * T
        Q = np.broadcast_to(Q, (T, Q.shape[1]))
        Tau = np.broadcast_to(Tau, (T, Tau.shape[1]))
        # The nominal states and the re-solve checks of all frames are one batched estimate
        # each; the search runs frame by frame, warm-started from the previous frame's pattern.
        nominal = estimate(model, Q, Tau)
        out, warm = [], None
        carry: dict[str, Any] = {}
        for t in range(T):
            # A frame warm-starts from the previous one's pattern, and its torque search (a
            # proof) replays the last one's splits, where both name the same target muscles
            # (a trajectory, a ramp); independent tasks start cold.
            if t and set(frame_targets[t]) != set(frame_targets[t - 1]):
                warm, carry = None, {}
            try:
                p = _plan_one(model, Q[t], Tau[t], frame_targets[t], device, objective, relax, exact, max_nodes,
                              warm, hand, nominal=nominal.frame(t), verify=False, carry=carry)
            except Exception as e:
                e.add_note(f"while planning frame {t} of {T}")
                raise
            warm = p.states
            out.append(p)
        _verify_batch(model, out)
        return out
    assert isinstance(targets, Mapping)  # a sequence made a batch above
    return _plan_one(model, Q[0], Tau[0], targets, device, objective, relax, exact, max_nodes, None, hand)


def _per_frame_targets(targets: Any) -> list[Mapping[str, Any]] | None:
    """The frames' own targets when ``targets`` is a sequence of mappings; None for one mapping."""
    if isinstance(targets, Mapping):
        return None
    if isinstance(targets, (str, bytes)) or not isinstance(targets, Sequence):
        raise TypeError(f"targets must be a mapping (muscle -> ratio, pmfc.Force or pmfc.Activation) or a "
                        f"sequence of them, one per frame; got {type(targets).__name__}")
    seq = list(targets)
    for t, m in enumerate(seq):
        if not isinstance(m, Mapping):
            raise TypeError(f"targets[{t}] must be a mapping (muscle -> ratio, pmfc.Force or pmfc.Activation), "
                            f"got {type(m).__name__}")
    if not seq:
        raise ValueError("targets is an empty sequence: give one mapping per frame")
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


def _hand_bounds(hand_force: Any) -> tuple[np.ndarray, np.ndarray, float | None] | None:
    """``(lower, upper, norm)`` [N] of the wearer's hand force, from ``hand_force=``.

    The box always bounds F (with a norm bound, by the ball's bounding box as well).
    """
    if hand_force is None:
        return None
    if isinstance(hand_force, HandForceBounds):
        norm = None if hand_force.norm is not None and np.isposinf(hand_force.norm) else hand_force.norm
        if norm is None and hand_force.lower is None and hand_force.upper is None:
            raise ValueError("HandForceBounds needs a norm [N] or a box (lower, upper) [N]")
        if norm is not None and not (np.isfinite(norm) and norm >= 0):
            raise ValueError(f"HandForceBounds.norm must be a bound >= 0 [N], got {norm}")
        r = np.inf if norm is None else float(norm)
        lo = np.full(3, -r) if hand_force.lower is None else np.maximum(_three(hand_force.lower, "lower"), -r)
        hi = np.full(3, r) if hand_force.upper is None else np.minimum(_three(hand_force.upper, "upper"), r)
        if np.any(lo > hi):
            raise ValueError(f"hand_force needs lower <= upper [N] (within the norm bound), got {lo} and {hi}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("hand_force: a box without a norm bound must be finite on every axis [N]")
        return lo, hi, None if norm is None else float(norm)
    if isinstance(hand_force, (int, float, np.number)):
        r = float(hand_force)
        if not np.isfinite(r) or r < 0:
            raise ValueError(f"hand_force must be a bound >= 0 [N], (lower, upper) or HandForceBounds, got "
                             f"{hand_force}")
        return np.full(3, -r), np.full(3, r), None
    try:
        lo, hi = (_three(b, "bound") for b in hand_force)
    except (TypeError, ValueError):
        raise ValueError("hand_force must be a number [N] (a box |F_i| <= r), (lower, upper) 3-vectors [N] "
                         f"or pmfc.HandForceBounds(norm=...), got {hand_force!r}") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ValueError(f"hand_force needs lower <= upper [N], got {lo} and {hi}")
    return lo, hi, None


def _three(x: Any, what: str) -> np.ndarray:
    v = np.asarray(x, dtype=float).reshape(3)
    if np.any(np.isnan(v)):
        raise ValueError(f"hand_force {what} must be 3 numbers [N], got {x!r}")
    return v


@dataclass
class _Setup:
    """The planner's data of one task (posture, task torque, device, objective, hand force).

    Built once by :meth:`build` and shared by :func:`plan` and :func:`pmfc.sweep` (whose
    points of one task differ only in their targets). With a hand force, ``ts`` carries
    its three columns ``-J^T`` after the device's ``n_device`` actuators:
    ``B a + E p - J^T F = tau_task``.
    """

    model: Model
    q: np.ndarray
    tau: np.ndarray
    nominal: Estimate
    device: TorqueDevice
    ts: TorqueSet
    n_device: int
    J: np.ndarray | None  # (3, M) hand Jacobian, when the hand force is a variable
    hand: tuple[np.ndarray, np.ndarray, float | None] | None
    B: np.ndarray  # (M, N) A diag(fmax)
    c: np.ndarray  # (N,) the wearer's cost weights (fmax / (sigma PCSA))^2
    H: np.ndarray  # (N, M) h(nu) = H nu
    a0: np.ndarray  # (N,) nominal activations
    Qp: np.ndarray  # (K, K) the assist term of the objective
    ideal: bool  # unbounded unit-column device: its joints leave the balance
    sc: np.ndarray  # (K,) actuator force scales (about |bound|)

    @classmethod
    def build(cls, model: Model, q: np.ndarray, tau: np.ndarray, nominal: Estimate, device: TorqueDevice | None,
              nontarget: str | np.ndarray, hand: tuple[np.ndarray, np.ndarray, float | None] | None = None,
              ) -> _Setup:
        fmax = model.fmax
        dev = device if device is not None else IdealDevice()
        ts = dev.torque_set(model, q)
        n_device = ts.E.shape[1]
        J = None
        if hand is not None:  # the wearer's hand force F: B a + E p - J^T F = tau_task
            J = model.hand_jacobian(q)
            ts = TorqueSet(np.hstack([ts.E, -J.T]), np.concatenate([ts.lower, hand[0]]),
                           np.concatenate([ts.upper, hand[1]]), ts.actuators + ("F_x", "F_y", "F_z"), ts.notes)
        K = ts.E.shape[1]
        B = np.asarray(nominal.moment_arms) * fmax
        c = (fmax / (model.specific_tension * model.pcsa)) ** 2
        Qp = np.zeros((K, K))
        min_assist = isinstance(nontarget, str) and nontarget == "min_assist"
        if min_assist:  # the device's torque only, not the hand's
            Qp[:n_device, :n_device] = ts.E[:, :n_device].T @ ts.E[:, :n_device]
        # An ideal device (unit columns, unbounded) leaves the torque of its joints free:
        # those balance rows and actuators leave the QP (a smaller, better-conditioned one).
        ideal = bool(not np.any(np.isfinite(ts.lower)) and not np.any(np.isfinite(ts.upper))
                     and np.all(np.sum(ts.E != 0, axis=0) == 1) and np.all(np.abs(ts.E).sum(axis=0) == 1)
                     and not min_assist)
        # Actuator forces scaled to about [-1, 1] (the solver's variables).
        bound = np.maximum(np.where(np.isfinite(ts.lower), np.abs(ts.lower), 0.0),
                           np.where(np.isfinite(ts.upper), np.abs(ts.upper), 0.0))
        sc = np.where(bound > 0, bound, 1.0)
        return cls(model, q, tau, nominal, dev, ts, n_device, J, hand, B, c, (B / (2.0 * c)).T,
                   np.asarray(nominal.activations), Qp, ideal, sc)

    @property
    def cap(self) -> float:
        """The largest torque the muscles can make at a joint, plus 1 [N·m] (the balance's scale)."""
        return float((np.abs(self.B).sum(axis=1) + 1.0).max())

    def weights(self, idx: np.ndarray, nontarget: str | np.ndarray) -> np.ndarray:
        """The non-target objective's weights ``w`` of ``sum_k w_k (a_k - a0_k)^2`` (zero on the targets)."""
        N = self.B.shape[1]
        nt = np.ones(N, dtype=bool)
        nt[idx] = False
        w_a = np.zeros(N)
        if not isinstance(nontarget, str):  # per-muscle weights (checked by _check_nontarget)
            w_a[nt] = nontarget[nt]
        elif nontarget in ("min_change", "relative"):
            w_a[nt] = 1.0 if nontarget == "min_change" else 1.0 / np.maximum(self.a0[nt], 0.01) ** 2
        return w_a

    def problem(self, fixed: dict[int, float], w: np.ndarray, ref: np.ndarray) -> _Problem | None:
        """The scaled problem for targets ``fixed`` (muscle -> activation); None when they are inconsistent."""
        M, ts, B, H, tau = self.B.shape[0], self.ts, self.B, self.H, self.tau
        system = _free_targets(H, fixed)
        if system is None:
            nu_p, Z = np.zeros(M), np.eye(M)
        else:
            _, nu_p, Z, consistent, _ = system
            if not consistent:
                return None
        if self.ideal:  # joints with free torque drop out of the balance; the rest get none
            rows = np.flatnonzero(~np.any(ts.E != 0, axis=1))
            return _Problem(B[rows], _clean(H @ Z, H), H @ nu_p, Z, nu_p, tau[rows], np.zeros((len(rows), 0)),
                            np.zeros(0), np.zeros(0), fixed, w, ref, np.zeros((0, 0)), np.zeros(0))
        sc = self.sc
        return _Problem(B, _clean(H @ Z, H), H @ nu_p, Z, nu_p, tau, ts.E * sc, ts.lower / sc, ts.upper / sc,
                        fixed, w, ref, sc[:, None] * self.Qp * sc[None, :], sc,
                        None if self.hand is None else self.hand[2], self.c)


def _plan_one(
    model: Model, q: np.ndarray, tau: np.ndarray, targets: Mapping[str, Any],
    device: TorqueDevice | None, nontarget: str | np.ndarray, relax: bool | float, exact: bool,
    max_nodes: int, warm: np.ndarray | None, hand: tuple[np.ndarray, np.ndarray, float | None] | None = None,
    nominal: Estimate | None = None, verify: bool = True, setup: _Setup | None = None,
    carry: dict[str, Any] | None = None,
) -> Plan:
    """One frame's plan; ``setup`` (built for the same task, device, objective and hand force) is reused.

    ``carry`` is a batch's state from frame to frame (the torque search's split tree,
    :func:`_torque_search`).
    """
    if setup is not None:
        nominal = setup.nominal
    if nominal is None:
        Q = q[None]  # checked by plan()
        nominal = _estimate_model(model, Q, False, model.paths.moment_arms(Q), tau)
    fmax = model.fmax
    idx, desired, labels = resolve_targets(targets, model.muscles, nominal.forces, fmax)
    if setup is None:
        setup = _Setup.build(model, q, tau, nominal, device, nontarget, hand)
    dev, ts, n_device, J = setup.device, setup.ts, setup.n_device, setup.J
    N, B, H, a0, Qp = model.n_muscles, setup.B, setup.H, setup.a0, setup.Qp
    alpha = desired / fmax[idx]
    reasons: list[str] = []
    over = [model.muscles[j] for j, al in zip(idx, alpha, strict=True) if al > 1.0 + _TOL]
    if over:
        reasons.append("target beyond fmax: " + ", ".join(
            f"{m} wants {d:.4g} N > fmax {fmax[model.muscle_index(m)]:.4g} N"
            for m, d in zip([model.muscles[j] for j in idx], desired, strict=True) if m in over))
    w_a = setup.weights(idx, nontarget)
    stats: dict[str, Any] = {"nodes": 0, "pruned_infeasible": 0, "moves": 0, "truncated": False}
    problem = setup.problem

    def soft_guess() -> np.ndarray | None:
        """A pattern from a local descent on the soft-target problem (a heuristic).

        Fully decided patterns are true plans, and the nominal pattern is feasible for the
        soft problem whenever the device can make zero torque; moving across boundaries
        while the weighted target error drops often ends in the targets' pattern.
        """
        start = (warm if warm is not None else np.asarray(nominal.active_set)).astype(np.int8).copy()
        soft = soft_problem()
        try:
            node = _solve_node(soft, start, stats)
            if node is None:
                return None
            _, pattern = _local_improve(soft, start, node, stats, max_moves=4 * N, together=True)
        except _NodeFailure:
            return None
        return pattern

    def search(pb: _Problem, soft_guesses: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(nu, p, pattern) of the best plan found, or None if there is none (a proof).

        ``soft_guesses``: the soft-target problem's guesses follow the pattern iteration
        (for targets held exactly; the soft problem's own search has none).
        """
        root = np.full(N, OPEN, dtype=np.int8)
        for j, al in pb.fixed.items():
            root[j] = _target_state(al)
        # First guesses: the warm start (previous frame's) pattern, then the nominal one,
        # targets fixed.
        firsts = [np.asarray(nominal.active_set).astype(np.int8)]
        if warm is not None:
            firsts.insert(0, np.asarray(warm).astype(np.int8))
        for g in firsts:
            g[list(pb.fixed)] = root[list(pb.fixed)]
        if len(firsts) == 2 and np.array_equal(firsts[0], firsts[1]):
            firsts.pop()  # the warm start is the nominal pattern: one node, confirmed
            names_first: tuple[str, ...] = ("warm start",)
        else:
            names_first = ("warm start",) * (len(firsts) - 1) + ("nominal",)
        guess = firsts[-1]  # the pattern iteration's start

        def iterate(on: _Problem, steps: int, key: str) -> tuple[np.ndarray, _Node] | None:
            """A solvable pattern by pattern iteration on ``on`` from the nominal pattern (a heuristic).

            The pattern's QP (of ``on``) without its pattern's inequalities gives
            multipliers whose own pattern is the next guess; each guess, targets at their
            states, is tried on ``pb``, for at most ``steps`` steps. ``on`` is ``pb`` itself
            or the soft-target problem, whose QPs are feasible where ``pb``'s are not.
            """
            g = guess.copy()
            if on is not pb:  # the soft problem has no fixed targets: its own start
                g[list(pb.fixed)] = np.asarray(nominal.active_set)[list(pb.fixed)]
            D = on.sizes[0]
            for _ in range(steps):
                sol = _daqp(_node_qp(on, g, inequalities=False)[0])
                stats[key] = stats.get(key, 0) + 1
                if sol is None or not sol.found or sol.x is None:
                    return None
                h = on.H @ np.asarray(sol.x)[:D] + on.h_off
                nxt = np.where(h <= 0.0, ZERO, np.where(h >= 1.0, SAT, FREE)).astype(np.int8)
                if on is pb:
                    nxt[list(pb.fixed)] = root[list(pb.fixed)]
                if np.array_equal(nxt, g):
                    return None
                g = nxt
                trial = g.copy()
                trial[list(pb.fixed)] = root[list(pb.fixed)]
                if np.array_equal(trial, guess):  # the nominal guess, tried before
                    continue
                try:
                    node = _solve_node(pb, trial, stats, confirm=False)
                except _NodeFailure:
                    node = None
                if node is not None:
                    return trial, node
            return None

        guesses: list[tuple[str, Any]] = [(n, g) for n, g in zip(names_first, firsts, strict=True)]
        guesses.append(("pattern iteration", lambda: iterate(pb, _RELAXED_STEPS, "relaxed_qps")))
        if soft_guesses:
            guesses.append(("soft pattern iteration", lambda: iterate(soft_problem(), _SOFT_STEPS, "soft_qps")))
            guesses.append(("soft targets", soft_guess))
        found = None
        if not exact:
            for name, g in guesses:
                node = None
                if callable(g):
                    g = g()
                    if g is None:
                        continue
                    if isinstance(g, tuple):  # a pattern with its solved node
                        g, node = g
                    else:
                        g = g.copy()
                        g[list(pb.fixed)] = root[list(pb.fixed)]
                # DAQP's "no solution" is confirmed (LP, fallback solvers) for a warm start,
                # where a degenerate pattern must stay the plan it was; with targets held
                # exactly the nominal pattern is only a guess (the searches below decide).
                # Without (the soft-target problem) it is the plan's usual pattern and the
                # next resort the pattern search, hopeless with many muscles: a nominal QP
                # DAQP gives up on (badly scaled: weights 1e7 on soft targets near zero)
                # goes to HiGHS.
                if node is None:
                    try:
                        node = _solve_node(pb, g, stats, confirm=name != "nominal" or not pb.fixed)
                    except _NodeFailure:
                        node = None
                if node is not None:
                    found = (node, g)
                    stats["first_pattern"] = name
                    break
        proven = False
        if found is None and not exact:
            found, proven = _torque_search(pb, stats, max_nodes, carry)
            if found is not None:
                stats["first_pattern"] = "torque search"
        if found is None and not proven:
            found = _branch_and_bound(pb, root, exhaustive=exact, stats=stats, max_nodes=max_nodes)
            if found is not None:
                stats["first_pattern"] = "pattern search"
            if stats["truncated"]:
                searched = ("the torque-space search and then the pattern search"
                            if "torque_boxes" in stats else "the pattern search")
                raise RuntimeError(
                    f"{searched} reached max_nodes={max_nodes} without a proof; raise max_nodes "
                    "or use fewer open muscles (exact=False)")
        if found is None:
            return None
        node, pattern = found
        if not exact:
            node, pattern = _local_improve(pb, pattern, node, stats, max_moves=4 * N)
        k = stats["pattern_qp_kkt"] = _pattern_kkt(pb, pattern, node)
        # Optimal within its pattern (the non-target objective's certificate, issue 3.4);
        # the plan itself is certified by its re-solve check whatever this says.
        stats["pattern_qp_optimal"] = bool(k["primal"] <= 1e-7 and k["dual"] <= 1e-6 and abs(k["gap"]) <= 1e-6)
        return pb.nu_p + pb.Z @ node.y, node.p * pb.p_scale, pattern

    fixed = {int(j): float(al) for j, al in zip(idx, alpha, strict=True)}
    result = None
    status = "infeasible"
    empty = np.flatnonzero(ts.lower > ts.upper)
    if empty.size:  # an actuator that cannot be within its ratings here: no plan at all
        reasons.append("the device cannot be used at this posture: " + "; ".join(
            ts.notes[k] if ts.notes else f"{ts.actuators[k]}: {ts.lower[k]:.4g} N > {ts.upper[k]:.4g} N"
            for k in empty))
        return _package(model, q, tau, nominal, ts, idx, desired, labels, status, reasons, None, stats, B, H,
                        n_device, J)
    # The soft-target problem: the nearest plan, and a source of first guesses.
    wt = 1000.0 if relax is True else float(relax) if relax else 1000.0
    w_r, ref_r = w_a.copy(), a0.copy()
    w_r[idx] = wt / np.maximum(alpha, 0.01) ** 2
    ref_r[idx] = np.minimum(alpha, 1.0)

    @functools.cache
    def soft_problem() -> _Problem:
        pb = problem({}, w_r, ref_r)
        assert pb is not None  # no fixed targets: nothing can be inconsistent
        return pb

    if not over:
        pb = problem(fixed, w_a, a0)
        result = search(pb, soft_guesses=True) if pb is not None else None
        if result is not None:
            status = "feasible"
    if result is None:
        reasons.extend(_diagnose(model, H, ts, fixed))
        if hand is not None:
            reasons.append("the wearer's hand force is bounded: " + (
                f"|F| <= {hand[2]:.4g} N" if hand[2] is not None else
                f"{np.round(hand[0], 3).tolist()} <= F <= {np.round(hand[1], 3).tolist()} N"))
        # The nearest plan: targets become soft (weighted relative errors).
        result = search(soft_problem())
        if result is None:
            reasons.append("the device cannot even keep the task without changing any muscle: "
                           "no plan satisfies its limits")
        elif relax:
            status = "relaxed"
    out = _package(model, q, tau, nominal, ts, idx, desired, labels, status, reasons, result, stats, B, H,
                   n_device, J, verify=False, hand_norm=None if hand is None else hand[2])
    if result is not None and isinstance(dev, Device):
        # The actuator forces of the assist: the device's own certified least-effort split
        # (the search's split is any one that balances), and their pressure commands --
        # none for an infeasible verdict, whose numbers describe the nearest plan only.
        dq = dev.device_posture(model, q)
        rows = [model.coordinate_index(c) for c in dev.kinematic_coordinates]
        forces = dev.distribute(dq, out.tau_assist[rows])
        object.__setattr__(out, "device_forces", forces)
        if status != "infeasible":
            object.__setattr__(out, "pressures", dev.pressures(dq, forces))
    if result is not None and ts.E.shape[1]:
        x = out.device_forces if out.hand_force is None else np.concatenate([out.device_forces, out.hand_force])
        extra = [r for r in _limit_reasons(ts, x, status, None if hand is None else hand[2], n_device)
                 if not any(r in shown for shown in out.reasons)]  # a note the diagnosis already lists
        object.__setattr__(out, "reasons", out.reasons + tuple(extra))
    if result is not None and verify:
        _record_verification(out, out.verify())
    if result is not None:  # the non-target objective at the plan
        a, pf = out.forces / fmax, out.device_forces
        value = float(np.sum(w_a * (a - a0) ** 2) + pf @ Qp[:n_device, :n_device] @ pf)
        out.certificate["objective"] = value
        object.__setattr__(out, "nontarget_change", value)
    return out


def _clean(HZ: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``H Z`` with its rounding-level entries set to zero.

    ``Z`` has orthonormal columns, so an entry below 1e-12 of its row's ``|H_j|`` is the
    rounding of an exact zero (a muscle with no moment arm in that direction); left in,
    a constraint ``1e-17 y <= -0.5`` would pass for ``y = 1e17``.
    """
    out = HZ.copy()
    out[np.abs(out) <= 1e-12 * np.linalg.norm(H, axis=1, keepdims=True)] = 0.0
    return out


def _free_targets(
    H: np.ndarray, fixed: dict[int, float],
) -> tuple[list[int], np.ndarray, np.ndarray, bool, float] | None:
    """The free targets' equalities ``h_j(nu) = alpha_j``, solved once for the search and the reasons.

    Returns ``(muscles, nu_p, Z, consistent, residual)``: the least-norm solution, a basis
    of the null space, whether the residual ``max |H_T nu_p - alpha_T|`` [activation] is
    at rounding level, and that residual; ``None`` without free targets.
    """
    free_t = [j for j, al in fixed.items() if _target_state(al) == FREE]
    if not free_t:
        return None
    HT, rhs = H[free_t], np.array([fixed[j] for j in free_t])
    U, sv, Vt, info = dgesdd(HT)  # LAPACK's divide and conquer, as np.linalg.svd (half its overhead)
    if info != 0:
        U, sv, Vt = np.linalg.svd(HT)
    rank = int(np.sum(sv > 1e-12 * sv[0]))
    # The least-norm solution on the same numerical rank as the null space Z: nu_p ⊥ Z.
    nu_p = Vt[:rank].T @ ((U[:, :rank].T @ rhs) / sv[:rank])
    resid = float(np.abs(HT @ nu_p - rhs).max())
    return free_t, nu_p, Vt[rank:].T, resid <= 1e-10 * max(rhs.max(), 1e-3), resid


def _diagnose(model: Model, H: np.ndarray, ts: TorqueSet, fixed: dict[int, float]) -> list[str]:
    """Why targets cannot be met: the consistency of the targets and the device."""
    out = []
    system = _free_targets(H, fixed)
    if system is not None and not system[3]:
        free_t, _, Z, _, resid = system
        names = ", ".join(model.muscles[j] for j in free_t)
        out.append(
            f"targets {names} are inconsistent: {len(free_t)} free targets but rank(A_T) = "
            f"{H.shape[1] - Z.shape[1]}; least-squares residual {resid:.3g} in activations")
    unact = np.flatnonzero(~np.any(ts.E != 0, axis=1))
    if unact.size:
        out.append("no assist at " + ", ".join(model.coordinates[i] for i in unact)
                   + ": the muscles must make the task torque there alone")
    if np.any(np.isfinite(ts.lower)) or np.any(np.isfinite(ts.upper)):
        if ts.notes:
            out.append("device force limits at this posture: " + "; ".join(ts.notes))
        else:
            out.append(f"device force limits: {np.round(ts.lower, 3).tolist()} <= p <= "
                       f"{np.round(ts.upper, 3).tolist()}")
    return out


def _package(model: Model, q: np.ndarray, tau: np.ndarray, nominal: Estimate, ts: TorqueSet, idx: np.ndarray,
             desired: np.ndarray, labels: list[str], status: str, reasons: list[str],
             result: tuple[np.ndarray, np.ndarray, np.ndarray] | None, stats: dict, B: np.ndarray,
             H: np.ndarray, n_device: int, J: np.ndarray | None, verify: bool = True,
             hand_norm: float | None = None) -> Plan:
    """Build the Plan; ``ts`` may carry the hand force's 3 columns ``-J^T`` after the device's ``n_device``."""
    M, K = model.n_coordinates, ts.E.shape[1]
    fmax = model.fmax
    hand = None if J is None else np.zeros(3)
    if result is None:  # no plan at all: report the nominal state
        a = np.asarray(nominal.activations)
        nu = np.asarray(nominal.eta) * 2.0 / model.specific_tension**2
        p = np.zeros(n_device)
        pattern = np.asarray(nominal.active_set).astype(np.int8)
        tau_assist = np.zeros(M)
    else:
        nu, x, pattern = result
        a = np.clip(H @ nu, 0.0, 1.0)  # the wearer's exact response to nu
        # Actuator (and hand) forces that balance exactly: the node's own where they do (to
        # 1e-12), else bounded least squares (the QP met its constraints to tolerance only).
        if K:
            x_node = x
            r = tau - B @ a
            r_tol = 1e-12 * (1.0 + float(np.abs(r).max(initial=0.0)))

            def balances(xx: np.ndarray) -> bool:
                return bool(xx.shape == ts.lower.shape and np.abs(ts.E @ xx - r).max(initial=0.0) <= r_tol
                            and (xx >= ts.lower).all() and (xx <= ts.upper).all())

            if not balances(x_node):
                # The node's forces polished: its bounds kept, the least change of the others
                # that balances; bounded least squares where that leaves the box.
                x = x_node
                if x.shape == ts.lower.shape:
                    near = 1e-9 * np.maximum(1.0, np.abs(x))
                    x = np.where(x <= ts.lower + near, ts.lower, np.where(x >= ts.upper - near, ts.upper, x))
                    inside = (x > ts.lower) & (x < ts.upper)
                    if inside.any() and not balances(x):
                        x[inside] += np.linalg.lstsq(ts.E[:, inside], r - ts.E @ x, rcond=None)[0]
                if not balances(x):
                    x = _bounded_lsq(ts.E, r, ts.lower, ts.upper)
            if hand_norm is not None and np.linalg.norm(x[n_device:]) > hand_norm:
                # The box solution left the ball: keep the node's hand force, balance with the device.
                F = x_node[n_device:]
                for _ in range(3):  # onto box and ball together (the box may exclude 0)
                    F = _into_ball(np.clip(F, ts.lower[n_device:], ts.upper[n_device:]), hand_norm)
                x = np.concatenate([_bounded_lsq(ts.E[:, :n_device], tau - B @ a - ts.E[:, n_device:] @ F,
                                                 ts.lower[:n_device], ts.upper[:n_device]), F])
        p = x[:n_device]
        tau_assist = ts.E[:, :n_device] @ p if n_device else np.zeros(M)
        if J is not None:
            hand = x[n_device:]
            cap = np.abs(B).sum(axis=1).max() + 1.0
            if np.max(np.abs(B @ a + ts.E @ x - tau)) > 1e-8 * cap:
                raise CertificationError("the plan's torques do not balance with its hand force")
    tau_given = tau
    tau = B @ a + tau_assist if J is not None else tau  # the task with the wearer's hand force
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
    certificate = dict(stats)
    states = np.where(a <= 0.0, kkt.ZERO, np.where(a >= 1.0, kkt.SATURATED, kkt.FREE)).astype(np.int8)
    out = Plan(
        feasible=status == "feasible", status=status, reasons=tuple(reasons), muscles=model.muscles,
        coordinates=model.coordinates, q=q.copy(), tau_task=tau.copy(), tau_human=tau_human,
        tau_assist=tau_assist, eta=model.specific_tension**2 * nu / 2.0, forces=forces, nominal=nominal,
        ratios=ratios, targets=tres, nontarget_change=float("nan"), device_forces=p,
        actuators=ts.actuators[:n_device], hand_force=hand,
        states=states if result is not None else pattern, certificate=certificate, _model=model,
        _torque_set=TorqueSet(ts.E[:, :n_device], ts.lower[:n_device], ts.upper[:n_device], ts.actuators[:n_device]),
        _tau_given=tau_given.copy(),
        _hand_bounds=None if J is None else (ts.lower[n_device:], ts.upper[n_device:], hand_norm),
    )
    if result is not None:  # a batch verifies all its frames at once (``_verify_batch``)
        certificate["verification"] = None
        if verify:
            _record_verification(out, out.verify())
    return out


def _limit_reasons(ts: TorqueSet, x: np.ndarray, status: str, hand_norm: float | None, n_device: int) -> list[str]:
    """Which actuator (and hand force) limits the plan's forces ``x`` sit at, with what sets them.

    A feasible plan's actuators resting at a zero lower bound (vented, idle) are not
    worth a line; every other bound is, and for a nearest plan also the zero ones (an
    actuator that cannot push).
    """
    at, idx = [], []
    for k in range(len(x)):
        lo, hi = ts.lower[k], ts.upper[k]
        if abs(x[k] - lo) < 1e-9 * max(1.0, abs(lo)) and not (status == "feasible" and lo == 0.0):
            at.append(f"{ts.actuators[k]} at lower bound")
            idx.append(k)
        elif abs(x[k] - hi) < 1e-9 * max(1.0, abs(hi)):
            at.append(f"{ts.actuators[k]} at upper bound")
            idx.append(k)
    F = x[n_device:]
    if hand_norm is not None and len(F) and np.linalg.norm(F) >= hand_norm * (1 - 1e-9):
        at.append(f"hand force at its norm bound {hand_norm:.4g} N")
    out = ["limits hit: " + ", ".join(at)] if at else []
    out += [ts.notes[k] for k in idx if k < len(ts.notes)]
    return out


def _record_verification(plan: Plan, ver: Verification) -> None:
    """Store a plan's re-solve check in its certificate; a failed one is an error, never a result."""
    plan.certificate["verification"] = ver
    if not ver.ok:
        raise CertificationError(f"the plan failed its re-solve check: {ver}")


def _verify_batch(model: Model, plans: list[Plan]) -> None:
    """The re-solve checks of a batch of plans, as one batched estimate."""
    todo = [p for p in plans if "verification" in p.certificate and p.certificate["verification"] is None]
    if not todo:
        return
    Q, _ = model.check_posture(np.array([p.q for p in todo]))
    A = np.array([p.nominal.moment_arms for p in todo])  # the postures' moment arms, as planned with
    est = _estimate_model(model, Q, True, A, np.array([p.tau_human for p in todo]),
                          eta0=np.array([p.eta for p in todo]))
    for k, p in enumerate(todo):
        try:
            _record_verification(p, p._compare(np.asarray(est.forces[k]), np.asarray(est.moment_arms[k])))
        except CertificationError as e:
            e.add_note(f"frame {plans.index(p)} of {len(plans)}")
            raise
