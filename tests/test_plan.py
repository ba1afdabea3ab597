"""pmfc.plan: closed-form facts, errors, devices, batches and the seed scenarios."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc
import pmfc.planning.planner as _planner
from pmfc.planning import engine
from pmfc.planning.task import TaskSetup
from pmfc.solvers import layout
from pmfc.solvers.highs import silence_banner
from pmfc.targets import TargetError
from pmfc.testing import assert_plan, assert_same_plans


def random_model(seed=0, M=3, N=8):
    rng = np.random.default_rng(seed)
    A = rng.normal(0.0, 0.03, (M, N))
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(2e-4, 1e-3, N))
    tau = (rng.uniform(0.05, 0.3, N) * model.fmax) @ A.T
    return model, tau


def test_rank_targets_any_ratio_feasible_with_ideal_device():
    model, tau = random_model(1)
    f0 = pmfc.estimate(model, np.zeros(3), tau).forces
    active = np.flatnonzero(f0 > 1e-6 * model.fmax)[:3]  # |T| = 3 = rank(A_T)
    rng = np.random.default_rng(2)
    for _ in range(10):
        gam = rng.uniform(0.05, 2.0, 3)
        gam = np.minimum(gam, 0.99 * model.fmax[active] / f0[active])  # strictly below fmax
        p = pmfc.plan(model, np.zeros(3), tau, {model.muscles[j]: g for j, g in zip(active, gam, strict=True)})
        assert_plan(p, status="feasible")
        np.testing.assert_allclose([t.achieved for t in p.targets], gam * f0[active], rtol=1e-9)


def test_more_targets_than_joints_consistency_decides():
    model, tau = random_model(3, M=2, N=8)
    est = pmfc.estimate(model, np.zeros(2), tau)
    free = np.flatnonzero((est.activations > 1e-6) & (est.activations < 1 - 1e-6))[:3]
    assert len(free) == 3
    # Consistent: the forces of another multiplier vector (a real response), 3 targets on 2 joints.
    eta = est.eta * np.array([0.8, 1.1])
    f = pmfc.response(model, np.zeros(2), eta)
    assert np.all(f[free] > 0)
    targets = {model.muscles[j]: pmfc.Force(float(f[j])) for j in free}
    ok = pmfc.plan(model, np.zeros(2), tau, targets)
    assert ok.feasible
    np.testing.assert_allclose(ok.forces, f, atol=1e-9 * model.fmax.max())  # the plan is that response
    # Inconsistent: move one target off the subspace.
    targets[model.muscles[free[0]]] = pmfc.Force(float(f[free[0]]) * 1.2)
    bad = pmfc.plan(model, np.zeros(2), tau, targets)
    assert bad.status == "infeasible" and not bad.feasible
    assert any("inconsistent" in r and "rank(A_T) = 2" in r for r in bad.reasons)


@pytest.mark.parametrize("gamma", [0.3, 0.5, 0.9, 1.2])
def test_uniform_ratio_scales_the_task(gamma):
    model, tau = random_model(4)
    f0 = pmfc.estimate(model, np.zeros(3), tau).forces
    assert np.all(f0 < 0.8 * model.fmax)
    active = np.flatnonzero(f0 > 0)
    p = pmfc.plan(model, np.zeros(3), tau, {model.muscles[j]: gamma for j in active})
    assert p.feasible
    np.testing.assert_allclose(p.tau_assist, (1 - gamma) * tau, atol=1e-9 * np.abs(tau).max())
    np.testing.assert_allclose(p.forces, gamma * f0, atol=1e-9 * model.fmax.max())


def test_zero_demand_and_nominal_targets_give_zero_assist():
    model, tau = random_model(5)
    p = pmfc.plan(model, np.zeros(3), np.zeros(3), {"m0": pmfc.Force(0.0)})
    assert p.feasible
    np.testing.assert_allclose(p.tau_assist, 0.0, atol=1e-12)
    f0 = pmfc.estimate(model, np.zeros(3), tau).forces
    j = int(np.argmax(f0))
    p = pmfc.plan(model, np.zeros(3), tau, {model.muscles[j]: 1.0})
    assert p.feasible
    np.testing.assert_allclose(p.tau_assist, 0.0, atol=1e-9 * np.abs(tau).max())
    np.testing.assert_allclose(p.forces, f0, atol=1e-9 * model.fmax.max())


def test_target_errors_are_clear():
    model, tau = random_model(6)
    f0 = pmfc.estimate(model, np.zeros(3), tau).forces
    idle = model.muscles[int(np.argmin(f0))]
    assert f0.min() == 0  # this model has an idle muscle
    with pytest.raises(TargetError, match=rf"{idle}.*no force.*pmfc.Force"):
        pmfc.plan(model, np.zeros(3), tau, {idle: 0.5})
    with pytest.raises(pmfc.UnknownMuscleError, match="did you mean 'm1'"):
        pmfc.plan(model, np.zeros(3), tau, {"m1x": 0.5})
    with pytest.raises(TargetError, match="must be a finite number >= 0"):
        pmfc.plan(model, np.zeros(3), tau, {"m1": -0.5})
    with pytest.raises(ValueError, match="nontarget must be one of"):
        pmfc.plan(model, np.zeros(3), tau, {"m1": 0.5}, nontarget="least")


def test_target_beyond_fmax_is_an_answer_with_a_reason():
    model, tau = random_model(7)
    j = int(np.argmax(pmfc.estimate(model, np.zeros(3), tau).forces))
    p = pmfc.plan(model, np.zeros(3), tau, {model.muscles[j]: pmfc.Force(2 * model.fmax[j])})
    assert p.status == "infeasible"
    assert any("beyond fmax" in r for r in p.reasons)


def test_relaxed_plan_is_nearest_and_says_how_far():
    model, tau = random_model(3, M=2, N=8)
    est = pmfc.estimate(model, np.zeros(2), tau)
    free = np.flatnonzero((est.activations > 1e-6) & (est.activations < 1 - 1e-6))[:3]
    targets = {model.muscles[j]: g for j, g in zip(free, [0.5, 1.5, 0.7], strict=True)}
    strict = pmfc.plan(model, np.zeros(2), tau, targets)
    loose = pmfc.plan(model, np.zeros(2), tau, targets, relax=True)
    assert strict.status == "infeasible" and loose.status == "relaxed"
    assert loose.verify().ok
    assert any("nearest plan gives" in r for r in loose.reasons)
    # the nearest plan is closer to the targets than doing nothing
    err = sum(((t.achieved - t.wanted) / t.wanted) ** 2 for t in loose.targets)
    none = sum(((t.nominal - t.wanted) / t.wanted) ** 2 for t in loose.targets)
    assert err < none


@pytest.mark.parametrize("device", [None, "linear"])
def test_weighted_nontarget_change(device):
    # One target on three joints leaves two free directions: the weights choose among the plans.
    model, tau = random_model(3, M=3, N=10)
    q = np.zeros(3)
    if device == "linear":
        device = pmfc.LinearDevice(np.random.default_rng(5).normal(0.0, 0.04, (3, 4)), -40.0, 40.0)
    f0 = pmfc.estimate(model, q, tau).forces
    t = model.muscles[int(np.argmax(f0))]
    plain = pmfc.plan(model, q, tau, {t: 0.6}, device=device)
    assert plain.feasible
    # all weights 1 is the default objective
    ones = pmfc.plan(model, q, tau, {t: 0.6}, device=device, nontarget={m: 1.0 for m in model.muscles})
    np.testing.assert_allclose(ones.forces, plain.forces, atol=1e-9 * model.fmax.max())
    # the non-target that changed most, weighted 50x, changes less; the objective reported is the weighted one
    change = np.nan_to_num(np.abs(plain.forces - f0) / model.fmax)
    change[model.muscle_index(t)] = 0.0
    k = int(np.argmax(change))
    assert change[k] > 0.05  # the premise: a non-target that had to move
    w = pmfc.plan(model, q, tau, {t: 0.6}, device=device, nontarget={model.muscles[k]: 50.0})
    assert w.feasible and w.verify().ok and w.certificate["pattern_qp_optimal"]
    assert abs(w.forces[k] - f0[k]) / model.fmax[k] < 0.5 * change[k]
    weights = np.ones(model.n_muscles)
    weights[k], weights[model.muscle_index(t)] = 50.0, 0.0
    assert w.nontarget_change == pytest.approx(np.sum(weights * ((w.forces - f0) / model.fmax) ** 2), rel=1e-9)
    # and it is no worse in its own measure than the unweighted plan (both optimal within their pattern)
    assert w.nontarget_change <= np.sum(weights * ((plain.forces - f0) / model.fmax) ** 2) + 1e-12


def test_weighted_nontarget_errors_name_the_muscle():
    model, tau = random_model(3, M=3, N=10)
    with pytest.raises(pmfc.errors.UnknownMuscleError, match="m10.*m1"):
        pmfc.plan(model, np.zeros(3), tau, {"m1": 0.5}, nontarget={"m10": 2.0})
    with pytest.raises(ValueError, match=r"nontarget\['m2'\] must be a finite weight >= 0, got -1"):
        pmfc.plan(model, np.zeros(3), tau, {"m1": 0.5}, nontarget={"m2": -1.0})
    with pytest.raises(ValueError, match=r"nontarget\['m2'\] must be a weight"):
        pmfc.plan(model, np.zeros(3), tau, {"m1": 0.5}, nontarget={"m2": "heavy"})


def test_bounded_device_limits_hold_and_are_reported():
    model, tau = random_model(8, M=2, N=6)
    f0 = pmfc.estimate(model, np.zeros(2), tau).forces
    j = int(np.argmax(f0))
    E = np.array([[0.04, -0.04], [0.02, 0.03]])
    dev = pmfc.LinearDevice(E, 0.0, 30.0)
    statuses = []
    for g in (1.0, 0.9, 0.6, 0.3, 0.0):  # 1.0: zero assist, inside the device's limits
        p = pmfc.plan(model, np.zeros(2), tau, {model.muscles[j]: g}, device=dev)
        statuses.append(p.status)
        assert np.all(p.device_forces >= -1e-9) and np.all(p.device_forces <= 30 + 1e-9)
        np.testing.assert_allclose(E @ p.device_forces, p.tau_assist, atol=1e-8)
        assert_plan(p)  # the re-solve check, the targets of a feasible plan and the device's limits
        if not p.feasible:
            assert p.reasons
    assert statuses[0] == "feasible" and "infeasible" in statuses


def test_unactuated_joint_gets_no_assist():
    model, tau = random_model(9)
    f0 = pmfc.estimate(model, np.zeros(3), tau).forces
    j = int(np.argmax(f0))
    p = pmfc.plan(model, np.zeros(3), tau, {model.muscles[j]: 0.8}, device=pmfc.IdealDevice(joints=["q0", "q1"]))
    assert p.feasible and p.verify().ok
    assert abs(p.tau_assist[2]) < 1e-9 * np.abs(tau).max()


def test_batch_is_one_plan_per_frame():
    model = pmfc.load_model("arm26")
    Q = np.radians([[0.0, 60.0], [0.0, 90.0], [10.0, 110.0]])
    tau = model.joint_torques(Q, hand_force=[0.0, -19.8, 0.0])
    plans = pmfc.plan(model, Q, tau, {"BIClong": 0.5})
    assert len(plans) == 3
    assert_plan(plans)
    assert_same_plans(plans, [pmfc.plan(model, Q[t], tau[t], {"BIClong": 0.5}) for t in range(3)],
                      atol=1e-9 * model.fmax.max() / model.fmax.min())


def test_seed_scenarios_on_arm26():
    """The seed posture: elbow 90°, 19.8 N dumbbell. arm26 has no brachioradialis or wrist
    muscles, so the scenarios use its elbow flexors and extensors."""
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    single = pmfc.plan(model, q, tau, {"BIClong": 0.5})
    assert_plan(single, status="feasible")
    assert single.targets[0].achieved == pytest.approx(0.5 * single.nominal.force("BIClong"), rel=1e-9)
    mixed = pmfc.plan(model, q, tau, {"BIClong": 0.5, "TRIlat": 1.3})  # assist one, resist the other
    assert_plan(mixed, status="feasible")
    three = pmfc.plan(model, q, tau, {"BIClong": 0.5, "TRIlat": 1.3, "TRImed": 0.7})
    assert three.status == "infeasible"  # three free targets, two joints, inconsistent
    assert any("inconsistent" in r for r in three.reasons)
    text = mixed.table()
    assert "TRIlat" in text and "x1.3" in text


def test_hand_force_as_a_decision_variable():
    """The wearer's force on a handle (Ueda et al. 2010's motor task) is chosen by the plan."""
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    no_device = pmfc.IdealDevice(joints=[])
    assert pmfc.plan(model, q, tau, {"BIClong": 0.9}, device=no_device).status == "infeasible"
    p = pmfc.plan(model, q, tau, {"BIClong": 0.9}, device=no_device, hand_force=20.0)
    assert p.feasible and p.verify().ok
    assert np.all(np.abs(p.hand_force) <= 20.0 + 1e-9)
    J = model.hand_jacobian(q)
    np.testing.assert_allclose(p.tau_task, tau + J.T @ p.hand_force, atol=1e-9)
    np.testing.assert_allclose(p.tau_assist, 0.0, atol=1e-12)
    box = pmfc.plan(model, q, tau, {"BIClong": 0.5}, hand_force=([-5, -5, 0], [5, 5, 0]))
    assert box.feasible and box.hand_force[2] == 0.0
    with pytest.raises(ValueError, match="lower <= upper"):
        pmfc.plan(model, q, tau, {"BIClong": 0.5}, hand_force=([1, 1, 1], [0, 0, 0]))
    arrays = pmfc.Model.from_arrays(np.array([[0.05, 0.01]]), pcsa=[1e-4, 1e-3])
    with pytest.raises(pmfc.NoDynamicsError):
        pmfc.plan(arrays, [0.0], [5.0], {"m0": 0.5}, hand_force=5.0)


def _fixed_hand(F):
    return (np.asarray(F, float), np.asarray(F, float))


def test_hand_force_within_a_norm_bound():
    """|F| <= r: sound (the plan's F is in the ball and fixing it gives the same verdict), and complete
    (just below the smallest radius that works, no sampled force in the ball works either)."""
    from pmfc.planning import HandForceBounds

    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    none = pmfc.IdealDevice(joints=[])
    target = {"BIClong": 0.7}

    def feasible(r):
        return pmfc.plan(model, q, tau, target, device=none, hand_force=HandForceBounds(norm=r)).feasible

    assert not feasible(2.0) and feasible(20.0)
    lo, hi = 2.0, 20.0
    for _ in range(14):  # bisection for the least radius that works
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    p = pmfc.plan(model, q, tau, target, device=none, hand_force=HandForceBounds(norm=hi))
    assert p.feasible and p.verify().ok
    assert np.linalg.norm(p.hand_force) <= hi * (1 + 1e-9)
    assert pmfc.plan(model, q, tau, target, device=none, hand_force=_fixed_hand(p.hand_force)).feasible
    np.testing.assert_allclose(p.tau_task, tau + model.hand_jacobian(q).T @ p.hand_force, atol=1e-9)
    assert "pattern_qp_kkt" in p.certificate and p.certificate["pattern_qp_kkt"]["primal"] < 1e-8
    # Completeness: forces strictly inside the ball of radius lo cannot make it.
    rng = np.random.default_rng(3)
    for _ in range(40):
        d = rng.normal(size=3)
        F = d / np.linalg.norm(d) * lo * rng.uniform(0.5, 1.0) ** (1 / 3)
        assert not pmfc.plan(model, q, tau, target, device=none, hand_force=_fixed_hand(F)).feasible
    # The ball is inside its bounding box: the box can only do more.
    assert pmfc.plan(model, q, tau, target, device=none, hand_force=lo).feasible
    infeasible = pmfc.plan(model, q, tau, target, device=none, hand_force=HandForceBounds(norm=lo))
    assert any(f"|F| <= {lo:.4g} N" in r for r in infeasible.reasons)
    # A norm and a box together: F_z held at 0.
    both = pmfc.plan(model, q, tau, target, device=none,
                     hand_force=HandForceBounds(norm=2 * hi, lower=[-50, -50, 0], upper=[50, 50, 0]))
    assert both.feasible and both.hand_force[2] == 0.0 and np.linalg.norm(both.hand_force) <= 2 * hi * (1 + 1e-9)
    # The re-solve check checks the hand force: its bound and the task it changed.
    import dataclasses

    assert not dataclasses.replace(p, hand_force=p.hand_force * 1.01 + 0.5).verify().ok
    with pytest.raises(ValueError, match="norm"):
        pmfc.plan(model, q, tau, target, hand_force=HandForceBounds())
    with pytest.raises(ValueError, match=">= 0"):
        pmfc.plan(model, q, tau, target, hand_force=HandForceBounds(norm=-1.0))


def test_rate_of_change_plot_renders(tmp_path):
    pytest.importorskip("matplotlib", reason="pmfc.plot needs matplotlib (extra 'plot')")
    import matplotlib

    matplotlib.use("Agg")
    from pmfc.plot import rate_of_change

    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    p = pmfc.plan(model, q, model.joint_torques(q, hand_force=[0.0, -19.8, 0.0]), {"BIClong": 0.5, "TRIlat": 1.3})
    out = tmp_path / "fig7.png"
    rate_of_change(p).figure.savefig(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000


def test_the_resolve_check_does_not_depend_on_its_start():
    """Plan.verify re-solves from the plan's multipliers: a wrong plan fails, any start passes a right one."""
    import dataclasses

    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    p = pmfc.plan(model, q, tau, {"BIClong": 0.5, "TRIlat": 1.3})
    assert p.verify().ok
    # forces off the wearer's optimum for tau_human: caught
    j = int(np.argmax(np.where(np.isin(model.muscles, ["BIClong", "TRIlat"]), 0.0, p.forces)))
    assert p.forces[j] > 10.0
    forces = p.forces.copy()
    forces[j] *= 1.01
    assert not dataclasses.replace(p, forces=forces).verify().ok
    # another start (zero, or far off) reaches the same certified answer
    for eta in (np.zeros_like(p.eta), -3.0 * p.eta, p.eta + 1e9):
        v = dataclasses.replace(p, eta=eta).verify()
        assert v.ok and v.forces_error <= 1e-9


def _bench_model(seed: int) -> tuple[np.random.Generator, pmfc.Model, pmfc.LinearDevice]:
    """The random 50-muscle x 7-joint model and 8-actuator device of bench_plan.problem(seed)."""
    rng = np.random.default_rng(seed)
    M, N, K = 7, 50, 8
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.6)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    return rng, model, pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, 60.0)


