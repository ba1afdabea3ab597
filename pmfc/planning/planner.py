"""The plan front end: :func:`plan` over frames, one frame's search, and the plan packaged."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from .._common import FREE, SATURATED, ZERO, readonly_view
from ..device import Device, TorqueDevice, TorqueSet, bounded_lsq
from ..errors import CertificationError, PmfcTypeError, PmfcValueError
from ..estimation import Estimate, estimate, estimate_at, estimate_with_capacities
from ..model import Model, as_frames
from ..solvers.layout import farkas, solve_daqp
from .engine import (
    OPEN,
    STATE_TOL,
    Node,
    NodeFailure,
    Problem,
    branch_and_bound,
    into_ball,
    local_improve,
    node_qp,
    pattern_kkt,
    solve_node,
    target_state,
    torque_search,
)
from .inputs import (
    check_count,
    check_device,
    check_flag,
    check_hand_force,
    check_method,
    check_nontarget,
    check_relax,
    per_frame_targets,
)
from .results import Plan, PlanCertificate, TargetResult, record_verification, verify_batch
from .targets import ResolvedTargets, resolve_targets
from .task import TaskSetup, diagnose

__all__ = ["plan", "plan_one", "package_plan", "PlanOptions", "Outcome", "RELAXED_STEPS", "SOFT_STEPS"]


#: Steps of the pattern iteration that guesses a plan's pattern after the nominal one.
RELAXED_STEPS = 3


#: Steps of the same iteration on the soft-target problem, the next guess.
SOFT_STEPS = 8


def _weight_other_than_one(w: Any) -> bool:
    """Whether a ``nontarget`` weight is not the default 1 (a non-number counts as 1: check_nontarget names it)."""
    try:
        return float(w) != 1.0
    except (TypeError, ValueError):
        return False


def plan(
    model: Model,
    q: Any,
    tau_task: Any,
    targets: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    *,
    device: TorqueDevice | str | None = None,
    hand_force: Any = None,
    nontarget: str | Mapping[str, float] = "min_change",
    relax: bool | float = False,
    exact: bool = False,
    max_nodes: int = 200_000,
    method: str = "auto",
    physiology: bool = False,
    qd: Any = None,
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
    device : IdealDevice, LinearDevice, Device, AttachedOrthosis, str or None
        The assist device (anything with ``torque_set(model, q)``, the
        :class:`~pmfc.device.TorqueDevice` protocol, or a bundled device's name such as
        ``"orthosis4"``: :func:`pmfc.list_devices`); ``None`` is an ideal device acting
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
        0 leaves a muscle free to change). A weight other than 1 on a target muscle is
        an error: its force is set by its target.
    relax : bool or float
        If the targets cannot be met, return the nearest plan instead (Gallagher, Ding
        & Ueda 2013): minimise ``w * sum_j ((f_j - f_d,j) / max(f_d,j, 0.01 fmax_j))^2``
        over the targets plus the non-target objective, under the same constraints;
        ``w`` is 1000 for ``True`` or the number given (finite, > 0; 0 is ``False``).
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
    method : {"auto", "regions", "search"}
        ``"regions"``: build the region map of the frame (:func:`pmfc.regions`) and solve
        one node QP in every region that allows the targets: the verdict is exact by
        construction, an infeasible verdict is the complete map with one LP verdict per
        region (``certificate["proof"] == "region map"``), and the plan is the **global**
        minimum of the non-target objective (``certificate["optimum"] == "global"``); so
        a batch's frames get the plans of single calls. Its cost is the map's (from
        milliseconds to minutes: ``docs/regions.md``); a map beyond
        ``pmfc.planning.regions.MAX_REGIONS`` cells raises
        :class:`~pmfc.planning.regions.TooManyRegionsError`. ``"search"``: the torque-space
        and pattern searches (a local optimum unless ``exact``). ``"auto"`` (default): the
        search, whose cost ``max_nodes`` bounds.
    physiology : bool
        Plan for the wearer whose muscles have OpenSim's capacities at each frame, as
        ``pmfc.estimate(..., physiology=True)`` estimates them: ``fmax`` and PCSA times
        the frame's ``fl fv cos(alpha)`` (:meth:`Model.capacity_factors`; the model must
        carry physiology). Each frame is planned, and checked, on the wearer's model at
        its own capacities (:meth:`Model.with_capacities`: ``plan.model``), so targets
        given as :class:`pmfc.Activation` are fractions of those capacities. A batch is
        planned frame by frame without warm starts between frames whose capacities differ.
        (An activation floor, ``min_activation``, is not available to plans yet.)
    qd : array_like, shape (M,) or (T, M), optional
        Joint velocities [rad/s] for ``physiology=True`` (the fibre velocities); every
        fibre at rest when omitted. Only with ``physiology=True``.

    Returns
    -------
    Plan or list of Plan
        One plan, or one per frame for a batch (each with the same guarantees).

    Raises
    ------
    TypeError, ValueError
        For an option of the wrong type or out of range (``relax`` negative or NaN,
        ``max_nodes`` not an integer >= 1, ``exact`` not a bool, ``device`` not a device),
        naming the option.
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
    if not isinstance(model, Model):
        raise PmfcTypeError(f"model must be a pmfc.Model, got {type(model).__name__} {model!r:.60}"
                            + ("; load it first: pmfc.load_model(...)" if isinstance(model, str) else ""))
    hand = check_hand_force(hand_force)  # checked first, as before the options became a record
    if isinstance(nontarget, Mapping):
        frames = targets if isinstance(targets, (list, tuple)) else [targets]
        named = sorted({m for fr in frames if isinstance(fr, Mapping) for m in fr
                        if m in nontarget and _weight_other_than_one(nontarget[m])})
        if named:
            raise PmfcValueError(f"nontarget weighs {named}, which are targets: a target's force is set by its "
                                 "target, so a non-target weight on it would have no effect; leave it out")
    options = PlanOptions(check_device(device), check_nontarget(model, nontarget), check_relax(relax),
                          check_flag(exact, "exact"), check_count(max_nodes, "max_nodes"), hand,
                          check_method(method, hand))
    Q, q_batch = model.check_posture(q)
    Tau, tau_batch = as_frames(tau_task, model.n_coordinates, "tau_task", model.coordinates)
    per_frame = per_frame_targets(targets)
    factors = _capacity_factors(model, Q, qd, physiology)
    if factors is not None and len(factors) > 1:
        q_batch = True  # velocities of several frames at one posture
        Q = np.broadcast_to(Q, (len(factors), Q.shape[1]))
    if q_batch or tau_batch or per_frame is not None:
        T = max(len(Q), len(Tau))
        if len(Q) not in (1, T) or len(Tau) not in (1, T):
            raise PmfcValueError(f"q has {len(Q)} frames but tau_task has {len(Tau)}")
        if per_frame is not None and T == 1:  # one task, a batch of target sets
            T = len(per_frame)
        if per_frame is not None and len(per_frame) != T:
            raise PmfcValueError(f"targets has {len(per_frame)} mappings (one per frame) but q and tau_task have "
                                 f"{T} frames")
        frame_targets = per_frame if per_frame is not None else [cast(Mapping[str, Any], targets)] * T
        Q = np.broadcast_to(Q, (T, Q.shape[1]))
        Tau = np.broadcast_to(Tau, (T, Tau.shape[1]))
        if factors is not None and len(factors) not in (1, T):
            raise PmfcValueError(f"qd has {len(factors)} frames but q and tau_task have {T}")
        K = None if factors is None else np.broadcast_to(factors, (T, model.n_muscles))
        # The nominal states and the re-solve checks of all frames are one batched estimate
        # each; the search runs frame by frame, warm-started from the previous frame's pattern.
        nominal = (estimate(model, Q, Tau) if K is None else
                   estimate_with_capacities(model, Q, model.paths.moment_arms(Q), Tau, model.fmax * K,
                                            model.pcsa * K))
        out, warm = [], None
        carry: dict[str, Any] = {}
        for t in range(T):
            # A frame warm-starts from the previous one's pattern, and its torque search (a
            # proof) replays the last one's splits, where both name the same target muscles
            # (a trajectory, a ramp); independent tasks start cold (and so do frames whose
            # capacities differ: physiology).
            frame_model = model if K is None else model.with_capacities(K[t])
            if t and (set(frame_targets[t]) != set(frame_targets[t - 1])
                      or (K is not None and not np.array_equal(K[t], K[t - 1]))):
                warm, carry = None, {}
            try:
                p = plan_one(frame_model, Q[t], Tau[t], frame_targets[t], options, warm=warm,
                             nominal=nominal.frame(t), verify=False, carry=carry)
            except Exception as e:
                e.add_note(f"while planning frame {t} of {T}")
                raise
            warm = p.states
            out.append(p)
        verify_batch(model, out)
        return out
    assert isinstance(targets, Mapping)  # a sequence made a batch above
    return plan_one(model if factors is None else model.with_capacities(factors[0]), Q[0], Tau[0], targets,
                    options)


def _capacity_factors(model: Model, Q: np.ndarray, qd: Any, physiology: Any) -> np.ndarray | None:
    """The frames' capacity factors (T, N) for ``physiology=True``, else None (``qd`` then refused)."""
    if not isinstance(physiology, (bool, np.bool_)):
        raise PmfcTypeError(f"physiology must be True or False, got {type(physiology).__name__} {physiology!r:.60}")
    if not physiology:
        if qd is not None:
            raise PmfcValueError("qd gives the fibre velocities of physiology=True and is used for nothing else; "
                                 "pass physiology=True or leave qd out")
        return None
    return np.atleast_2d(model.capacity_factors(Q, qd))


