"""The torque-space verdict for bounded devices (pmfc.feasibility)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import pmfc
from pmfc.planning import engine, feasibility
from pmfc.planning.targets import resolve_targets
from pmfc.planning.task import TaskSetup
from pmfc.solvers import lp


def _problem(model, q, tau, targets, device):
    """The planner's scaled problem (the one pmfc.plan builds) and the data decide() takes."""
    nominal = pmfc.estimate(model, q, tau)
    idx, desired, _ = resolve_targets(targets, model.muscles, nominal.forces, model.fmax)
    setup = TaskSetup.build(model, q, tau, nominal, device, "min_change")
    fixed = {int(j): float(d / model.fmax[j]) for j, d in zip(idx, desired, strict=True)}
    return setup.problem(fixed, setup.weights(idx, "min_change"), setup.a0)


def _args(pb):
    idx = np.array(list(pb.fixed), dtype=int)
    return (pb.B, pb.c, pb.nu_p, pb.Z, pb.E, pb.p_lo, pb.p_hi, pb.tau, idx,
            np.array([pb.fixed[j] for j in idx]))


def _random_case(seed, N=12, M=4, K=5, n_t=2):
    rng = np.random.default_rng(seed)
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.7)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    device = pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, 60.0)
    tau = (rng.uniform(0, 0.3, N) ** 2 * model.fmax) @ A.T
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    active = np.flatnonzero(f0 > 1e-3 * model.fmax)
    chosen = rng.choice(active, min(n_t, len(active)), replace=False)
    targets = {model.muscles[j]: float(rng.uniform(0.5, 1.5)) for j in chosen}
    return model, tau, targets, device


def test_lower_bound_never_exceeds_the_gap():
    """Over random boxes, the bound is below f(a) - m(Z^T B a) at points of the box's balance."""
    model, tau, targets, device = _random_case(3)
    pb = _problem(model, np.zeros(4), tau, targets, device)
    assert pb is not None
    S = feasibility.TorqueSearch(*_args(pb))
    root = S.root_box()
    assert not isinstance(root, str)
    lo0, hi0 = root
    rng = np.random.default_rng(0)
    A, b, lb_, ub_ = S.balance_system()
    bounds = list(zip(lb_, ub_, strict=True))
    checked = 0
    for _ in range(30):
        u, v = np.sort(rng.uniform(size=(2, S.D)), axis=0)
        lo, hi = lo0 + u * (hi0 - lo0), lo0 + (u + 0.5 * (v - u) + 0.2) * (hi0 - lo0)
        hi = np.minimum(hi, hi0)
        V = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
        mv = np.array([S.m(x)[0] for x in V])
        if not np.all(np.isfinite(mv)):
            continue
        bound, _ = S.lower_bound(V, mv)
        # Points of the box's balance: LPs with random objectives, s kept in the box.
        rows = np.hstack([S.BZ.T, np.zeros((S.D, S.K))])
        for _ in range(5):
            res = linprog(rng.normal(size=A.shape[1]), A_ub=np.vstack([rows, -rows]), b_ub=np.r_[hi, -lo],
                          A_eq=A, b_eq=b, bounds=bounds, method="highs")
            if res.status != 0:
                assert bound == np.inf
                break
            a = np.clip(res.x[:S.N], 0, 1)
            gap = S.f(a) - S.m(S.BZ.T @ a)[0]
            assert bound <= gap + 1e-9, (bound, gap)
            checked += 1
    assert checked >= 20


def test_m_does_not_depend_on_the_order_of_its_solves():
    """m(s) starts each DAQP solve from the last one's active set: the answers are those of cold solves."""
    model, tau, targets, device = _random_case(3)
    pb = _problem(model, np.zeros(4), tau, targets, device)
    assert pb is not None
    root = feasibility.TorqueSearch(*_args(pb)).root_box()
    assert not isinstance(root, str)
    lo, hi = root
    rng = np.random.default_rng(1)
    S0 = feasibility.TorqueSearch(*_args(pb))
    points = S0.points(lo + rng.uniform(size=(40, S0.r)) * (hi - lo))
    warm = [S0.m(s) for s in points]
    solved = 0
    for s, (value, a) in zip(points, warm, strict=True):
        cold = feasibility.TorqueSearch(*_args(pb)).m(s)  # a fresh search: a cold start
        assert (value == np.inf) == (cold[0] == np.inf)
        if a is not None and cold[1] is not None:
            assert abs(value - cold[0]) <= 1e-12 * S0.scale
            assert np.abs(a - cold[1]).max() <= 1e-9
            solved += 1
    assert solved >= 30
    assert S0._m_sense[:S0.N].any()  # the later solves did start warm


