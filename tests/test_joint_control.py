"""Ali & Tokhi's controllers (issue 25): the fuzzy PD's rule table and surface (against
scikit-fuzzy), the independent-joint PID, the joint activation logic, the simulation of
the exoskeleton under them and the paper's experiment."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import pmfc
import pmfc.experiments as ex
from pmfc.control import (
    ALI_TOKHI_PID,
    ALI_TOKHI_RULES,
    FUZZY_LABELS,
    FUZZY_SIGMA,
    FuzzyPD,
    JointPID,
    activated_reference,
    joint_activation,
)
from pmfc.errors import PmfcTypeError, PmfcValueError, RangeOfMotionError
from pmfc.simulation import simulate_joints


# -- the rule table ------------------------------------------------------------------------
def test_rule_table_is_the_closed_form():
    i, j = np.meshgrid(np.arange(-2, 3), np.arange(-2, 3), indexing="ij")
    assert np.array_equal(ALI_TOKHI_RULES, np.clip(-(i + j), -2, 2))
    assert not ALI_TOKHI_RULES.flags.writeable


def test_rule_table_is_verbatim_the_papers_table_ii(shared_seeds):
    paper = next(shared_seeds.glob("002_*.txt")).read_text(encoding="utf-8")
    block = paper[paper.index("TABLE II"):]
    rows = {}
    for line in block.splitlines()[1:]:
        parts = line.split()
        if parts and parts[0] in FUZZY_LABELS and len(parts) == 6:
            rows[parts[0]] = parts[1:]
        if len(rows) == 5:
            break
    assert list(rows) == list(FUZZY_LABELS)
    table = np.array([[FUZZY_LABELS.index(x) - 2 for x in rows[k]] for k in FUZZY_LABELS])
    assert np.array_equal(table, ALI_TOKHI_RULES)


def test_pid_gains_are_table_iii_per_degree(shared_seeds):
    paper = next(shared_seeds.glob("002_*.txt")).read_text(encoding="utf-8")
    gains = {}
    for key in ("K_P", "K_I", "K_D"):
        m = re.search(r"\$" + key + r"\$\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", paper)
        gains[key] = np.array([float(x) for x in m.groups()])
    k = 180 / math.pi
    assert np.allclose(ALI_TOKHI_PID.kp, gains["K_P"] * k, rtol=1e-15)
    assert np.allclose(ALI_TOKHI_PID.ki, gains["K_I"] * k, rtol=1e-15)
    assert np.allclose(ALI_TOKHI_PID.kd, gains["K_D"] * k, rtol=1e-15)


# -- the fuzzy surface -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def unit() -> FuzzyPD:
    return FuzzyPD([1.0], [1.0], [1.0])


def test_sets_cross_at_one_half(unit):
    mu = unit.membership(np.array([-0.75, -0.25, 0.25, 0.75]))
    for k in range(4):
        assert mu[k, k] == pytest.approx(0.5, abs=1e-15) and mu[k, k + 1] == pytest.approx(0.5, abs=1e-15)
    assert FUZZY_SIGMA == pytest.approx(0.25 / math.sqrt(2 * math.log(2)))


def test_surface_is_odd_zero_at_the_origin_and_decreasing(unit):
    x = np.linspace(-1, 1, 201)
    S = unit.surface(x[:, None], x[None, :])
    assert unit.surface(0.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    assert np.abs(S + S[::-1, ::-1]).max() < 1e-14  # odd: s(-x, -y) = -s(x, y)
    assert np.abs(S - S.T).max() < 1e-14  # the table is symmetric in e and ė
    for axis in (unit.surface(x, 0.0), unit.surface(0.0, x)):
        assert np.all(np.diff(axis) < 0)  # strictly decreasing along each axis
    # Max-min inference with centroid defuzzification is not monotone everywhere: the
    # largest rise on this grid is 0.0055, 0.33 % of the surface's range [-0.83, 0.83].
    rise = max(np.diff(S, axis=0).max(), np.diff(S, axis=1).max())
    assert 0 < rise < 0.004 * (S.max() - S.min())
    assert S.max() == pytest.approx(0.8306, abs=1e-3) and S[-1, -1] == S.min()


@pytest.mark.filterwarnings("ignore:Passing more than 2 positional arguments:DeprecationWarning")
def test_surface_equals_scikit_fuzzy_on_its_grid():
    fuzz = pytest.importorskip("skfuzzy", reason="scikit-fuzzy is in the test extra")
    from skfuzzy import control as ctrl

    U = np.linspace(-1, 1, 201)
    e, de = ctrl.Antecedent(U, "e"), ctrl.Antecedent(U, "de")
    u = ctrl.Consequent(U, "u", defuzzify_method="centroid")
    for var in (e, de, u):
        for k, lab in enumerate(FUZZY_LABELS):
            var[lab] = fuzz.gaussmf(var.universe, -1 + 0.5 * k, FUZZY_SIGMA)
    rules = [ctrl.Rule(e[FUZZY_LABELS[a]] & de[FUZZY_LABELS[b]], u[FUZZY_LABELS[ALI_TOKHI_RULES[a, b] + 2]])
             for a in range(5) for b in range(5)]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
    pts = U[np.random.default_rng(0).integers(0, 201, (60, 2))]
    want = []
    for x, y in pts:
        sim.input["e"], sim.input["de"] = x, y
        sim.compute()
        want.append(sim.output["u"])
    got = FuzzyPD([1.0], [1.0], [1.0]).surface(pts[:, 0], pts[:, 1])
    assert np.abs(got - np.array(want)).max() < 1e-12


def test_fuzzy_torque_pushes_towards_the_reference():
    f = FuzzyPD([100.0, 100.0], [10.0, 10.0], [20.0, 5.0])
    tau = f.torque([0.002, -0.002], [0.0, 0.0])  # e = q_ref - q: the joint lags, then leads
    assert tau[0] > 0 > tau[1]
    assert abs(f.torque([1.0, 0.0], [0.0, 0.0])[0]) == pytest.approx(20 * 0.6579, rel=1e-3)  # saturated input
    assert f.torque(np.zeros((7, 2)), np.zeros((7, 2))).shape == (7, 2)


def test_pid_torque_formula():
    pid = JointPID([2.0, 3.0], [0.5, 0.0], [0.1, 0.2])
    assert np.allclose(pid.torque([1.0, -1.0], [2.0, 1.0], [4.0, 9.0]), [2 + 2.0 + 0.2, -3 + 0.2])
    assert np.allclose(pid.torque([1.0, 1.0], [0.0, 0.0]), [2.0, 3.0])


@pytest.mark.parametrize("make, what", [
    (lambda: JointPID([1.0, -1.0], [0.0, 0.0], [0.0, 0.0]), "non-negative"),
    (lambda: JointPID([1.0, 1.0], [0.0], [0.0, 0.0]), "2 entries"),
    (lambda: JointPID("a", 1.0, 1.0), "numbers"),
    (lambda: FuzzyPD([0.0], [1.0], [1.0]), "positive"),
    (lambda: FuzzyPD([1.0], [1.0], [1.0], rules=np.zeros((4, 5), int)), "5x5"),
    (lambda: FuzzyPD([1.0], [1.0], [1.0], rules=np.full((5, 5), 3)), "-2..2"),
    (lambda: FuzzyPD([1.0], [1.0], [1.0], sigma=0.0), "sigma"),
    (lambda: FuzzyPD([1.0], [1.0], [1.0], resolution=2), "resolution"),
])
def test_controller_errors_name_the_argument(make, what):
    with pytest.raises((PmfcValueError, PmfcTypeError), match=what):
        make()


@pytest.mark.parametrize("call, what", [
    (lambda: ALI_TOKHI_PID.torque(np.zeros(3), np.zeros(3)), "4 entries"),
    (lambda: ex.ALI_TOKHI_FUZZY.torque([np.nan, 0, 0, 0], np.zeros(4)), "NaN"),
    (lambda: ex.ALI_TOKHI_FUZZY.torque("abcd", np.zeros(4)), "numbers"),
    (lambda: ex.RaisedCosine("ab", 1.0), "amplitude"),
    (lambda: activated_reference(np.zeros((3, 2)), "ab"), "q0 must be numbers"),
    (lambda: joint_activation([0.1], [0.0], tol="a"), "tol"),
    (lambda: ex.alitokhi("pid", orthosis="alitokhi4"), "wearing_table_i"),
    (lambda: simulate_joints(ex.wearing_table_i(), lambda t: (np.zeros(4), np.full(4, np.nan), np.zeros(4)),
                             ALI_TOKHI_PID, duration=0.1), "NaN"),
    (lambda: simulate_joints(ex.wearing_table_i(), lambda t: None, ALI_TOKHI_PID, duration=0.1), "trajectory"),
])
def test_bad_controller_and_experiment_inputs_get_pmfc_errors(call, what):
    with pytest.raises((PmfcValueError, PmfcTypeError), match=what):
        call()


# -- joint activation ------------------------------------------------------------------------
def test_joint_activation_logic():
    assert joint_activation([0.0, 0.2, 0.1, -0.3, -0.1], [0.1, 0.1, 0.2, -0.2, -0.2]).tolist() == [0, 1, -1, 1, -1]
    assert joint_activation([0.2], [0.2]).tolist() == [1]  # holding away from neutral
    assert joint_activation([1e-4], [0.0], tol=1e-3).tolist() == [0]


def test_activated_reference_holds_where_not_moving():
    Qd = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.0, 0.3]])
    R, act = activated_reference(Qd, [0.05, -0.1])
    assert act.tolist() == [[0, 0], [1, 0], [1, 0], [0, 1]]
    assert np.allclose(R, [[0.05, -0.1], [0.1, -0.1], [0.2, -0.1], [0.2, 0.3]])


# -- the simulation --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plant():
    return ex.wearing_table_i()


def test_zero_gains_and_gravity_compensation_stay_still(plant):
    q0 = np.radians([30.0, 10.0, 20.0, 45.0])
    hold = lambda t: (q0, np.zeros(4), np.zeros(4))  # noqa: E731
    r = simulate_joints(plant, hold, JointPID(np.zeros(4), np.zeros(4), np.zeros(4)), duration=0.2, dt=0.01,
                        q0=q0, activation=False)
    assert np.abs(r.q - q0).max() < 1e-9
    assert np.allclose(r.torque, plant.gravity_torque(q0), atol=1e-9)


def test_without_gravity_compensation_the_arm_falls_as_newton_says(plant):
    q0 = np.radians([30.0, 10.0, 20.0, 45.0])
    hold = lambda t: (q0, np.zeros(4), np.zeros(4))  # noqa: E731
    zero = JointPID(np.zeros(4), np.zeros(4), np.zeros(4))
    r = simulate_joints(plant, hold, zero, duration=0.01, dt=0.001, q0=q0, gravity_compensation=False,
                        activation=False)
    qdd0 = np.linalg.solve(plant.mass_matrix(q0), -plant.gravity_torque(q0))
    t = r.t[1:4]
    assert np.allclose(r.q[1:4] - q0, 0.5 * qdd0 * t[:, None] ** 2, rtol=2e-3, atol=1e-12)


def test_torque_bounds_clip_and_are_flagged():
    import dataclasses

    o = ex.wearing_table_i()
    links = tuple(dataclasses.replace(ln, torque_lower=-1.0, torque_upper=1.0) for ln in o.params.links)
    weak = pmfc.Orthosis(dataclasses.replace(o.params, links=links))
    q0 = np.radians([30.0, 0.0, 0.0, 0.0])  # holding the abducted arm takes about 8 N·m
    hold = lambda t: (q0, np.zeros(4), np.zeros(4))  # noqa: E731
    r = simulate_joints(weak, hold, ex.ALI_TOKHI_FUZZY, duration=0.1, dt=0.01, q0=q0, activation=False)
    assert np.abs(r.torque).max() <= 1.0 + 1e-12
    assert r.saturated[:, 0].all() and r.torque[0, 0] == 1.0
    assert r.q[-1, 0] < q0[0] - 0.01  # the weak motor lets it sink
    free = simulate_joints(weak, hold, ex.ALI_TOKHI_FUZZY, duration=0.1, dt=0.01, q0=q0, activation=False,
                           limit_torque=False)
    assert not free.saturated.any() and np.abs(free.q[:, 0] - q0[0]).max() < 1e-3


def test_leaving_the_range_raises_with_the_time(plant):
    far = ex.RaisedCosine(np.radians([0, 0, 0, 200.0]), 2.0)
    with pytest.raises(RangeOfMotionError, match="elbow_flexion"):
        simulate_joints(plant, far, ALI_TOKHI_PID, duration=2.0, dt=0.01)


def test_simulate_joints_rejects_bad_inputs(plant):
    traj = ex.ALI_TOKHI_TRAJECTORY
    with pytest.raises(PmfcTypeError, match="Orthosis"):
        simulate_joints("alitokhi4", traj, ALI_TOKHI_PID, duration=1.0)
    with pytest.raises(PmfcValueError, match="4"):
        simulate_joints(plant, traj, JointPID([1.0], [1.0], [1.0]), duration=1.0)
    with pytest.raises(PmfcTypeError, match="JointPID or FuzzyPD"):
        simulate_joints(plant, traj, object(), duration=1.0)
    with pytest.raises(PmfcValueError, match="4 angles"):
        simulate_joints(plant, lambda t: (np.zeros(2), np.zeros(2), np.zeros(2)), ALI_TOKHI_PID, duration=0.1)


# -- the experiment -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    return ex.alitokhi("pid"), ex.alitokhi("fuzzy")


def test_fuzzy_tracks_better_than_pid_at_every_joint(runs):
    pid, fuzzy = runs
    for m_p, m_f in ((pid.metrics, fuzzy.metrics), (pid.steady, fuzzy.steady)):
        assert np.all(m_f.rmse < m_p.rmse)
        assert np.all(m_f.max_abs_error < m_p.max_abs_error)


def test_every_mat_is_inside_table_v(runs):
    exo = pmfc.load_orthosis("alitokhi4")
    for r in runs:
        tau = r.simulation.torque
        assert np.all(tau >= exo.torque_bounds[:, 0]) and np.all(tau <= exo.torque_bounds[:, 1])
        assert not r.simulation.saturated.any()


def test_only_the_active_joints_are_driven(runs):
    sim = runs[0].simulation
    assert np.all(sim.q_desired[:, [1, 2]] == 0.0)
    assert np.all(sim.activation[:, [1, 2]] == 0)
    assert np.all(sim.q_reference[:, [1, 2]] == 0.0)
    assert math.degrees(sim.q_desired[:, 0].max()) == pytest.approx(30.0, abs=1e-3)


def test_table_vi_prints_pmfc_beside_the_paper(runs):
    text = ex.table_vi(*runs)
    assert "paper (Table VI)" in text and "0.0814" in text and "4.122" in text
    assert text.count("\nJ1 ") == 2
    steady = ex.table_vi(*runs, steady=True, torque="controller")
    assert "after 0.1 s" in steady and "controller torque" in steady
    assert "J4" in runs[1].table()


def test_alitokhi_names_joints_and_controllers():
    with pytest.raises(PmfcValueError, match="J1..J4"):
        ex.alitokhi("pid", active=("J5",))
    with pytest.raises(PmfcValueError, match="'pid', 'fuzzy'"):
        ex.alitokhi("lqr")
    r = ex.alitokhi(JointPID.per_degree(1.0 * np.ones(4), np.zeros(4), 0.1 * np.ones(4)), active="elbow_flexion",
                    duration=0.5, dt=0.01)
    assert r.controller == "custom" and np.all(r.simulation.q_desired[:, 0] == 0.0)


def test_joint_tracking_plot(runs):
    pytest.importorskip("matplotlib")
    import pmfc.plot

    grid = pmfc.plot.joint_tracking(runs[1])
    assert grid.shape == (3, 4)
    assert "fuzzy" in grid[0, 0].figure.texts[0].get_text()
    with pytest.raises(PmfcTypeError, match="JointSimulationResult"):
        pmfc.plot.joint_tracking("x")


def test_the_coupled_simulation_takes_either_controller():
    from pmfc.control import PIDGains, SinusoidalExercise
    from pmfc.simulation import simulate

    worn = pmfc.load_orthosis("odemis2018").attach(pmfc.load_model("arm26"))
    exercise = SinusoidalExercise(center=np.radians([30, 60]), amplitude=np.radians([10, 20]), frequency=0.25)
    fuzzy = FuzzyPD([1 / math.radians(1)] * 2, [1 / math.radians(10)] * 2, [20.0, 10.0])
    pid = JointPID([400.0, 200.0], [200.0, 100.0], [40.0, 10.0])
    for c in (fuzzy, pid):
        r = simulate(worn, exercise, duration=2.0, controller=c)
        assert np.abs(r.error).max() < math.radians(1.0)
        # the controller's torque is its own output plus the orthosis' weight
        k = 50
        qo = r.q[k][list(worn.index)]
        want = c.torque(r.error[k], r.error_rate[k], r.error_integral[k]) + worn.orthosis.gravity_torque(qo)
        assert np.allclose(r.controller_torque[k], want, atol=1e-9)
    with pytest.raises(PmfcValueError, match="not both"):
        simulate(worn, exercise, duration=1.0, controller=pid, gains=PIDGains.critically_damped())
    with pytest.raises(PmfcValueError, match="4 joints"):
        simulate(worn, exercise, duration=1.0, controller=ALI_TOKHI_PID)


def test_check_takes_an_independent_joint_controller_on_the_planar_orthosis():
    arm26 = pmfc.load_model("arm26")
    q = np.radians([20.0, 90.0])
    worn = pmfc.load_orthosis("odemis2018").attach(arm26)
    p = pmfc.plan(arm26, q, arm26.joint_torques(q, hand_force=(0, -9.8, 0)), {"BIClong": 0.8}, device=worn)
    fuzzy = FuzzyPD([1 / math.radians(1)] * 2, [1 / math.radians(10)] * 2, [20.0, 10.0])
    c = pmfc.check(p, orthosis=worn, duration=0.5, controller=fuzzy)
    assert c.ok, c.summary()
    assert c.drift.max() < 1e-6
    with pytest.raises(PmfcValueError, match="not both"):
        pmfc.check(p, orthosis=worn, duration=0.5, controller=fuzzy, gains=pmfc.control.PIDGains.critically_damped())
    with pytest.raises(PmfcValueError, match="'pid', 'fuzzy'"):
        pmfc.check(p, orthosis=worn, controller="lqr")
