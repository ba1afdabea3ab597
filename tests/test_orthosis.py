"""The orthosis of Ödemiş & Baysal (2018): Pinocchio dynamics against the closed form,
ranges, the file format, the coupling with arm26, the PID computed-torque controller,
the modes and the metrics."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

import pmfc
from pmfc.bundled import list_orthoses, load_orthosis, orthosis_path
from pmfc.control import (
    ASSISTIVE_GAINS,
    RESISTIVE_GAINS,
    Mode,
    PIDGains,
    SinusoidalExercise,
    computed_torque,
    tracking_metrics,
)
from pmfc.errors import ModelFileError, RangeOfMotionError, UnknownNameError
from pmfc.io.orthosisfile import orthosis_from_dict, orthosis_to_dict, read_orthosis, write_orthosis
from pmfc.orthosis import Orthosis, lagrangian_dynamics, paper_coriolis_matrix
from pmfc.simulation import feedforward_muscle_forces, simulate


@pytest.fixture(scope="module")
def orthosis() -> Orthosis:
    return load_orthosis("odemis2018")


@pytest.fixture(scope="module")
def arm26():
    return pmfc.load_model("arm26")


@pytest.fixture(scope="module")
def system(orthosis, arm26):
    return orthosis.attach(arm26)


# The tests' exercise: shoulder 15° ± 10°, elbow 60° ± 30°, 0.25 Hz (one period in 4 s).
# arm26's muscles can make its shoulder torques in every mode (its shoulder flexors are
# weak: about 7.6 N·m), and it stays inside both models' ranges.
EXERCISE = SinusoidalExercise(
    center=np.radians([15.0, 60.0]), amplitude=np.radians([10.0, 30.0]), frequency=0.25, phase=[0.0, np.pi / 2]
)


def random_states(orthosis, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = orthosis.ranges[:, 0], orthosis.ranges[:, 1]
    return rng.uniform(lo, hi, size=(n, 2)), rng.uniform(-6.0, 6.0, size=(n, 2)), rng.uniform(-30, 30, size=(n, 2))


# -- data --------------------------------------------------------------------------------
def test_bundled_data_is_the_papers_tables(orthosis):
    assert "odemis2018" in list_orthoses()
    up, fore = orthosis.params.links
    assert (up.mass, up.inertia, up.com, up.length) == (1.72, 0.05, 0.13, 0.28)
    assert (fore.mass, fore.inertia, fore.com, fore.length) == (1.74, 0.04, 0.12, 0.27)
    np.testing.assert_allclose(np.degrees(orthosis.ranges), [[-66, 176], [-4, 142]], rtol=0, atol=1e-12)
    assert orthosis.coordinates == ("shoulder_flexion", "elbow_flexion")
    assert orthosis.bodies == ("orthosis_upper_arm", "orthosis_forearm")
    np.testing.assert_array_equal(orthosis.torque_limits, [40.0, 20.0])
    assert orthosis.total_mass == pytest.approx(3.46)
    # the bodies exist in the Pinocchio model under these names
    names = [f.name for f in orthosis.skeleton.model.frames]
    assert "orthosis_upper_arm" in names and "orthosis_forearm" in names


def test_unknown_orthosis_names_close_match():
    with pytest.raises(UnknownNameError, match="odemis2018"):
        load_orthosis("odemis")


# -- Pinocchio against the closed form ------------------------------------------------------
def test_pinocchio_matches_the_closed_form_at_random_states(orthosis):
    Q, V, _ = random_states(orthosis, 200, seed=1)
    closed = lagrangian_dynamics(orthosis, Q, V)
    dM = np.abs(orthosis.mass_matrix(Q) - closed.mass_matrix).max()
    dh = np.abs(orthosis.nonlinear_effects(Q, V) - (closed.coriolis + closed.gravity)).max()
    dG = np.abs(orthosis.gravity_torque(Q) - closed.gravity).max()
    assert dM <= 1e-10 and dh <= 1e-10 and dG <= 1e-10, (dM, dh, dG)
    # the comparison is not vacuous: the terms are of order one
    assert np.abs(closed.coriolis).max() > 1.0 and np.abs(closed.gravity).max() > 5.0


def test_closed_form_single_state_and_its_inputs(orthosis):
    q, qd = np.array([0.3, 1.1]), np.array([0.7, -1.2])
    M, Vqd, G = lagrangian_dynamics(orthosis.params, q, qd)
    assert M.shape == (2, 2) and Vqd.shape == (2,) and G.shape == (2,)
    m2, l1, c2 = 1.74, 0.28, 0.12
    # hand-evaluated entries
    assert M[1, 1] == pytest.approx(m2 * c2**2 + 0.04)
    h = m2 * l1 * c2 * math.sin(q[1])
    assert Vqd[1] == pytest.approx(h * qd[0] ** 2)
    assert G[1] == pytest.approx(9.80665 * m2 * c2 * math.sin(q[0] + q[1]))


def test_papers_coriolis_matrix_right_product_but_not_christoffel(orthosis):
    Q, V, _ = random_states(orthosis, 20, seed=2)
    for q, v in zip(Q, V, strict=True):
        Vp = paper_coriolis_matrix(orthosis, q, v)
        C = orthosis.coriolis_matrix(q, v)
        np.testing.assert_allclose(Vp @ v, C @ v, atol=1e-12)
        # dM/dt from the closed form: only q2 enters M
        h = 1.74 * 0.28 * 0.12 * math.sin(q[1])
        Mdot = np.array([[-2 * h * v[1], -h * v[1]], [-h * v[1], 0.0]])
        S = Mdot - 2 * C
        np.testing.assert_allclose(S, -S.T, atol=1e-12)  # Pinocchio's C: skew
        if abs(h * v[1]) > 1e-3:
            Sp = Mdot - 2 * Vp
            assert abs(Sp[0, 0]) > 1e-3  # the paper's V: not skew


def test_hangs_at_zero_and_flexion_is_forward(orthosis):
    np.testing.assert_array_equal(orthosis.gravity_torque([0.0, 0.0]), 0.0)
    P = orthosis.joint_positions([0.0, 0.0])
    np.testing.assert_allclose(P, [[0, 0, 0], [0, -0.28, 0], [0, -0.55, 0]], atol=1e-15)
    P = orthosis.joint_positions([0.4, 0.0])
    assert P[2, 0] > 0  # wrist forward
    P = orthosis.joint_positions([0.0, 1.0])
    assert P[2, 0] > 0 and P[2, 1] > -0.55  # forearm forward and up
    # flexing against gravity takes positive torque
    assert np.all(orthosis.gravity_torque([0.5, 0.5]) > 0)


def test_acceleration_is_the_inverse_of_inverse_dynamics(orthosis):
    Q, V, A = random_states(orthosis, 10, seed=3)
    for q, v, a in zip(Q, V, A, strict=True):
        tau = orthosis.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(orthosis.acceleration(q, v, tau), a, atol=1e-9)


# -- ranges --------------------------------------------------------------------------------
def test_posture_outside_the_range_names_the_joint(orthosis):
    with pytest.raises(RangeOfMotionError, match=r"'elbow_flexion'.*\[-4°, 142°\]") as info:
        orthosis.mass_matrix([0.0, math.radians(150)])
    assert info.value.joint == "elbow_flexion"
    assert info.value.upper == pytest.approx(math.radians(142))
    with pytest.raises(RangeOfMotionError, match="'shoulder_flexion' at frame 1"):
        orthosis.gravity_torque([[0.0, 0.0], [math.radians(-70), 0.0]])
    with pytest.raises(ValueError, match="'shoulder_flexion' is nan"):
        orthosis.nonlinear_effects([np.nan, 0.0], [0.0, 0.0])
    # the ends of the range are inside
    orthosis.check_posture(np.radians([176.0, -4.0]))


# -- the file format -----------------------------------------------------------------------
def _doc():
    return json.loads(orthosis_path("odemis2018").read_text())


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["links"][1].pop("mass"), "links[1].mass"),
        (lambda d: d["links"][0].__setitem__("inertia", -0.05), "links[0].inertia"),
        (lambda d: d["links"][0].__setitem__("com", "0.13"), "links[0].com"),
        (lambda d: d["links"][1].__setitem__("flexion_deg", 400), "links[1].flexion_deg"),
        (lambda d: d["links"][1].__setitem__("torque_limit", 0), "links[1].torque_limit"),
        (lambda d: d["links"][1].__setitem__("joint", "shoulder_flexion"), "links[1].joint"),
        (lambda d: d["links"].append(copy.deepcopy(d["links"][1])), "links"),
        (lambda d: d.__setitem__("format", "pmfc-model"), "format"),
        (lambda d: d.__setitem__("version", 2), "version"),
        (lambda d: d.__setitem__("gravity", -9.8), "gravity"),
        (lambda d: d.pop("name"), "name"),
    ],
)
def test_file_errors_name_the_field(tmp_path, edit, field):
    doc = _doc()
    edit(doc)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError) as info:
        read_orthosis(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and repr(field) in str(info.value)


def test_file_round_trip_and_invalid_json(tmp_path):
    o = orthosis_from_dict(_doc(), "odemis2018.json")
    assert o.params.links == load_orthosis("odemis2018").params.links
    assert load_orthosis("odemis2018") is load_orthosis("odemis2018")  # read once, like models and devices
    assert orthosis_to_dict(o) == _doc()  # the bundled file is what the writer writes
    write_orthosis(o, tmp_path / "o.json")
    back = read_orthosis(tmp_path / "o.json")
    assert back.params == o.params
    assert pmfc.load_orthosis is load_orthosis and pmfc.list_orthoses() == list_orthoses()
    path = tmp_path / "bad.json"
    path.write_text("{ not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        Orthosis.from_file(path)


# -- motor torque and the coupling -----------------------------------------------------------
def test_motor_torque_is_assist_plus_the_orthosis_own_dynamics(orthosis):
    Q, V, A = random_states(orthosis, 50, seed=4)
    assist = np.random.default_rng(5).normal(0, 5, size=(50, 2))
    M, Vqd, G = lagrangian_dynamics(orthosis, Q, V)
    expected = assist + np.einsum("tij,tj->ti", M, A) + Vqd + G
    np.testing.assert_allclose(orthosis.motor_torque(Q, V, A, assist), expected, atol=1e-10)
    # one posture, statics
    np.testing.assert_allclose(orthosis.motor_torque(Q[0], None, None, assist[0]), assist[0] + G[0], atol=1e-12)


def test_attach_to_arm26(system, arm26, orthosis):
    assert system.coordinates == ("r_shoulder_elev", "r_elbow_flex")
    # arm26's axes are about 3.4° and 3.5° off +z
    np.testing.assert_allclose(np.degrees(system.axis_misalignment), [3.38, 3.52], atol=0.01)
    assert system.orthosis.params.gravity == pytest.approx(9.8066)
    np.testing.assert_allclose(system.orthosis.origin, [-0.017545, 0.793, 0.17])
    with pytest.raises(ValueError, match="r_shoulder_elev.*from the orthosis axis"):
        orthosis.attach(arm26, max_axis_angle=math.radians(1.0))
    with pytest.raises(UnknownNameError):
        orthosis.attach(arm26, coordinates=("r_shoulder_elev", "elbow"))
    with pytest.raises(ValueError, match="must differ"):
        orthosis.attach(arm26, coordinates=("r_elbow_flex", "r_elbow_flex"))


def test_coupled_inverse_dynamics_balance(system, arm26):
    rng = np.random.default_rng(6)
    Q = np.column_stack([rng.uniform(-0.5, 2.0, 20), rng.uniform(0.1, 2.1, 20)])
    V, A = rng.normal(0, 2, (20, 2)), rng.normal(0, 10, (20, 2))
    hand = [0.0, -19.6, 0.0]
    tau_assist = rng.normal(0, 3, (20, 2))
    tau_task = arm26.joint_torques(Q, V, A, hand)  # what the arm alone needs
    tau_human = tau_task - tau_assist
    motor = system.motor_torque(Q, V, A, tau_assist)
    np.testing.assert_allclose(tau_human + motor, system.inverse_dynamics(Q, V, A, hand), atol=1e-10)
    # coupled M and h are the sums of the arm's and the orthosis' (rigid coupling)
    Mc = system.mass_matrix(Q[0])
    np.testing.assert_allclose(Mc, arm26.skeleton.mass_matrix(Q[0]) + system.orthosis.mass_matrix(Q[0]), atol=1e-12)
    np.testing.assert_allclose(
        system.inverse_dynamics(Q[0], V[0], A[0]), Mc @ A[0] + system.nonlinear_effects(Q[0], V[0]), atol=1e-10
    )
    np.testing.assert_allclose(system.gravity_torque(Q[0]), system.inverse_dynamics(Q[0]), atol=1e-12)
    # human torque in a mode: the orthosis delivers gain * its own dynamics
    for k in (0.5, 1.0, 1.5):
        tau_o = system.orthosis.inverse_dynamics(Q, V, A)
        np.testing.assert_allclose(
            system.human_torque(Q, V, A, gain=k, hand_force=hand) + k * tau_o,
            system.inverse_dynamics(Q, V, A, hand), atol=1e-10,
        )


def test_coupled_posture_checks_both_ranges(system):
    with pytest.raises(ValueError, match="r_elbow_flex"):  # arm26's elbow stops at 130°
        system.check_posture(np.radians([0.0, 135.0]))
    with pytest.raises(RangeOfMotionError, match="'shoulder_flexion' \\(model coordinate 'r_shoulder_elev'\\)"):
        system.check_posture(np.radians([178.0, 10.0]))  # the orthosis stops at 176°


# -- the controller --------------------------------------------------------------------------
def test_computed_torque_is_eq3(orthosis):
    gains = PIDGains(kp=[100.0, 200.0], kv=[20.0, 30.0], ki=[50.0, 80.0])
    q, qd = np.array([0.4, 0.9]), np.array([0.3, -0.2])
    a_d, e, ed, ie = np.array([1.0, -2.0]), np.array([0.01, -0.02]), np.array([0.1, 0.05]), np.array([0.003, 0.001])
    M, Vqd, G = lagrangian_dynamics(orthosis, q, qd)
    expected = M @ (a_d + gains.kp * e + gains.kv * ed + gains.ki * ie) + Vqd + G
    got = computed_torque(orthosis, q, qd, qdd_desired=a_d, error=e, error_rate=ed, error_integral=ie, gains=gains)
    np.testing.assert_allclose(got, expected, atol=1e-10)


def test_default_gains_and_their_stability_check():
    g = PIDGains.critically_damped()
    np.testing.assert_array_equal(g.kp, [1200.0, 1200.0])
    np.testing.assert_array_equal(g.kv, [60.0, 60.0])
    np.testing.assert_array_equal(g.ki, [8000.0, 8000.0])
    # the closed-loop error polynomial s^3 + kv s^2 + kp s + ki has a triple root at -20
    np.testing.assert_allclose(np.roots([1, g.kv[0], g.kp[0], g.ki[0]]).real, -20.0, atol=0.1)
    with pytest.raises(ValueError, match="Routh"):
        PIDGains(kp=10.0, kv=1.0, ki=100.0)


def test_modes_have_five_levels_each():
    assert Mode.normal().gain == 1.0
    assist = [Mode.assistive(k).gain for k in range(1, 6)]
    resist = [Mode.resistive(k).gain for k in range(1, 6)]
    assert assist == list(ASSISTIVE_GAINS) and resist == list(RESISTIVE_GAINS)
    assert all(g > 1 for g in assist) and all(g < 1 for g in resist)
    assert np.all(np.diff(assist) > 0) and np.all(np.diff(resist) < 0)
    for bad in (0, 6, 2.5):
        with pytest.raises(ValueError, match="level 1..5"):
            Mode.assistive(bad)
    with pytest.raises(ValueError, match="kind"):
        Mode("boost", 1)


# -- simulation ------------------------------------------------------------------------------
def test_passive_arm_is_carried_by_the_pid_controller(system):
    """Muscles off: the arm's whole weight and inertia are a disturbance that eq. 3 (on
    the orthosis' own model) must reject; the integral and feedback terms do it."""
    r = simulate(system, EXERCISE, duration=4.0)
    m = r.metrics(2.0)  # after a half period of transient
    # measured: RMSE 0.065° and 0.10°, largest error 0.09° and 0.16° (shoulder, elbow)
    assert np.all(m.rmse < np.radians(0.15)), np.degrees(m.rmse)
    assert np.all(m.max_abs_error < np.radians(0.25)), np.degrees(m.max_abs_error)
    # the motors carry arm + orthosis: the motor torque is about the coupled inverse dynamics
    Q = r.q_desired
    need = system.inverse_dynamics(Q, r.qd_desired, r.qdd_desired)
    w = r.window(2.0)
    np.testing.assert_allclose(r.motor_torque[w], need[w], atol=0.3)
    np.testing.assert_array_equal(r.muscle_forces, 0.0)
    assert not r.saturated.any()
    # what the orthosis applies to the arm is the motor torque less its own links' dynamics, and with
    # the muscles off it is all that moves the arm: the arm's inverse dynamics at the simulated motion
    np.testing.assert_allclose(
        r.interaction_torque, r.motor_torque - system.orthosis.inverse_dynamics(r.q, r.qd, r.qdd), atol=1e-9)
    np.testing.assert_allclose(system.model.joint_torques(r.q, r.qd, r.qdd), r.interaction_torque, atol=1e-8)