def test_a_replayed_tree_keeps_the_verdict_and_skips_half_the_boxes():
    """The next frame (task torque up 0.2 %) replays this frame's splits: the same proof, half the boxes examined.

    Measured: 53 boxes fresh, 27 examined and 26 split unexamined with the replay.
    """
    model, tau, targets, device = _random_case(2, 14, 4, 5, 2)
    q = np.zeros(4)
    first = feasibility.decide(*_args(_problem(model, q, tau, targets, device)))
    pb = _problem(model, q, 1.002 * tau, targets, device)
    fresh = feasibility.decide(*_args(pb))
    again = feasibility.decide(*_args(pb), replay=first.tree)
    assert first.verdict == fresh.verdict == again.verdict == "infeasible"
    assert fresh.replayed == 0 and again.replayed > 0 and again.boxes < 0.7 * fresh.boxes, (fresh, again)
    assert again.tree is not None and again.tree.size == again.boxes + again.replayed
    assert again.tree.fresh == first.boxes  # the chain's first search
    # A tree is replayed only onto a close problem: not onto another task's (here, 50 % more torque).
    other = feasibility.decide(*_args(_problem(model, q, 1.5 * tau, targets, device)), replay=first.tree)
    assert other.replayed == 0
    # Nor a feasible search's tree (it stopped where it met its plan).
    assert feasibility.decide(*_args(pb), replay=dataclasses.replace(first.tree, proof=False)).replayed == 0


def test_a_proof_reports_how_near_its_problem_came_to_a_plan():
    """Decision.root_bound is the root box's bound of the gap; least_gap, a gap met, is positive in a proof."""
    model, tau, targets, device = _random_case(2, 14, 4, 5, 2)
    pb = _problem(model, np.zeros(4), tau, targets, device)
    d = feasibility.decide(*_args(pb))
    assert d.verdict == "infeasible" and d.boxes > 1
    assert d.root_bound < 0.0 < d.least_gap < np.inf, d  # the root was split; a proof's gap is positive
    # root_bound is the root box's own bound.
    S = feasibility.TorqueSearch(*_args(pb))
    lo, hi = S.root_box()
    V = S.points(np.array(list(itertools.product(*zip(lo, hi, strict=True)))))
    bound, _ = S.lower_bound(V, np.array([S.m(v)[0] for v in V]))
    assert bound / S.scale == pytest.approx(d.root_bound, rel=1e-6, abs=1e-12)
    # The planner passes them on.
    p = pmfc.plan(model, np.zeros(4), tau, targets, device=device)
    assert p.status == "infeasible" and p.certificate["torque_margins"] == pytest.approx((d.root_bound, d.least_gap))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1), st.integers(10, 16), st.integers(3, 5),
       st.integers(2, 5), st.integers(1, 2))