@dataclass(frozen=True)
class PlanOptions:
    """The checked options of a plan search: :func:`plan`'s keywords of the same names.

    ``nontarget`` is :func:`~pmfc.planning.inputs.check_nontarget`'s answer and ``hand``
    :func:`~pmfc.planning.inputs.check_hand_force`'s (``(lower, upper, norm)`` [N]).
    """

    device: TorqueDevice | None = None
    nontarget: str | np.ndarray = "min_change"
    relax: bool | float = False
    exact: bool = False
    max_nodes: int = 200_000
    hand: tuple[np.ndarray, np.ndarray, float | None] | None = None
    method: str = "search"


@dataclass(frozen=True)
class Outcome:
    """What one frame's search found, for :func:`package_plan`.

    ``result`` is ``(nu, x, pattern)`` of the plan found (scaled multipliers, actuator and
    hand forces [N], the muscles' states), or None where there is none at all.
    """

    status: str
    reasons: list[str]
    result: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    stats: dict


class _FrameSearch:
    """One frame's search for a plan: its statistics, warm start and soft-target problem.

    :meth:`run` searches one problem (the targets held exactly, or the soft-target problem
    for the nearest plan): first guesses, then the torque-space search, then the pattern
    branch and bound, and local moves from what it found.
    """

    def __init__(self, setup: TaskSetup, idx: np.ndarray, alpha: np.ndarray, w_a: np.ndarray,
                 options: PlanOptions, warm: np.ndarray | None, carry: dict[str, Any] | None) -> None:
        self.setup, self.options, self.warm, self.carry = setup, options, warm, carry
        self.region_map: Any = None  # the task's map, where the caller built one (method="regions")
        self.N = setup.B.shape[1]
        self.stats: dict[str, Any] = {"nodes": 0, "pruned_infeasible": 0, "moves": 0, "truncated": False}
        # The soft-target problem's weights: the nearest plan, and a source of first guesses.
        relax = options.relax
        wt = 1000.0 if relax is True else float(relax) if relax else 1000.0
        self.w_r, self.ref_r = w_a.copy(), setup.a0.copy()
        self.w_r[idx] = wt / np.maximum(alpha, 0.01) ** 2
        self.ref_r[idx] = np.minimum(alpha, 1.0)

    @functools.cached_property
    def soft(self) -> Problem:
        """The soft-target problem: targets as weighted relative errors in the objective."""
        pb = self.setup.problem({}, self.w_r, self.ref_r)
        assert pb is not None  # no fixed targets: nothing can be inconsistent
        return pb

    def nominal_pattern(self) -> np.ndarray:
        """The nominal estimate's pattern (a new array)."""
        return np.asarray(self.setup.nominal.active_set).astype(np.int8)

    def soft_guess(self) -> np.ndarray | None:
        """A pattern from a local descent on the soft-target problem (a heuristic).

        Fully decided patterns are true plans, and the nominal pattern is feasible for the
        soft problem whenever the device can make zero torque; moving across boundaries
        while the weighted target error drops often ends in the targets' pattern.
        """
        start = (self.warm if self.warm is not None else np.asarray(self.setup.nominal.active_set)
                 ).astype(np.int8).copy()
        soft = self.soft
        try:
            node = solve_node(soft, start, self.stats)
            if node is None:
                return None
            _, pattern = local_improve(soft, start, node, self.stats, max_moves=4 * self.N, together=True)
        except NodeFailure:
            return None
        return pattern

    def iterate(self, pb: Problem, on: Problem, steps: int, key: str, guess: np.ndarray,
                root: np.ndarray) -> tuple[np.ndarray, Node] | None:
        """A solvable pattern by pattern iteration on ``on`` from the nominal pattern ``guess`` (a heuristic).

        The pattern's QP (of ``on``) without its pattern's inequalities gives multipliers
        whose own pattern is the next guess; each guess, targets at their states (``root``),
        is tried on ``pb``, for at most ``steps`` steps. ``on`` is ``pb`` itself or the
        soft-target problem, whose QPs are feasible where ``pb``'s are not.
        """
        fixed = list(pb.fixed)
        g = guess.copy()
        if on is not pb:  # the soft problem has no fixed targets: its own start
            g[fixed] = np.asarray(self.setup.nominal.active_set)[fixed]
        D = on.sizes[0]
        for _ in range(steps):
            sol = solve_daqp(node_qp(on, g, inequalities=False)[0])
            self.stats[key] = self.stats.get(key, 0) + 1
            if sol is None or not sol.found or sol.x is None:
                return None
            h = on.H @ np.asarray(sol.x)[:D] + on.h_off
            nxt = np.where(h <= 0.0, ZERO, np.where(h >= 1.0, SATURATED, FREE)).astype(np.int8)
            if on is pb:
                nxt[fixed] = root[fixed]
            if np.array_equal(nxt, g):
                return None
            g = nxt
            trial = g.copy()
            trial[fixed] = root[fixed]
            if np.array_equal(trial, guess):  # the nominal guess, tried before
                continue
            try:
                node = solve_node(pb, trial, self.stats, confirm=False)
            except NodeFailure:
                node = None
            if node is not None:
                return trial, node
        return None

    def guesses(self, pb: Problem, root: np.ndarray, soft_guesses: bool) -> list[tuple[str, Any]]:
        """The first guesses in order, ``(name, pattern or a function giving one)``.

        The warm start (previous frame's) pattern, then the nominal one, targets fixed;
        then the pattern iteration, and with ``soft_guesses`` the soft-target problem's.
        """
        firsts = [self.nominal_pattern()]
        if self.warm is not None:
            firsts.insert(0, np.asarray(self.warm).astype(np.int8))
        for g in firsts:
            g[list(pb.fixed)] = root[list(pb.fixed)]
        if len(firsts) == 2 and np.array_equal(firsts[0], firsts[1]):
            firsts.pop()  # the warm start is the nominal pattern: one node, confirmed
            names_first: tuple[str, ...] = ("warm start",)
        else:
            names_first = ("warm start",) * (len(firsts) - 1) + ("nominal",)
        guess = firsts[-1]  # the pattern iteration's start
        out: list[tuple[str, Any]] = [(n, g) for n, g in zip(names_first, firsts, strict=True)]
        out.append(("pattern iteration", lambda: self.iterate(pb, pb, RELAXED_STEPS, "relaxed_qps", guess, root)))
        if soft_guesses:
            out.append(("soft pattern iteration",
                        lambda: self.iterate(pb, self.soft, SOFT_STEPS, "soft_qps", guess, root)))
            out.append(("soft targets", self.soft_guess))
        return out

    def first_plan(self, pb: Problem, root: np.ndarray, soft_guesses: bool) -> tuple[Node, np.ndarray] | None:
        """The first guess that is a plan: ``(node, pattern)``, or None."""
        for name, g in self.guesses(pb, root, soft_guesses):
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
                    node = solve_node(pb, g, self.stats, confirm=name != "nominal" or not pb.fixed)
                except NodeFailure:
                    node = None
            if node is not None:
                self.stats["first_pattern"] = name
                return node, g
        return None

    def decide(self, pb: Problem, root: np.ndarray) -> tuple[Node, np.ndarray] | None:
        """The torque-space search, then the pattern branch and bound: a plan, or None (a proof).

        Raises ``RuntimeError`` where the pattern search reaches ``max_nodes``.
        """
        stats, exact, max_nodes = self.stats, self.options.exact, self.options.max_nodes
        found, proven = None, False
        if not exact:
            found, proven = torque_search(pb, stats, max_nodes, self.carry)
            if found is not None:
                stats["first_pattern"] = "torque search"
        if found is None and not proven:
            found = branch_and_bound(pb, root, exhaustive=exact, stats=stats, max_nodes=max_nodes)
            if found is not None:
                stats["first_pattern"] = "pattern search"
            if stats["truncated"]:
                searched = ("the torque-space search and then the pattern search"
                            if "torque_boxes" in stats else "the pattern search")
                raise RuntimeError(
                    f"{searched} reached max_nodes={max_nodes} without a proof; raise max_nodes "
                    "or use fewer open muscles (exact=False)")
        return found

    def run_regions(self, pb: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(nu, p, pattern) of the globally least non-target change, from the region map; None: a proof.

        Every region whose states allow the targets gets its node QP (the targets' states
        imposed: a target at 0 or 1 lies on that boundary of a free region); the best is
        the global optimum, since the map's closed regions cover every device command.
        Where the map already holds the target muscles' region images (a sweep computed
        them), only the regions whose image holds the targets (to ``10 x CONTAINS_TOL``, a
        conservative filter) are tried.
        """
        from .regions import CONTAINS_TOL, map_of_setup

        rmap = self.region_map if self.region_map is not None else map_of_setup(self.setup)
        stats = self.stats
        stats["regions"] = len(rmap)
        stats["region_qps"] = 0
        want = {j: target_state(al) for j, al in pb.fixed.items()}
        images = rmap.known_images(np.fromiter(pb.fixed, dtype=int)) if pb.fixed else None
        if images is not None:
            point = np.array([[pb.fixed[int(j)] for j in images.index]])
            reaching = images.regions_reaching(point, tol=10 * CONTAINS_TOL)[0]
        candidates: dict[bytes, np.ndarray] = {}
        for k, r in enumerate(rmap):
            if images is not None and not reaching[k]:
                continue
            states = r.states.copy()
            ok = True
            for j, st in want.items():
                if states[j] != st and states[j] != FREE:
                    ok = False
                    break
                states[j] = st
            if ok:
                candidates.setdefault(states.tobytes(), states)
        # A region's objective is at least what its muscles at a bound cost (free ones may
        # cost nothing): regions in that order, and none tried once its bound reaches the best.
        found = list(candidates.values())
        lower = [float(np.sum(np.where(st == ZERO, pb.w * pb.ref ** 2,
                                       np.where(st == SATURATED, pb.w * (1.0 - pb.ref) ** 2, 0.0))))
                 for st in found]
        best: Node | None = None
        best_states = None
        empty: list[np.ndarray] = []
        for k in np.argsort(lower, kind="stable"):
            if best is not None and lower[k] >= best.value:
                stats["region_bounded"] = stats.get("region_bounded", 0) + 1
                continue
            states = found[k]
            stats["region_qps"] += 1
            node = solve_node(pb, states, stats)
            if node is None:
                empty.append(states)
            elif best is None or node.value < best.value:
                best, best_states = node, states
        if best is None or best_states is None:
            # The proof: the complete map, and for each region tried a Farkas certificate of its
            # node's infeasibility (a node reduced to a point is checked by evaluation); one HiGHS
            # found no certificate for rests on its LP verdict alone, and regions left out by
            # known images (a sweep's) on those images' LP support values.
            stats["proof"] = "region map"
            certified = 0
            for states in empty:
                qp = node_qp(pb, states)[0]
                certified += qp.P.shape[0] == 0 or farkas(qp) is not None
            stats["region_farkas"] = certified
            return None
        pattern = best_states
        stats["first_pattern"] = "region map"
        # Global where every region's QP was solved to DAQP's or HiGHS's accuracy; a node left
        # to the interior-point fallback (inexact) leaves the claim unproved.
        stats["optimum"] = "global" if not stats.get("inexact_nodes", 0) else "unproved"
        res = stats["pattern_qp_kkt"] = pattern_kkt(pb, pattern, best)
        stats["pattern_qp_optimal"] = bool(res["primal"] <= 1e-7 and res["dual"] <= 1e-6 and abs(res["gap"]) <= 1e-6)
        return pb.nu_p + pb.Z @ best.y, best.p * pb.p_scale, pattern

    def run(self, pb: Problem, soft_guesses: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(nu, p, pattern) of the best plan found, or None if there is none (a proof).

        ``soft_guesses``: the soft-target problem's guesses follow the pattern iteration
        (for targets held exactly; the soft problem's own search has none).
        """
        root = np.full(self.N, OPEN, dtype=np.int8)
        for j, al in pb.fixed.items():
            root[j] = target_state(al)
        exact = self.options.exact
        found = None if exact else self.first_plan(pb, root, soft_guesses)
        if found is None:
            found = self.decide(pb, root)
        if found is None:
            return None
        node, pattern = found
        if not exact:
            node, pattern = local_improve(pb, pattern, node, self.stats, max_moves=4 * self.N)
        self.stats["optimum"] = "global" if exact else "local"
        k = self.stats["pattern_qp_kkt"] = pattern_kkt(pb, pattern, node)
        # Optimal within its pattern (the non-target objective's certificate);
        # the plan itself is certified by its re-solve check whatever this says.
        self.stats["pattern_qp_optimal"] = bool(k["primal"] <= 1e-7 and k["dual"] <= 1e-6 and abs(k["gap"]) <= 1e-6)
        return pb.nu_p + pb.Z @ node.y, node.p * pb.p_scale, pattern