def test_external_torque_and_motor_feedforward_enter_the_dynamics(system, arm26):
    """A hand force held at a posture is the external joint torque J^T F there; a feedforward that
    is the coupled inverse dynamics holds the posture with zero feedback."""
    q = np.radians([30.0, 80.0])
    hold = SinusoidalExercise(center=q, amplitude=0.0, frequency=0.0)
    F = np.array([0.0, -19.8, 0.0])
    tau_env = arm26.skeleton.hand_jacobian(q).T @ F
    need = system.orthosis.gravity_torque(q) + arm26.joint_torques(q, hand_force=F)  # arm + orthosis + load
    a = simulate(system, hold, duration=0.5, hand_force=F, motor_feedforward=need - system.orthosis.gravity_torque(q))
    b = simulate(system, hold, duration=0.5, external_torque=tau_env,
                 motor_feedforward=np.tile(need - system.orthosis.gravity_torque(q), (51, 1)))
    for r in (a, b):
        assert np.abs(r.error).max() < 1e-12
        np.testing.assert_allclose(r.motor_torque, np.broadcast_to(need, r.motor_torque.shape), atol=1e-9)
        np.testing.assert_allclose(r.feedforward_torque[0] + r.controller_torque[0], r.motor_command[0])
    np.testing.assert_allclose(b.external_torque[0], tau_env)
    # the same feedforward without the load lifts the arm: the feedback fights it
    c = simulate(system, hold, duration=0.5, motor_feedforward=need - system.orthosis.gravity_torque(q))
    assert np.abs(c.error).max() > 1e-4