def test_any_replayed_tree_leaves_the_verdict_sound(seed_a, seed_b, N, M, K, n_t):
    """Another problem's tree forced onto this one (every split below the root taken unexamined): a fresh verdict."""
    cases = [_random_case(seed, N, M, K, min(n_t, M)) for seed in (seed_a, seed_b)]
    pbs = [_problem(model, np.zeros(M), tau, targets, device) for model, tau, targets, device in cases]
    if any(pb is None or not all(0.0 < al < 1.0 for al in pb.fixed.values()) for pb in pbs):
        return  # no search needed, or targets the torque search leaves to the pattern search
    da, db = (feasibility.decide(*_args(pb), max_boxes=3000) for pb in pbs)
    if da.tree is None or db.tree is None or da.tree.W.shape != db.tree.W.shape:
        return  # decided at the root, or boxes of another dimension
    # Passed as a proof of this problem's (sizes, coordinates, root box, task), with no bounds
    # (every split below the root is taken).
    t = db.tree
    forced = dataclasses.replace(da.tree, W=t.W, lo=t.lo, hi=t.hi, tau=t.tau, alpha=t.alpha, sizes=t.sizes,
                                 proof=True, bounds={}, size=1, fresh=1)
    dr = feasibility.decide(*_args(pbs[1]), max_boxes=3000, replay=forced)
    if "undecided" in (db.verdict, dr.verdict):
        event("undecided")
        return
    assert dr.verdict == db.verdict, (db, dr)
    event(f"{dr.verdict}, {'some' if dr.replayed else 'no'} splits replayed")
    if dr.verdict == "feasible":  # the pattern is a plan: its node QP is feasible
        states = dr.pattern.copy()
        states[list(pbs[1].fixed)] = engine.FREE
        assert engine.solve_node(pbs[1], states, {"nodes": 0, "pruned_infeasible": 0}) is not None


def test_a_batch_replays_the_last_frames_splits():
    """pmfc.plan over frames: each proof after the first replays the last one's tree; the verdicts are single calls'."""
    model, tau, targets, device = _random_case(2, 14, 4, 5, 2)
    Tau = np.array([(1.0 + 0.002 * t) * tau for t in range(5)])
    Q = np.zeros((5, 4))
    plans = pmfc.plan(model, Q, Tau, targets, device=device)
    assert [p.status for p in plans] == ["infeasible"] * 5
    assert [p.status for p in plans] == [pmfc.plan(model, Q[t], Tau[t], targets, device=device).status
                                         for t in range(5)]
    assert all(p.certificate["proof"] == "torque boxes" for p in plans)
    assert "torque_replayed" not in plans[0].certificate
    assert all(p.certificate["torque_replayed"] > 0 for p in plans[1:])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(6, 12), st.integers(2, 4), st.integers(2, 5), st.integers(1, 3))
def test_verdict_agrees_with_the_exhaustive_pattern_search(seed, N, M, K, n_t):
    """decide() against pmfc.plan(exact=True)'s exhaustive branch and bound over patterns."""
    model, tau, targets, device = _random_case(seed, N, M, K, min(n_t, M))
    q = np.zeros(M)
    pb = _problem(model, q, tau, targets, device)
    if pb is None or not all(0.0 < al < 1.0 for al in pb.fixed.values()):
        return  # no search needed, or targets the torque search leaves to the pattern search
    d = feasibility.decide(*_args(pb))
    exact = pmfc.plan(model, q, tau, targets, device=device, exact=True)
    # "undecided" hands over to the pattern search: rare (none in the 40 derandomised
    # examples; a randomised run met a case whose balance hugs m's domain, undecided at
    # 20,000 boxes before and after the changes of 2026-12-13), and pmfc.plan decides it.
    if d.verdict == "undecided":
        event("undecided")
        assert pmfc.plan(model, q, tau, targets, device=device).status == exact.status
        return
    assert (d.verdict == "feasible") == exact.feasible, (d, exact.status)
    if d.verdict == "feasible":  # the pattern is a plan: its node QP is feasible
        states = d.pattern.copy()
        states[list(pb.fixed)] = engine.FREE
        stats = {"nodes": 0, "pruned_infeasible": 0}
        assert engine.solve_node(pb, states, stats) is not None


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(6, 12), st.integers(2, 4), st.integers(2, 5), st.integers(0, 2),
       st.sampled_from(["zero", "saturated"]))
