"""The Ali & Tokhi exoskeleton worn by upper_limb (issue 25, item 4): the joint correspondence
computed from the kinematics, its Jacobian, the motors as a device for pmfc.plan, and
pmfc.check with either controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pmfc
from pmfc.control import ALI_TOKHI_PID, JointPID
from pmfc.coupling import WornExoskeleton
from pmfc.errors import PmfcValueError, RangeOfMotionError, UnknownNameError
from pmfc.experiments import ALI_TOKHI_FUZZY
from pmfc.simulation import simulate_worn

DUMBBELL = (0.0, -19.8, 0.0)
#: the seed's Fig. 6 posture on upper_limb: upper arm vertical, elbow 90°, palm down
SEED = np.radians([90.0, 0.0, 0.0, 90.0, 90.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def ul() -> pmfc.Model:
    return pmfc.load_model("upper_limb")


@pytest.fixture(scope="module")
def worn(ul) -> WornExoskeleton:
    return pmfc.load_orthosis("alitokhi4").attach(ul)


@pytest.fixture(scope="module")
def plan(ul, worn):
    return pmfc.plan(ul, SEED, ul.joint_torques(SEED, hand_force=DUMBBELL), {"BRA": 0.5, "DELT1": 0.7}, device=worn)


def _postures(ul, n, seed=0):
    rng = np.random.default_rng(seed)
    Q = np.tile(np.asarray(ul.default_posture, float), (n, 1))
    lo, hi = ul.ranges[:4, 0], ul.ranges[:4, 1]
    Q[:, :4] = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (n, 4))
    return Q


def _segment_rotation(model, body, q):
    import pinocchio as pin

    sk = model.skeleton
    pin.framesForwardKinematics(sk.model, sk.data, sk._pin_vector(q))
    return sk.data.oMf[sk.model.getFrameId(body)].rotation.copy()


def test_attach_finds_the_segments_and_the_driven_coordinates(worn):
    assert isinstance(worn, WornExoskeleton)
    assert worn.segments == ("humerus_r", "ulna_r")
    assert worn.driven == ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion")
    assert np.allclose(worn.exoskeleton_angles(worn.reference), 0.0, atol=1e-12)
    assert worn.orthosis.params.gravity == pytest.approx(9.81)  # the model's gravity


def test_the_exoskeleton_upper_arm_turns_as_the_humerus(ul, worn):
    """The definition, checked on the two models' own kinematics: R_3(phi(q)) R_3(0)^T = R_h(q) R_h(q_ref)^T."""
    exo = worn.orthosis
    R3_0 = exo.forward_kinematics(np.zeros(4))[3, :3, :3]
    Rh0 = _segment_rotation(ul, "humerus_r", worn.reference)
    for q in _postures(ul, 12, seed=1):
        qe = worn.exoskeleton_angles(q, check=False)
        R3 = exo.forward_kinematics_unchecked(qe)[3, :3, :3]
        assert np.abs(R3 @ R3_0.T - _segment_rotation(ul, "humerus_r", q) @ Rh0.T).max() < 1e-12


def test_the_elbow_angle_is_the_models_up_to_the_carrying_angle(ul, worn):
    for q in _postures(ul, 12, seed=2):
        qe = worn.exoskeleton_angles(q, check=False)
        assert abs(qe[3] - q[3]) < math.radians(0.2)  # MoBL's elbow axis is 3.5° off the exoskeleton's


def test_the_exoskeleton_angles_read_anatomically(ul, worn):
    deg = lambda **kw: np.radians([kw.get(c, 0.0) for c in ul.coordinates])  # noqa: E731
    abducted = np.degrees(worn.exoskeleton_angles(deg(elv_angle=0.0, shoulder_elv=40.0)))
    assert abducted[0] == pytest.approx(40.0, abs=1.5) and abs(abducted[2]) < 3.0
    flexed = np.degrees(worn.exoskeleton_angles(deg(elv_angle=90.0, shoulder_elv=40.0)))
    assert flexed[2] == pytest.approx(40.0, abs=1.5) and abs(flexed[0]) < 3.0
    assert np.degrees(worn.exoskeleton_angles(SEED)) == pytest.approx([0, 0, 0, 89.89], abs=0.01)