def plan_one(
    model: Model, q: np.ndarray, tau: np.ndarray, targets: Mapping[str, Any], options: PlanOptions, *,
    warm: np.ndarray | None = None, nominal: Estimate | None = None, verify: bool = True,
    setup: TaskSetup | None = None, carry: dict[str, Any] | None = None, region_map: Any = None,
) -> Plan:
    """One frame's plan; ``setup`` (built for the same task, device, objective and hand force) is reused.

    ``warm`` is a pattern to try first (the previous frame's); ``carry`` is a batch's state
    from frame to frame (the torque search's split tree, :func:`torque_search`);
    ``region_map`` the task's :class:`~pmfc.planning.regions.RegionMap` where one is built
    (``options.method == "regions"``).
    """
    if setup is not None:
        nominal = setup.nominal
    if nominal is None:
        Q = q[None]  # checked by plan()
        nominal = estimate_at(model, Q, False, model.paths.moment_arms(Q), tau)
    wanted = resolve_targets(targets, model.muscles, nominal.forces, model.fmax)
    if setup is None:
        setup = TaskSetup.build(model, q, tau, nominal, options.device, options.nontarget, options.hand)
    idx = wanted.muscles
    alpha = wanted.desired / model.fmax[idx]
    reasons = _beyond_fmax(model, idx, wanted.desired, alpha)
    w_a = setup.weights(idx, options.nontarget)
    frame = _FrameSearch(setup, idx, alpha, w_a, options, warm, carry)
    frame.region_map = region_map
    ts = setup.ts
    empty = np.flatnonzero(ts.lower > ts.upper)
    if empty.size:  # an actuator that cannot be within its ratings here: no plan at all
        reasons.append("the device cannot be used at this posture: " + "; ".join(
            ts.notes[k] if ts.notes else f"{ts.actuators[k]}: {ts.lower[k]:.4g} N > {ts.upper[k]:.4g} N"
            for k in empty))
        return package_plan(setup, wanted, Outcome("infeasible", reasons, None, frame.stats))
    fixed = {int(j): float(al) for j, al in zip(idx, alpha, strict=True)}
    status, result = _search(frame, fixed, w_a, reasons, targets_possible=not reasons,
                             by_regions=options.method == "regions")
    hand_norm = None if options.hand is None else options.hand[2]
    out = package_plan(setup, wanted, Outcome(status, reasons, result, frame.stats), verify=False,
                       hand_norm=hand_norm)
    if result is not None:
        out = _complete(out, setup, w_a, hand_norm, verify)
    return out