def test_tracking_from_an_initial_offset(system):
    t = np.linspace(0.0, 3.0, 301)
    F = feedforward_muscle_forces(system, EXERCISE, t)
    q0 = EXERCISE(0.0)[0] + np.radians([5.0, -5.0])
    r = simulate(system, EXERCISE, duration=3.0, muscle_forces=F, q0=q0)
    assert np.degrees(r.metrics(0.0, 0.1).max_abs_error).max() > 4.0  # it did start off the path
    assert np.all(r.metrics(1.5).max_abs_error < np.radians(0.01))


def test_modes_switch_and_change_what_the_wearer_supplies(system):
    """Normal for one period, assistive 5 from t1 = 4 s, resistive 5 from t2 = 8 s.

    The wearer's muscles make the torque that exact tracking needs in the mode in force
    (``human_torque``: the arm's inverse dynamics plus ``(1 - k)`` times the orthosis'),
    shared by Crowninshield's criterion; the simulation must then reproduce the
    exercise (which fails if the motors do not apply ``k`` times eq. 3), and the wearer's
    torque and total muscle force must fall in assistive and rise in resistive mode,
    while the motor torque rises and falls (the paper's Figs. 11 and 12)."""
    t1, t2, T = 4.0, 8.0, 12.0
    modes = [(0.0, Mode.normal()), (t1, Mode.assistive(5)), (t2, Mode.resistive(5))]
    t = np.linspace(0.0, T, 1201)
    F = feedforward_muscle_forces(system, EXERCISE, t, modes=modes)
    r = simulate(system, EXERCISE, duration=T, muscle_forces=F, modes=modes)
    assert r.switch_times == (0.0, t1, t2)
    np.testing.assert_array_equal(r.gain[r.window(t1, t2)], 1.5)
    np.testing.assert_array_equal(r.gain[r.window(t2)], 0.5)
    windows = [(0.0, t1), (t1, t2), (t2, None)]
    for a, b in windows:
        m = r.metrics(a, b)
        assert np.all(m.rmse < np.radians(0.05)), (a, np.degrees(m.rmse))
    human = [np.sqrt(np.mean(r.muscle_torque[r.window(a, b)] ** 2, axis=0)) for a, b in windows]
    total = [r.muscle_forces[r.window(a, b)].sum(axis=1).mean() for a, b in windows]
    mat = [r.metrics(a, b).max_abs_torque for a, b in windows]
    normal, assist, resist = human
    assert np.all(assist < 0.8 * normal) and np.all(resist > 1.2 * normal), human
    assert total[1] < 0.8 * total[0] < 0.8 * 0.8 * total[2], total
    assert np.all(mat[1] > mat[0]) and np.all(mat[2] < mat[0]), mat