def test_jacobian_matches_finite_differences(ul, worn):
    for q in _postures(ul, 6, seed=3):
        J = worn.jacobian(q)
        h = 1e-6
        fd = np.column_stack([(worn.exoskeleton_angles(q + h * e, check=False)
                               - worn.exoskeleton_angles(q - h * e, check=False)) / (2 * h)
                              for e in np.eye(ul.n_coordinates)])
        assert np.abs(J - fd).max() < 1e-8
        assert np.all(J[:, 4:] == 0.0)  # the forearm's rotation and the wrist move neither segment


def test_exoskeleton_ranges_are_checked(ul, worn):
    q = SEED.copy()
    q[2] = math.radians(85.0)  # MoBL's internal rotation, beyond the exoskeleton's -70° (its positive is external)
    assert math.degrees(worn.exoskeleton_angles(q, check=False)[1]) == pytest.approx(-85.0, abs=0.5)
    with pytest.raises(RangeOfMotionError, match="shoulder_rotation"):
        worn.exoskeleton_angles(q)
    with pytest.raises(RangeOfMotionError, match="shoulder_rotation"):
        worn.torque_set(ul, q)


def test_attach_errors_name_what_is_wrong(ul):
    exo = pmfc.load_orthosis("alitokhi4")
    with pytest.raises(PmfcValueError, match="takes no coordinates"):
        exo.attach(ul, ["shoulder_elv", "elbow_flexion"])
    with pytest.raises(UnknownNameError, match="humerus_r"):
        exo.attach(ul, segments=("humerus", "ulna_r"))
    with pytest.raises(PmfcValueError, match="not on the chain"):
        exo.attach(ul, segments=("radius_r", "ulna_r"))
    with pytest.raises(PmfcValueError, match="segments and reference are for a DH exoskeleton"):
        pmfc.load_orthosis("odemis2018").attach(pmfc.load_model("arm26"), segments=("a", "b"))
    with pytest.raises(PmfcValueError, match="rigid coupling"):
        pmfc.coupling.AttachedOrthosis(exo, ul, None)


# -- the device ------------------------------------------------------------------------------
def test_torque_set_is_the_jacobian_transpose_shifted_by_the_weight(ul, worn):
    ts = worn.torque_set(ul, SEED)
    assert ts.actuators == ("motor_shoulder_abduction", "motor_shoulder_rotation", "motor_shoulder_flexion",
                            "motor_elbow_flexion")
    assert np.array_equal(ts.E, worn.jacobian(SEED).T)
    g = worn.orthosis.gravity_torque(worn.exoskeleton_angles(SEED))
    assert np.allclose(ts.lower, worn.orthosis.torque_bounds[:, 0] - g)
    assert np.allclose(ts.upper, worn.orthosis.torque_bounds[:, 1] - g)
    assert np.allclose(worn.model_torque(SEED, [1.0, 2.0, 3.0, 4.0]), ts.E @ [1.0, 2.0, 3.0, 4.0])


def test_a_plan_on_upper_limb_with_the_exoskeleton(ul, worn, plan):
    assert plan.feasible and plan.verify().ok
    f = dict(zip(ul.muscles, plan.forces, strict=True))
    nominal = dict(zip(ul.muscles, pmfc.estimate(ul, SEED, plan.tau_task).forces, strict=True))
    assert f["BRA"] == pytest.approx(0.5 * nominal["BRA"], rel=1e-6)
    assert f["DELT1"] == pytest.approx(0.7 * nominal["DELT1"], rel=1e-6)
    ts = plan.torque_set
    assert np.all(plan.device_forces >= ts.lower - 1e-9) and np.all(plan.device_forces <= ts.upper + 1e-9)
    assert np.allclose(plan.tau_assist, worn.model_torque(SEED, plan.device_forces), atol=1e-9)