def test_zero_and_saturated_targets_agree_with_the_exhaustive_search(seed, N, M, K, n_free, held):
    """A target switched off (ratio 0) or at full activation, beside free ones: held by its row a_j = alpha_j."""
    model, tau, targets, device = _random_case(seed, N, M, K, n_free + 1)
    if len(targets) < n_free + 1:
        return  # fewer loaded muscles than targets
    name = next(iter(targets))
    targets[name] = 0.0 if held == "zero" else pmfc.Activation(1.0)
    q = np.zeros(M)
    pb = _problem(model, q, tau, targets, device)
    if pb is None:
        return  # inconsistent free targets: no search
    d = feasibility.decide(*_args(pb))
    try:
        exact = pmfc.plan(model, q, tau, targets, device=device, exact=True)
    except pmfc.errors.CertificationError:
        # The reference itself fails on some degenerate cases (a node QP none of DAQP, HiGHS
        # and Clarabel solves; seen with a zero target on 6 muscles): no verdict to compare with.
        event("exhaustive search failed numerically")
        return
    # "undecided" (rare: test_zero_and_saturated_targets_are_mostly_decided) hands over to the pattern search
    assert d.verdict == "undecided" or (d.verdict == "feasible") == exact.feasible, (d, exact.status)
    if d.verdict == "feasible":  # the pattern, with the targets' states, is a plan
        states = d.pattern.copy()
        states[list(pb.fixed)] = [engine.target_state(al) for al in pb.fixed.values()]
        stats = {"nodes": 0, "pruned_infeasible": 0}
        assert engine.solve_node(pb, states, stats) is not None
    fast = pmfc.plan(model, q, tau, targets, device=device)
    assert fast.status == exact.status and (not fast.feasible or fast.verify().ok)


def test_zero_and_saturated_targets_are_mostly_decided():
    """60 random cases as above: the torque search decides nearly all of them (measured: all 59 with targets)."""
    rng = np.random.default_rng(1)
    verdicts = []
    for i in range(60):
        seed, N, M, K, n_free = (int(rng.integers(2**32)), int(rng.integers(6, 13)), int(rng.integers(2, 5)),
                                 int(rng.integers(2, 6)), int(rng.integers(0, 3)))
        model, tau, targets, device = _random_case(seed, N, M, K, n_free + 1)
        if len(targets) < n_free + 1:
            continue
        targets[next(iter(targets))] = 0.0 if i % 2 == 0 else pmfc.Activation(1.0)
        pb = _problem(model, np.zeros(M), tau, targets, device)
        if pb is None:
            continue
        d = feasibility.decide(*_args(pb), max_boxes=2000)
        exact = pmfc.plan(model, np.zeros(M), tau, targets, device=device, exact=True)
        assert d.verdict == "undecided" or (d.verdict == "feasible") == exact.feasible, (i, d, exact.status)
        verdicts.append(d.verdict)
    assert len(verdicts) >= 50 and verdicts.count("undecided") <= 2, verdicts
    assert 0 < verdicts.count("feasible") < verdicts.count("infeasible")  # both kinds were decided


def _bench_problem():
    """The model, device, 200 task torques and the generator of tests/benchmarks/bench_plan.py."""
    rng = np.random.default_rng(0)
    M, N, K = 7, 50, 8
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.6)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    device = pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, 60.0)
    taus = [(rng.uniform(0, 0.3, N) ** 2 * model.fmax) @ A.T for _ in range(200)]
    return model, device, taus, rng


def test_a_plan_that_the_pattern_search_could_not_decide():
    """A 50 x 7 case of the benchmark: 99,000 pattern nodes (131 s) before; now a box proof."""
    model, device, taus, rng = _bench_problem()
    M = 7
    jobs = []
    for t in taus[:12]:
        f0 = pmfc.estimate(model, np.zeros(M), t).forces
        chosen = rng.choice(np.flatnonzero(f0 > 1e-3 * model.fmax), 3, replace=False)
        jobs.append((t, {model.muscles[j]: float(rng.uniform(0.5, 1.5)) for j in chosen}))
    tau, targets = jobs[11]  # instance 11 of tests/benchmarks/bench_plan.py
    p = pmfc.plan(model, np.zeros(M), tau, targets, device=device, max_nodes=5000)
    assert p.status == "infeasible"
    assert p.certificate["proof"] == "torque boxes"
    assert p.certificate["torque_boxes"] < 5000
    assert any("device force limits" in r for r in p.reasons)