def test_human_torque_falls_with_assist_level_and_rises_with_resist_level(system):
    t = np.linspace(0.0, 4.0, 401)
    q, qd, qdd = EXERCISE(t)
    hand = [0.0, -9.8, 0.0]  # a 1 kg load

    def rms(gain):
        return np.sqrt(np.mean(system.human_torque(q, qd, qdd, gain=gain, hand_force=hand) ** 2, axis=0))

    normal = rms(1.0)
    assist = np.array([rms(g) for g in ASSISTIVE_GAINS])
    resist = np.array([rms(g) for g in RESISTIVE_GAINS])
    assert np.all(assist[0] < normal) and np.all(np.diff(assist, axis=0) < 0)
    assert np.all(resist[0] > normal) and np.all(np.diff(resist, axis=0) > 0)


def test_torque_limits_clip_and_are_reported(system):
    r = simulate(system, EXERCISE, duration=1.0, modes=[(0.0, 1.0), (0.5, Mode.assistive(5))], dt=0.02)
    assert not r.saturated.any()
    big = SinusoidalExercise(center=np.radians([60.0, 60.0]), amplitude=0.0, frequency=0.25)
    # 200 N in the hand: beyond the shoulder motor's 40 N·m from the start (the arm then sinks)
    r = simulate(system, big, duration=0.05, hand_force=[0.0, -200.0, 0.0], dt=0.005)
    assert r.saturated[:, 0].any()
    assert np.all(np.abs(r.motor_torque) <= system.orthosis.torque_limits + 1e-12)
    assert r.metrics().max_abs_torque[0] == pytest.approx(40.0)