@pytest.mark.parametrize("controller", ["pid", "fuzzy"])
def test_check_passes_with_either_controller(worn, plan, controller):
    c = pmfc.check(plan, orthosis=worn, duration=0.5, controller=controller)
    assert c.ok, c.summary()
    assert c.joints == worn.orthosis.coordinates and c.motor_torque.shape == (51, 4)
    assert c.drift.max() < 1e-9
    assert np.abs(c.target_error).max() < 1e-6
    assert c.simulation.muscle_torque_error < 1e-9
    # the motors deliver the plan's exoskeleton torques plus the exoskeleton's weight
    assert np.allclose(c.motor_torque, c.motor_planned, atol=1e-6)
    assert np.array_equal(c.torque_bounds, worn.orthosis.torque_bounds)
    if controller == "pid":
        pytest.importorskip("matplotlib")
        from pmfc.plot import check_result

        axes = check_result(c)
        labels = [t.get_text() for t in axes[1].get_legend().get_texts()]
        assert "shoulder_flexion bounds [-110, 115] N·m" in labels


def test_check_fails_where_the_motors_are_too_weak(ul, plan):
    exo = pmfc.load_orthosis("alitokhi4")
    links = tuple(dataclasses.replace(ln, torque_lower=-1.0, torque_upper=1.0) for ln in exo.params.links)
    weak = pmfc.Orthosis(dataclasses.replace(exo.params, links=links)).attach(ul)
    c = pmfc.check(plan, orthosis=weak, duration=0.2, controller=ALI_TOKHI_PID)
    assert not c.ok
    assert any("motor torque bound: shoulder_flexion" in r for r in c.reasons)
    assert any(r.startswith("drift:") for r in c.reasons)
    # longer, the arm leaves a range: a finding, with the frames before it, not an error
    c = pmfc.check(plan, orthosis=weak, duration=0.5, controller=ALI_TOKHI_PID)
    assert any(r.startswith("the hold stopped early") and "range of motion" in r for r in c.reasons)
    assert c.t[-1] < 0.5 and c.q.shape[0] == c.t.size


def test_check_needs_a_plan_made_with_the_exoskeleton(ul, worn):
    ideal = pmfc.plan(ul, SEED, ul.joint_torques(SEED, hand_force=DUMBBELL), {"BRA": 0.5})
    with pytest.raises(PmfcValueError, match="not made with this exoskeleton"):
        pmfc.check(ideal, orthosis=worn)
    with pytest.raises(PmfcValueError, match="controller=, not gains"):
        pmfc.check(ideal, orthosis=worn, gains=pmfc.control.PIDGains.critically_damped())


def test_the_feedback_holds_the_arm_without_the_feedforward(ul, worn):
    """Without the plan's motor torques the PID's integral takes over: the posture sags, then recovers."""
    q = np.radians([90.0, 30.0, 0.0, 90.0, 90.0, 0.0, 0.0])  # flexed 30°: away from shoulder_elv's bound
    tau = ul.joint_torques(q, hand_force=DUMBBELL)
    p = pmfc.plan(ul, q, tau, {"BRA": 0.5}, device=worn)
    load = np.asarray(p.tau_task) - ul.joint_torques(q)
    free = simulate_worn(worn, q, duration=1.5, controller=ALI_TOKHI_PID, muscle_forces=p.forces,
                         external_torque=-load)
    peak = np.abs(free.error).max(axis=0)
    assert peak.max() > 1e-2  # it sags (the elbow most)
    assert np.all(np.abs(free.error[-1]) < peak)  # and the integrals bring it back (Table III's are slow)
    assert abs(free.error[-1, 3]) < 0.6 * peak[3]
    held = simulate_worn(worn, q, duration=0.3, controller=ALI_TOKHI_FUZZY, muscle_forces=p.forces,
                         external_torque=-load, feedforward=p.device_forces)
    assert np.abs(held.q - q).max() < 1e-9
    with pytest.raises(PmfcValueError, match="1 joints; the exoskeleton has 4"):
        simulate_worn(worn, q, duration=0.1, controller=JointPID([1.0], [0.0], [0.0]))