def _bench_jobs(rng: np.random.Generator, model: pmfc.Model, n: int) -> list[tuple[np.ndarray, dict[str, float]]]:
    """``n`` random tasks and 3 targets (ratios 0.5-1.5 of active muscles) on ``model``."""
    A, q, jobs = model.paths.A, np.zeros(model.n_coordinates), []
    for _ in range(n):
        tau = (rng.uniform(0, 0.3, model.n_muscles) ** 2 * model.fmax) @ A.T
        f0 = pmfc.estimate(model, q, tau).forces
        chosen = rng.choice(np.flatnonzero(f0 > 1e-3 * model.fmax), 3, replace=False)
        jobs.append((tau, {model.muscles[j]: float(rng.uniform(0.5, 1.5)) for j in chosen}))
    return jobs


def test_node_qp_layout_and_residuals_are_qpsolvers():
    """A node QP in DAQP's layout reads as the qpsolvers.Problem it stands for: no feasible
    answer of HiGHS to that problem beats DAQP's; DAQP's residuals (primal, dual, gap) are
    those qpsolvers' Solution computes from the same point and multipliers; layout.violation is
    each row's violation over its largest entry (at least 1)."""
    import qpsolvers
    import scipy.sparse as sp

    rng, model, device = _bench_model(0)
    q = np.zeros(model.n_coordinates)
    checked = highs = 0
    silence_banner()
    for tau, targets in _bench_jobs(rng, model, 16):
        nominal = pmfc.estimate(model, q, tau)
        setup = TaskSetup.build(model, q, tau, nominal, device, "min_change", None)
        idx = [model.muscle_index(m) for m in targets]
        fixed = {j: float(g * nominal.activations[j]) for j, g in zip(idx, targets.values(), strict=True)}
        pb = setup.problem(fixed, setup.weights(np.array(idx), "min_change"), setup.a0)
        plan = pmfc.plan(model, q, tau, targets, device=device)
        # the plan's own pattern (a feasible node), else the nominal one
        base = np.asarray(plan.states if plan.feasible else nominal.active_set).astype(np.int8)
        base[idx] = [engine.target_state(fixed[j]) for j in idx]
        for open_ in (0, 5):  # a full pattern, and five muscles open (a branch-and-bound node)
            states = base.copy()
            states[np.setdiff1d(np.arange(model.n_muscles), idx)[:open_]] = engine.OPEN
            problem = engine.node_qp(pb, states)[0]
            sol = layout.solve_daqp(problem)
            if sol is None or not sol.found:
                continue
            n, mi = problem.q.size, problem.mi
            # at DAQP's answer (residuals at rounding level), and at a point and multipliers
            # off it (residuals of order one)
            for x, lam, tol in ((sol.x, sol.lam, 1e-12), (sol.x + 0.1, sol.lam + 0.3, 0.0)):
                ref = qpsolvers.Solution(qpsolvers.Problem(*problem.unpack()))
                ref.found, ref.x = True, x
                ref.z_box, ref.z, ref.y = lam[:n], lam[n:n + mi], lam[n + mi:]
                res = layout.DaqpAnswer(problem, True, x, 0.0, lam).residuals()
                assert res["primal"] == pytest.approx(ref.primal_residual(), rel=1e-9, abs=tol)
                assert res["dual"] == pytest.approx(ref.dual_residual(), rel=1e-9, abs=tol)
                assert res["gap"] == pytest.approx(ref.duality_gap(), rel=1e-9, abs=tol)
                assert tol or min(res.values()) > 1e-3
            other = qpsolvers.solve_problem(qpsolvers.Problem(
                *(sp.csc_matrix(m) if isinstance(m, np.ndarray) and m.ndim == 2 else m for m in problem.unpack())),
                solver="highs", output_flag=False, time_limit=1.0)  # its QP solver can cycle
            P, qv = problem.P, problem.q
            if other.x is not None and layout.violation(problem, other.x) <= 1e-9:  # HiGHS: to 1e-5 at times
                value = 0.5 * sol.x @ P @ sol.x + qv @ sol.x
                assert value <= 0.5 * other.x @ P @ other.x + qv @ other.x + 1e-9 * abs(value)
                highs += 1
            # layout.violation, row by row, at a point off the constraints
            x = sol.x + rng.normal(0.0, 0.1, n)
            rows = [(problem.G, problem.h, False), (problem.A, problem.b, True)]
            worst = max(0.0, float(np.max(problem.lb - x)), float(np.max(x - problem.ub)))
            for M, v, eq in rows:
                if M is None:
                    continue
                for row, rhs in zip(M, v, strict=True):
                    r = row @ x - rhs
                    worst = max(worst, (abs(r) if eq else r) / max(1.0, float(np.abs(row).max())))
            assert layout.violation(problem, x) == pytest.approx(worst, rel=1e-12)
            checked += 1
    assert checked >= 10 and highs >= 3