def test_leaving_the_range_in_a_simulation_names_the_joint_and_time(system):
    up = SinusoidalExercise(center=np.radians([170.0, 20.0]), amplitude=np.radians([10.0, 0.0]), frequency=0.25)
    pattern = r"'r_shoulder_elev' \(orthosis joint 'shoulder_flexion'\) at t = "
    with pytest.raises(RangeOfMotionError, match=pattern) as info:
        simulate(system, up, duration=1.0)
    assert info.value.joint == "r_shoulder_elev" and 0.0 < info.value.time < 1.0
    r = simulate(system, up, duration=1.0, on_range="stop")
    assert r.stopped.startswith("r_shoulder_elev (orthosis joint 'shoulder_flexion') reached the end of its range")
    assert f"t = {info.value.time:.4g} s" in r.stopped
    assert 0.0 < r.t[-1] <= info.value.time and r.q.shape == (r.t.size, 2) and r.motor_torque.shape == (r.t.size, 2)
    assert np.all(r.q[:, 0] <= math.radians(176.0))
    assert simulate(system, EXERCISE, duration=0.1, on_range="stop").stopped == ""


def test_simulation_input_errors(system):
    with pytest.raises(ValueError, match="switch times must increase"):
        simulate(system, EXERCISE, duration=1.0, modes=[(0.5, Mode.normal()), (0.2, Mode.assistive(1))])
    with pytest.raises(ValueError, match="muscle_forces must be"):
        simulate(system, EXERCISE, duration=1.0, muscle_forces=np.zeros((3, 6)))
    r = simulate(system, EXERCISE, duration=0.2, muscle_forces=np.full(6, 10.0), dt=0.05)
    assert r.t.shape == (5,) and r.q.shape == (5, 2) and r.muscle_forces.shape == (5, 6)
    with pytest.raises(ValueError):
        r.q[0, 0] = 1.0  # read-only