def test_decide_without_free_multipliers():
    """As many independent targets as joints: s is a point, one LP decides."""
    model, tau, _, device = _random_case(5, N=8, M=2, K=3)
    f0 = pmfc.estimate(model, np.zeros(2), tau).forces
    on = np.flatnonzero(f0 > 1e-3 * model.fmax)[:2]
    for ratio in (1.0, 1.02, 3.0):
        targets = {model.muscles[j]: ratio for j in on}
        pb = _problem(model, np.zeros(2), tau, targets, device)
        if pb is None or not all(0.0 < al < 1.0 for al in pb.fixed.values()):
            continue
        assert pb.Z.shape[1] == 0
        d = feasibility.decide(*_args(pb))
        exact = pmfc.plan(model, np.zeros(2), tau, targets, device=device, exact=True)
        assert (d.verdict == "feasible") == exact.feasible
        if ratio == 1.0:  # the nominal state itself, with zero assist
            assert d.verdict == "feasible"


@pytest.mark.parametrize("seed", [1, 2])
def test_plans_through_the_torque_search_verify(seed):
    """Plans whose first guesses failed and the torque search found are certified like any other."""
    model, tau, targets, device = _random_case(seed, N=20, M=5, K=6, n_t=3)
    p = pmfc.plan(model, np.zeros(5), tau, targets, device=device)
    exact = pmfc.plan(model, np.zeros(5), tau, targets, device=device, exact=True)
    assert p.status == exact.status
    if p.feasible:
        assert p.verify().ok


def test_a_joint_the_device_does_not_act_on():
    """Regression (found by a review's survey): with no actuator on a joint, that joint's balance
    row is constant in t; its rounding-level entries, scaled to unit size, made a feasible
    one-pattern box look infeasible."""
    rng = np.random.default_rng(368225056)
    N, M, K = 13, 4, 1
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.7)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    E = rng.normal(0.0, 0.04, (M, K))
    E[rng.integers(M)] = 0.0
    device = pmfc.LinearDevice(E, np.zeros(K), np.full(K, 60.0))
    tau = (rng.uniform(0, 0.3, N) ** 2 * model.fmax) @ A.T
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    chosen = rng.choice(np.flatnonzero(f0 > 1e-3 * model.fmax), 1, replace=False)
    targets = {model.muscles[j]: float(rng.uniform(0.3, 1.7)) for j in chosen}
    exact = pmfc.plan(model, np.zeros(M), tau, targets, device=device, exact=True)
    assert exact.feasible
    pb = _problem(model, np.zeros(M), tau, targets, device)
    assert feasibility.decide(*_args(pb)).verdict == "feasible"
    assert pmfc.plan(model, np.zeros(M), tau, targets, device=device).feasible


def _planted(seed, N, J, K, nt, thin=0.0, opts=()):
    """decide()'s data with a plan built in: a = clip(B^T nu / 2c), targets at a, tau = B a + E p."""
    rng = np.random.default_rng(seed)
    B = rng.normal(0, 20, (J, N)) * (rng.uniform(size=(J, N)) < 0.7)
    if "dup" in opts:
        i, j = rng.choice(N, 2, replace=False)
        B[:, j] = B[:, i]
    if thin:
        B[rng.integers(J)] *= thin
    c = np.ones(N)
    E = rng.normal(0, 1, (J, K))
    if "Ethin" in opts and thin:
        E[:] = 0
        E[np.argmin(np.abs(B).sum(axis=1))] = rng.normal(0, 1, K)
    p_lo, p_hi = np.where(rng.uniform(size=K) < 0.5, -1.0, 0.0), np.ones(K)
    for _ in range(50):
        a = np.clip(B.T @ rng.normal(0, 0.05, J) / (2 * c), 0, 1)
        free = np.flatnonzero((a > 0.05) & (a < 0.95))
        if len(free) >= nt:
            break
    idx = rng.choice(free, nt, replace=False)
    alpha = a[idx]
    HT = (B[:, idx] / (2 * c[idx])).T
    nu_p = np.linalg.lstsq(HT, alpha, rcond=None)[0]
    _, sv, Vt = np.linalg.svd(HT)
    Z = Vt[int(np.sum(sv > 1e-12 * sv[0])):].T
    p = rng.uniform(p_lo, p_hi)
    if "pbound" in opts:
        p = np.where(rng.uniform(size=K) < 0.5, p_lo, p_hi)
    return B, c, nu_p, Z, E, p_lo, p_hi, B @ a + E @ p, idx, alpha