def test_pattern_iteration_finds_the_targets_pattern_in_few_qps():
    """Where the nominal pattern cannot hit the targets, the pattern iteration's guess (one QP
    without the pattern's inequalities, then its multipliers' own pattern) finds a plan's
    pattern in a step or two, before the soft-target descent; the plan is certified as ever
    and its verdict is the exhaustive search's."""
    rng, model, device = _bench_model(0)
    q = np.zeros(model.n_coordinates)
    used = 0
    for tau, targets in _bench_jobs(rng, model, 12):
        p = pmfc.plan(model, q, tau, targets, device=device)
        if not p.feasible or p.certificate["first_pattern"] == "nominal":
            continue
        assert p.verify().ok
        used += p.certificate["first_pattern"] == "pattern iteration"
        assert p.certificate["relaxed_qps"] <= 3
    assert used >= 3


def test_soft_pattern_iteration_guesses_where_the_targets_pattern_iteration_cannot(monkeypatch):
    """Where the targets' own pattern iteration stops (its QP without the pattern's
    inequalities is infeasible: the device's bounds), the same iteration on the
    soft-target problem guesses; each guess, targets at their states, is tried as a plan.
    Its plans are certified, and without it (no steps) the later guesses and the
    torque-space search reach the same verdicts."""
    rng, model, device = _bench_model(0)
    q = np.zeros(model.n_coordinates)
    used = []
    for tau, targets in _bench_jobs(rng, model, 36):
        p = pmfc.plan(model, q, tau, targets, device=device)
        if p.feasible and p.certificate["first_pattern"] == "soft pattern iteration":
            assert p.verify().ok and p.certificate["pattern_qp_optimal"]
            assert 1 <= p.certificate["soft_qps"] <= _planner.SOFT_STEPS
            used.append((tau, targets))
    assert len(used) >= 2
    monkeypatch.setattr(_planner, "SOFT_STEPS", 0)
    for tau, targets in used:
        p = pmfc.plan(model, q, tau, targets, device=device)
        assert p.feasible and p.certificate["first_pattern"] != "soft pattern iteration"