@pytest.mark.parametrize("controller", [ALI_TOKHI_PID, ALI_TOKHI_FUZZY], ids=["pid", "fuzzy"])
def test_the_controllers_pull_a_displaced_arm_back(ul, worn, controller):
    """Started 1.1° off the plan at the elbow, each controller brings it back; zero gains do not."""
    q = np.radians([90.0, 30.0, 0.0, 90.0, 90.0, 0.0, 0.0])  # flexed 30°: away from shoulder_elv's bound
    plan = pmfc.plan(ul, q, ul.joint_torques(q, hand_force=DUMBBELL), {"BRA": 0.5}, device=worn)
    load = np.asarray(plan.tau_task) - ul.joint_torques(q)
    q0 = q + np.array([0, 0, 0, 0.02, 0, 0, 0])
    kw = dict(duration=1.0, muscle_forces=plan.forces, external_torque=-load, feedforward=plan.device_forces,
              q_reference=worn.exoskeleton_angles(q))
    back = simulate_worn(worn, q0, controller=controller, **kw)
    e0 = abs(back.error[0, 3])
    assert e0 == pytest.approx(0.02, rel=0.01)
    assert abs(back.error[-1, 3]) < 0.1 * e0
    zero = simulate_worn(worn, q0, controller=JointPID(np.zeros(4), np.zeros(4), np.zeros(4)), on_range="stop", **kw)
    assert abs(zero.error[-1, 3]) > 5 * e0  # without feedback the displaced arm runs off
    assert zero.stopped is not None and "elbow_flexion" in zero.stopped


def test_worn_inputs_are_checked(ul, worn, plan):
    with pytest.raises(PmfcValueError, match="muscle_forces must be 50 finite numbers"):
        simulate_worn(worn, SEED, duration=0.1, controller=ALI_TOKHI_PID, muscle_forces="abc")
    with pytest.raises(PmfcValueError, match="q_reference must be 4"):
        simulate_worn(worn, SEED, duration=0.1, controller=ALI_TOKHI_PID, q_reference=[0, 0])
    with pytest.raises(PmfcValueError, match="method must be one of"):
        simulate_worn(worn, SEED, duration=0.1, controller=ALI_TOKHI_PID, method="Euler")
    with pytest.raises(PmfcValueError, match="one posture"):
        simulate_worn(worn, np.stack([SEED, SEED]), duration=0.1, controller=ALI_TOKHI_PID)
    with pytest.raises(PmfcValueError, match="one posture"):
        pmfc.load_orthosis("alitokhi4").attach(ul, reference=np.stack([SEED, SEED]))
    with pytest.raises(PmfcValueError, match="max_axis_angle"):
        pmfc.load_orthosis("alitokhi4").attach(ul, max_axis_angle=0.1)
    sideways = pmfc.Model(ul.name, ul.coordinates, ul.muscles, ul.pcsa, ul.paths, ranges=ul.ranges,
                          skeleton=ul.skeleton.spec, gravity=[0.0, 0.0, -9.81])
    with pytest.raises(PmfcValueError, match="along -y"):
        pmfc.load_orthosis("alitokhi4").attach(sideways)


def test_leaving_a_range_in_the_hold_names_the_joint_and_time(ul, worn, plan):
    load = np.asarray(plan.tau_task) - ul.joint_torques(SEED)
    with pytest.raises(RangeOfMotionError, match=r"shoulder_elv.* at t = "):
        simulate_worn(worn, SEED, duration=0.5, controller=ALI_TOKHI_PID, muscle_forces=plan.forces,
                      external_torque=-load)  # no feedforward: the arm sags below shoulder_elv's bound 0


def test_cli_check_with_the_exoskeleton(capsys):
    from pmfc.cli import main

    args = ["check", "--model", "upper_limb", "--posture", "elv_angle=90,elbow=90,pro_sup=90", "--hand-load", "19.8",
            "--target", "BRA=0.5", "--target", "DELT1=0.7", "--orthosis", "alitokhi4", "--duration", "0.3"]
    assert main(args + ["--controller", "fuzzy"]) == 0
    out = capsys.readouterr().out
    assert "check passed" in out and "shoulder_flexion 3.945..3.945 in [-110, 115]" in out
    assert main(args + ["--coordinates", "elbow,elv_angle"]) == 2
    assert main(args + ["--controller", "computed-torque"]) == 2
    assert "pid or fuzzy" in capsys.readouterr().err
    assert main(args + ["--ideal"]) == 2
    assert "leave --ideal out" in capsys.readouterr().err