@pytest.mark.parametrize("case", [
    # Found by a review's survey of planted plans: each came back "infeasible" before.
    (1547859845, 5, 4, 5, 3, 2.1645420825625784e-05, ("Ethin",)),  # a one-pattern box LP through inv(K_F)
    (1002714348, 4, 5, 3, 1, 0.0, ("pbound",)),  # bounding-box LPs: HiGHS's presolve said infeasible
    (1214838743, 4, 5, 3, 1, 0.0, ("Ethin",)),
    (752360840, 7, 5, 3, 3, 0.0, ("dup",)),
    (1025508202, 5, 4, 2, 1, 8.113494780932458e-06, ("dup",)),
])
def test_planted_plans_are_never_called_infeasible(case):
    assert feasibility.decide(*_planted(*case), max_boxes=3000).verdict != "infeasible"


def test_random_planted_plans_are_never_called_infeasible():
    rng = np.random.default_rng(7)
    verdicts = []
    for _ in range(40):
        N, J = int(rng.integers(4, 12)), int(rng.integers(2, 6))
        args = _planted(int(rng.integers(2**31)), N, J, int(rng.integers(1, 6)), int(rng.integers(1, min(3, J) + 1)))
        verdicts.append(feasibility.decide(*args, max_boxes=2000).verdict)
    assert "infeasible" not in verdicts
    assert verdicts.count("feasible") >= 30, verdicts  # found, not only "undecided"


def _bench_trajectory_frame(frame, T=300):
    """Frame ``frame`` of the bounded-device trajectory of tests/benchmarks/bench_plan.py."""
    model, device, taus, _ = _bench_problem()
    M = 7
    s = np.linspace(0.0, 1.0, T)[:, None]
    Tau = (1 - s) * taus[0] + s * taus[1]
    f0 = pmfc.estimate(model, np.zeros((T, M)), Tau).forces
    active = np.flatnonzero(np.all(f0 > 1e-3 * model.fmax, axis=0))
    targets = {model.muscles[j]: r for j, r in zip(active[:3], (0.9, 1.1, 0.95), strict=True)}
    return model, Tau[frame], targets, device


@pytest.mark.parametrize("frame", [196, 197])
def test_exact_boxes_are_pruned_on_their_pattern_lp(frame):
    """Frames where the verdict is barely infeasible: most boxes hold one pattern, whose LP decides them.

    Before exact boxes were pruned on that LP, both frames stayed undecided at 5,000 and
    20,000 boxes and the pattern search reached 50,000 nodes (238 s); measured after:
    1,021 and 1,051 boxes, about 1 s each.
    """
    model, tau, targets, device = _bench_trajectory_frame(frame)
    pb = _problem(model, np.zeros(7), tau, targets, device)
    d = feasibility.decide(*_args(pb), max_boxes=5000)
    assert d.verdict == "infeasible", d
    p = pmfc.plan(model, np.zeros(7), tau, targets, device=device)
    assert p.status == "infeasible" and p.certificate["proof"] == "torque boxes"


def test_an_exact_box_is_pruned_only_inside_its_region():
    """The margin test: a vertex on the region's boundary (or a law off the minimisers) keeps the box."""
    model, tau, targets, device = _random_case(3)
    pb = _problem(model, np.zeros(4), tau, targets, device)
    S = feasibility.TorqueSearch(*_args(pb))
    lo, hi = S.root_box()
    mid = 0.5 * (lo + hi)
    V = S.points(np.array(list(itertools.product(*zip(mid - 1e-6, mid + 1e-6, strict=True)))))
    minimisers = np.array([S.m(v)[1] for v in V])
    law = S.affine(feasibility.activation_pattern(minimisers[0]))
    assert law is not None and S.covers(law, V)
    assert S.inside(law, V, minimisers)
    assert not S.inside(law, V, minimisers + 1e-8)  # the law must be the minimisers' own
    h = V @ law["Hs"].T + law["h0"]
    k = int(np.flatnonzero(law["free"])[0])
    shifted = dict(law, h0=law["h0"] - (h[:, k].min() - 0.5e-7) * (np.arange(S.N) == k))
    assert not S.inside(shifted, V, np.where(shifted["free"], V @ law["Hs"].T + shifted["h0"], minimisers))