def test_nearest_plan_confirms_a_nominal_qp_daqp_gives_up_on():
    """Regression: infeasible targets near zero weigh 1e7 in the soft-target problem, and
    DAQP gave up on its nominal QP (feasible: the nominal state with no assist). Taken as
    "no plan there", the nearest plan went to the pattern search over 50 muscles, which
    hit max_nodes=200000 after 190 s and raised. The soft-target search now confirms its
    nominal guess (LP, then HiGHS's QP)."""
    _, model, device = _bench_model(1)
    tau = np.array([-0.23696729619129853, -4.54115195965133, -11.124953409590734, 6.453636206636106,
                    -6.617220431939476, -6.67405115540286, -11.71217278252109])  # the seed's 97th task
    targets = {"m37": 0.9606541268387154, "m13": 1.3465932165919339, "m7": 1.2455212683740933}
    p = pmfc.plan(model, np.zeros(7), tau, targets, device=device, relax=True, max_nodes=2000)
    assert p.status == "relaxed" and p.certificate["proof"] == "torque boxes"
    assert p.certificate["fallbacks"] >= 1 and p.verify().ok


def test_targets_per_frame_equal_single_plans():
    """A sequence of target mappings gives each frame its own targets (a ramp over a
    motion; with one task, a batch of that task), each plan equal to its single call."""
    model = pmfc.load_model("arm26")
    device = pmfc.load_device("orthosis4")
    Q = np.radians(np.column_stack([np.zeros(5), np.linspace(60.0, 100.0, 5)]))
    Tau = model.joint_torques(Q, hand_force=[0.0, -19.8, 0.0])
    ramp = [{"BIClong": g, "TRIlat": 1.0} for g in np.linspace(1.0, 1.1, 5)]
    for dev in (None, device):
        plans = pmfc.plan(model, Q, Tau, ramp, device=dev)
        assert len(plans) == 5
        for t, p in enumerate(plans):
            one = pmfc.plan(model, Q[t], Tau[t], ramp[t], device=dev)
            assert p.status == one.status and p.verify().ok == one.verify().ok
            assert [x.wanted for x in p.targets] == pytest.approx([x.wanted for x in one.targets], rel=1e-12)
            if one.feasible:
                np.testing.assert_allclose(p.forces, one.forces, rtol=0, atol=1e-7 * model.fmax.max())
    # one task, three target sets: a batch of three
    plans = pmfc.plan(model, Q[2], Tau[2], [{"BIClong": 0.5}, {"BIClong": 0.8}, {"TRIlat": 1.2}])
    assert [round(p.targets[0].achieved / p.targets[0].nominal, 9) for p in plans] == [0.5, 0.8, 1.2]