# -- metrics --------------------------------------------------------------------------------
def test_metrics_on_a_known_signal():
    e = np.array([[1.0, 0.0], [-2.0, 0.5], [3.0, -0.5], [-4.0, 0.0]])
    tau = np.array([[-5.0, 1.0], [2.0, -7.0], [0.0, 3.0], [4.0, 0.0]])
    m = tracking_metrics(e, tau, coordinates=("a", "b"))
    np.testing.assert_allclose(m.rmse, [math.sqrt(30 / 4), math.sqrt(0.5 / 4)])
    np.testing.assert_array_equal(m.max_abs_error, [4.0, 0.5])
    np.testing.assert_array_equal(m.max_abs_torque, [5.0, 7.0])
    assert m.n_frames == 4 and "a" in m.table()
    # a sinusoid over whole periods: RMSE = amplitude / sqrt(2)
    t = np.linspace(0, 1, 1000, endpoint=False)
    s = 0.3 * np.sin(2 * np.pi * 3 * t)
    m = tracking_metrics(np.column_stack([s, 2 * s]), np.column_stack([s, s]))
    np.testing.assert_allclose(m.rmse, [0.3 / math.sqrt(2), 0.6 / math.sqrt(2)], rtol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        tracking_metrics(e, tau[:, :1])


# -- strict reading: unknown fields and bools ----------------------------------------------
def _error(tmp_path, edit, text=None):
    doc = _doc()
    edit(doc)
    path = tmp_path / "edited.json"
    path.write_text(text(json.dumps(doc)) if text else json.dumps(doc))
    with pytest.raises(ModelFileError) as info:
        read_orthosis(path)
    assert str(path) in str(info.value)
    return info.value


def test_unknown_top_level_field_names_the_close_one(tmp_path):
    err = _error(tmp_path, lambda d: d.__setitem__("gravty", 9.81))
    assert err.field == "gravty" and "unknown field; did you mean 'gravity'" in str(err)


def test_unknown_link_field_names_the_close_one(tmp_path):
    err = _error(tmp_path, lambda d: d["links"][1].__setitem__("torque_limt", 20.0))
    assert err.field == "links[1].torque_limt" and "unknown field; did you mean 'torque_limit'?" in str(err)


@pytest.mark.parametrize("key", ["torque_limit", "mass", "flexion_deg"])
def test_bool_is_not_a_number(tmp_path, key):
    err = _error(tmp_path, lambda d: d["links"][0].__setitem__(key, True))
    assert err.field == f"links[0].{key}" and "expected a number, got true (a boolean)" in str(err)


def test_nan_token_is_refused(tmp_path):
    err = _error(tmp_path, lambda d: None, lambda s: s.replace('"gravity": 9.80665', '"gravity": NaN'))
    assert err.field == "gravity" and "got NaN" in str(err)


def test_bundled_orthoses_round_trip_strictly(tmp_path):
    for name in list_orthoses():
        o = load_orthosis(name)
        write_orthosis(o, tmp_path / f"{name}.json")
        assert read_orthosis(tmp_path / f"{name}.json").params == o.params