def test_pattern_search_splits_nodes_no_solver_decides(monkeypatch):
    """A node QP no solver decides is split on an open muscle, not an error; the verdicts stand.

    Every other node with open muscles fails; the torque search is left out.
    """
    solve = engine.solve_node
    split = 0
    for seed in range(12):
        model, tau, targets, device = _random_case(seed, N=8, M=3, K=3, n_t=2)
        q = np.zeros(3)
        want = pmfc.plan(model, q, tau, targets, device=device, exact=True).status
        calls = itertools.count()

        def flaky(pb, states, stats, confirm=True, calls=calls):
            if np.any(states == engine.OPEN) and next(calls) % 2 == 0:
                raise engine.NodeFailure("no solver decides this node (test)")
            return solve(pb, states, stats, confirm=confirm)

        with monkeypatch.context() as mp:
            mp.setattr(engine, "solve_node", flaky)
            mp.setattr(feasibility, "decide", lambda *a, **k: feasibility.Decision("undecided", None, 0, 0))
            p = pmfc.plan(model, q, tau, targets, device=device)
        assert p.status == want, seed
        if p.feasible:
            assert p.verify().ok
        split += p.certificate.get("unsolved_nodes", 0) > 0
    assert split >= 5  # measured: 7 of the 12 cases reach the pattern search


def test_daqp_point_is_a_guess_that_agrees_with_highs(monkeypatch):
    """The torque search's quick pattern test (a pattern at a bound's point: its "no"
    prunes nothing) asks DAQP for the least-norm point first: its "yes" is a point that
    meets every row to 1e-9 (rows contradicting each other by about 1e-9 can pass, which
    is why ``balances`` has HiGHS confirm a "yes"); on random LPs, feasible by a planted
    point or infeasible by a contradictory pair of rows, the answers are HiGHS's.
    Rows of rounding-level entries (such as a free target's rows ``0 <= h_j <= 1``, which
    ``balances`` now leaves out) are constants it checks itself: an unmet one makes the
    answer "no", as it does for HiGHS."""
    rng = np.random.default_rng(5)
    seen = {True: 0, False: 0}
    verdict = lp.lp_verdict

    def no_lp(*args, **kwargs):
        raise AssertionError("point_exists asked HiGHS")

    monkeypatch.setattr(lp, "lp_verdict", no_lp)
    for _ in range(300):
        n, me, mi = int(rng.integers(3, 12)), int(rng.integers(1, 5)), int(rng.integers(4, 40))
        A, G = rng.normal(size=(me, n)), rng.normal(size=(mi, n)) * rng.uniform(0.01, 100.0, (mi, 1))
        x0 = rng.normal(size=n) * rng.uniform(0.1, 10.0)
        lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
        k = rng.integers(0, n, 2)
        lb[k], ub[k] = x0[k] - 1.0, x0[k] + 1.0
        h = G @ x0 + rng.uniform(0.0, 1.0, mi)
        if rng.uniform() < 0.5:  # infeasible: a row and its negation with no room between
            G = np.vstack([G, G[:1], -G[:1]])
            h = np.concatenate([h, [G[0] @ x0 - 1.0, -(G[0] @ x0) - 1.0]])
        b = A @ x0
        if rng.uniform() < 0.4:  # constant rows: 1e-17 x <= 0.5 holds, 1e-17 x <= -0.5 does not
            flat = 1e-17 * rng.normal(size=(2, n))
            G = np.vstack([G, flat[:1]])
            h = np.concatenate([h, [0.5 if rng.uniform() < 0.8 else -0.5]])
            A, b = np.vstack([A, flat[1:]]), np.concatenate([b, [0.0]])
        quick = lp.point_exists(A, b, lb, ub, G, h)
        exact = verdict(A, b, lb, ub, G, h)
        assert exact is not None
        assert quick == exact
        seen[quick] += 1
    assert min(seen.values()) >= 100