@pytest.mark.parametrize("targets, match", [
    ([{"BIClong": 0.5}] * 3, "targets has 3 mappings"),
    ([{"BIClong": 0.5}, 0.5], r"targets\[1\] must be a mapping"),
    ([], "empty sequence"),
    ("BIClong", "targets must be a mapping"),
])
def test_targets_per_frame_errors(targets, match):
    model = pmfc.load_model("arm26")
    Q = np.radians([[0.0, 80.0], [0.0, 90.0]])
    with pytest.raises((ValueError, TypeError), match=match):
        pmfc.plan(model, Q, model.joint_torques(Q, hand_force=[0.0, -19.8, 0.0]), targets)


def test_targets_per_frame_errors_name_the_frame():
    model = pmfc.load_model("arm26")
    Q = np.radians([[0.0, 80.0], [0.0, 90.0]])
    with pytest.raises(pmfc.errors.UnknownMuscleError) as e:
        pmfc.plan(model, Q, model.joint_torques(Q, hand_force=[0.0, -19.8, 0.0]), [{"BIClong": 0.5}, {"BIClng": 1.0}])
    assert "frame 1 of 2" in "".join(getattr(e.value, "__notes__", []))


def test_a_plan_verifies_against_another_estimators_forces():
    """Plan.verify_against takes an outside estimate of the wearer's forces for tau_human (OpenSim's, say):
    pmfc's own estimate passes as verify() does, forces 1e-3 fmax off fail, and wrong shapes are errors."""
    model = pmfc.load_model("arm26")
    q = np.radians([10.0, 80.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    p = pmfc.plan(model, q, tau, {"BIClong": 0.7}, device=pmfc.load_device("orthosis4"), relax=True)
    est = pmfc.estimate(model, q, p.tau_human)
    outside, own = p.verify_against(est.forces, est.moment_arms), p.verify()
    assert outside.ok and own.ok
    assert outside.forces_error <= 1e-12 and outside.balance_error == own.balance_error
    off = np.asarray(est.forces) + 1e-3 * model.fmax
    bad = p.verify_against(off, est.moment_arms)
    assert not bad.ok and bad.forces_error == pytest.approx(1e-3, rel=1e-6)
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        p.verify_against(est.forces[:5], est.moment_arms)


def test_plans_are_read_only():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    p = pmfc.plan(model, q, tau, {"BIClong": 0.9}, device=pmfc.load_device("orthosis4"))
    for name in ("q", "tau_task", "tau_human", "tau_assist", "eta", "forces", "ratios", "device_forces", "states",
                 "pressures"):
        arr = getattr(p, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 99.0
    assert p.verify().ok


def test_plan_options_are_checked_and_named():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    for relax in (-1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="relax"):
            pmfc.plan(model, q, tau, {"BIClong": 0.5}, relax=relax)
    with pytest.raises(TypeError, match="relax"):
        pmfc.plan(model, q, tau, {"BIClong": 0.5}, relax="yes")
    for bad in ("x", 2.5, True):
        with pytest.raises(TypeError, match="max_nodes"):
            pmfc.plan(model, q, tau, {"BIClong": 0.5}, max_nodes=bad)
    with pytest.raises(ValueError, match="max_nodes"):
        pmfc.plan(model, q, tau, {"BIClong": 0.5}, max_nodes=0)
    with pytest.raises(TypeError, match="exact"):
        pmfc.plan(model, q, tau, {"BIClong": 0.5}, exact="yes")
    with pytest.raises(TypeError, match="device must be"):
        pmfc.plan(model, q, tau, {"BIClong": 0.5}, device=3)
    # A bundled device's name is the device.
    by_name = pmfc.plan(model, q, tau, {"BIClong": 0.9}, device="orthosis4")
    by_object = pmfc.plan(model, q, tau, {"BIClong": 0.9}, device=pmfc.load_device("orthosis4"))
    np.testing.assert_array_equal(by_name.device_forces, by_object.device_forces)
    with pytest.raises(pmfc.errors.UnknownNameError, match="orthosis4"):
        pmfc.plan(model, q, tau, {"BIClong": 0.9}, device="orthosis5")


def test_a_verdict_without_any_plan_has_no_device_forces_and_nothing_to_verify():
    """Where the pneumatic device cannot be used at all (an actuator's lower force bound above its rating),
    the verdict reports the nominal state with NaN device forces, and verify() says there is nothing to check."""
    model = pmfc.load_model("arm26")
    q = np.array([-0.9, 0.0])
    tau = model.joint_torques(q, hand_force=[0.0, 5.0, 0.0])
    p = pmfc.plan(model, q, tau, {"BIClong": pmfc.Force(20.0)}, device="orthosis4")
    assert p.status == "infeasible" and "device cannot be used" in p.reasons[0]
    assert np.all(np.isnan(p.device_forces)) and p.pressures is None
    assert not p.certificate.verifiable and "verification" not in p.certificate
    np.testing.assert_array_equal(p.tau_assist, 0.0)
    with pytest.raises(ValueError, match="no plan to verify"):
        p.verify()