def _beyond_fmax(model: Model, idx: np.ndarray, desired: np.ndarray, alpha: np.ndarray) -> list[str]:
    """The reason that targets beyond ``fmax`` give (none where all are within)."""
    fmax = model.fmax
    over = [model.muscles[j] for j, al in zip(idx, alpha, strict=True) if al > 1.0 + STATE_TOL]
    if not over:
        return []
    return ["target beyond fmax: " + ", ".join(
        f"{m} wants {d:.4g} N > fmax {fmax[model.muscle_index(m)]:.4g} N"
        for m, d in zip([model.muscles[j] for j in idx], desired, strict=True) if m in over)]


def _search(frame: _FrameSearch, fixed: dict[int, float], w_a: np.ndarray, reasons: list[str],
            targets_possible: bool, by_regions: bool = False,
            ) -> tuple[str, tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
    """``(status, result)`` of a frame: the targets' search, else the reasons and the nearest plan.

    ``reasons`` is extended in place. ``targets_possible`` is False where a target is
    beyond ``fmax`` (no search for the targets themselves). ``by_regions``: the targets'
    question is answered from the region map (:meth:`_FrameSearch.run_regions`).
    """
    setup, hand = frame.setup, frame.options.hand
    result = None
    status = "infeasible"
    if targets_possible:
        pb = setup.problem(fixed, w_a, setup.a0)
        if pb is None:
            result = None
        elif by_regions:
            result = frame.run_regions(pb)
            if result is None:
                n = frame.stats["regions"]
                reasons.append(f"no region of the wearer's response reaches the targets (a complete map of {n} "
                               f"region{'s' if n != 1 else ''})")
        else:
            result = frame.run(pb, soft_guesses=True)
        if result is not None:
            status = "feasible"
    if result is None:
        reasons.extend(diagnose(setup.model, setup.H, setup.ts, fixed))
        if hand is not None:
            reasons.append("the wearer's hand force is bounded: " + (
                f"|F| <= {hand[2]:.4g} N" if hand[2] is not None else
                f"{np.round(hand[0], 3).tolist()} <= F <= {np.round(hand[1], 3).tolist()} N"))
        # The nearest plan: targets become soft (weighted relative errors).
        result = frame.run(frame.soft)
        if result is None:
            reasons.append("the device cannot even keep the task without changing any muscle: "
                           "no plan satisfies its limits")
        elif frame.options.relax:
            status = "relaxed"
    return status, result


def _complete(out: Plan, setup: TaskSetup, w_a: np.ndarray, hand_norm: float | None, verify: bool) -> Plan:
    """A packaged plan completed: the device's forces, the limits they sit at, the objective, the re-solve check.

    With a pneumatic :class:`~pmfc.Device` the actuator forces become the device's own
    least-effort split and get pressure commands; the limits the forces sit at join the
    reasons; the non-target objective's value is stored; ``verify`` runs the re-solve check.
    """
    model, q, ts, dev, n_device = setup.model, setup.q, setup.ts, setup.device, setup.n_device
    changes: dict[str, Any] = {}
    device_forces = out.device_forces
    if isinstance(dev, Device):
        # The actuator forces of the assist: the device's own certified least-effort split
        # (the search's split is any one that balances), and their pressure commands --
        # none for an infeasible verdict, whose numbers describe the nearest plan only.
        dq = dev.device_posture(model, q)
        rows = [model.coordinate_index(c) for c in dev.kinematic_coordinates]
        device_forces = changes["device_forces"] = dev.distribute(dq, out.tau_assist[rows])
        if out.status != "infeasible":
            changes["pressures"] = dev.pressures(dq, device_forces)
    if ts.E.shape[1]:
        x = device_forces if out.hand_force is None else np.concatenate([device_forces, out.hand_force])
        extra = [r for r in _limit_reasons(ts, x, out.status, hand_norm, n_device)
                 if not any(r in shown for shown in out.reasons)]  # a note the diagnosis already lists
        changes["reasons"] = out.reasons + tuple(extra)
    # The non-target objective at the plan.
    a = out.forces / model.fmax
    value = float(np.sum(w_a * (a - setup.a0) ** 2) + device_forces @ setup.Qp[:n_device, :n_device] @ device_forces)
    out.certificate.objective = value
    changes["nontarget_change"] = value
    for name, v in changes.items():  # the plan being completed (frozen for its users), arrays read-only
        object.__setattr__(out, name, readonly_view(v))
    if verify:
        record_verification(out, out.verify())
    return out


def package_plan(setup: TaskSetup, wanted: ResolvedTargets, outcome: Outcome, *, verify: bool = True,
                 hand_norm: float | None = None) -> Plan:
    """Build the Plan of one frame's ``outcome``; ``setup.ts`` may carry the hand force's 3 columns ``-J^T``.

    Without a plan (``outcome.result`` None) it reports the nominal state. The actuator
    (and hand) forces are polished to balance exactly; ``verify`` runs the re-solve check
    at once (a batch checks all its frames together instead: :func:`verify_batch`).
    """
    model, q, tau, nominal, ts = setup.model, setup.q, setup.tau, setup.nominal, setup.ts
    B, H, n_device, J = setup.B, setup.H, setup.n_device, setup.J
    idx, desired, labels = wanted
    status, reasons, result, stats = outcome.status, outcome.reasons, outcome.result, outcome.stats
    M, K = model.n_coordinates, ts.E.shape[1]
    fmax = model.fmax
    hand = None if J is None else np.zeros(3)
    if result is None:  # no plan at all: report the nominal state, with no device forces
        a = np.asarray(nominal.activations)
        nu = np.asarray(nominal.eta) * 2.0 / model.specific_tension**2
        p = np.full(n_device, np.nan)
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
                    x = bounded_lsq(ts.E, r, ts.lower, ts.upper)
            if hand_norm is not None and np.linalg.norm(x[n_device:]) > hand_norm:
                # The box solution left the ball: keep the node's hand force, balance with the device.
                F = x_node[n_device:]
                for _ in range(3):  # onto box and ball together (the box may exclude 0)
                    F = into_ball(np.clip(F, ts.lower[n_device:], ts.upper[n_device:]), hand_norm)
                x = np.concatenate([bounded_lsq(ts.E[:, :n_device], tau - B @ a - ts.E[:, n_device:] @ F,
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
    certificate = PlanCertificate.from_stats(stats, verifiable=result is not None)
    states = np.where(a <= 0.0, ZERO, np.where(a >= 1.0, SATURATED, FREE)).astype(np.int8)
    out = Plan(
        feasible=status == "feasible", status=status, reasons=tuple(reasons), muscles=model.muscles,
        coordinates=model.coordinates, q=q.copy(), tau_task=tau.copy(), tau_human=tau_human,
        tau_assist=tau_assist, eta=model.specific_tension**2 * nu / 2.0, forces=forces, nominal=nominal,
        ratios=ratios, targets=tres, nontarget_change=float("nan"), device_forces=p,
        actuators=ts.actuators[:n_device], hand_force=hand,
        states=states if result is not None else pattern, certificate=certificate, model=model,
        torque_set=TorqueSet(ts.E[:, :n_device], ts.lower[:n_device], ts.upper[:n_device], ts.actuators[:n_device]),
        tau_given=tau_given.copy(),
        hand_bounds=None if J is None else (ts.lower[n_device:], ts.upper[n_device:], hand_norm),
    )
    if result is not None:  # a batch verifies all its frames at once (``verify_batch``)
        if verify:
            record_verification(out, out.verify())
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
