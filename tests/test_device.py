"""Pneumatic devices: geometry, the Hooke model, distribution, pressures, plans with them."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pmfc
from pmfc.bundled import list_devices, load_device
from pmfc.device import PAM_DEFAULTS, Device, PneumaticMuscle
from pmfc.errors import DeviceTorqueError, ModelFileError, PressureRangeError, UnknownNameError
from pmfc.io.devicefile import device_from_dict, device_to_dict

RNG = np.random.default_rng(7)
SEED_Q = np.radians([0.0, 90.0])


@pytest.fixture(scope="module")
def arm26() -> pmfc.Model:
    return pmfc.load_model("arm26")


@pytest.fixture(scope="module")
def orthosis4() -> Device:
    return load_device("orthosis4")


@pytest.fixture(scope="module")
def ding2008() -> Device:
    return load_device("ding2008")


def working_postures(device: Device, n: int) -> np.ndarray:
    """Random postures in the file's working range (the model's range for the coordinates it leaves out)."""
    doc = json.loads((pmfc.bundled.device_path(device.name)).read_text())
    model = pmfc.load_model(doc["model"])
    lo, hi = np.array([doc["working_range"].get(c, model.ranges[model.coordinate_index(c)])
                       for c in device.kinematic_coordinates]).T
    return lo + (hi - lo) * RNG.random((n, len(lo)))


def test_bundled_devices_are_listed_and_name_their_model(orthosis4: Device, ding2008: Device) -> None:
    assert {"orthosis4", "ding2008"} <= set(list_devices())
    assert orthosis4.model == "arm26" and orthosis4.n_actuators == 4
    assert orthosis4.coordinates == pmfc.load_model("arm26").coordinates
    assert ding2008.n_actuators == 8 and ding2008.model == "upper_limb"
    assert ding2008.coordinates == ("elbow_flexion", "pro_sup", "deviation", "flexion")
    assert ding2008.kinematic_coordinates == pmfc.load_model("upper_limb").coordinates
    with pytest.raises(UnknownNameError, match="orthosis4"):
        load_device("orthosis5")


@pytest.mark.parametrize("name", ["orthosis4", "ding2008"])
def test_moment_arms_are_minus_the_length_gradient(name: str) -> None:
    device = load_device(name)
    Q = working_postures(device, 20)
    E = device.moment_arms(Q)
    assert E.shape == (20, len(device.kinematic_coordinates), device.n_actuators)
    h = 1e-6
    for t, q in enumerate(Q):
        for i in range(len(q)):
            dq = np.zeros(len(q))
            dq[i] = h
            fd = -(device.lengths(q + dq) - device.lengths(q - dq)) / (2 * h)
            np.testing.assert_allclose(E[t, i], fd, atol=1e-8)
    np.testing.assert_allclose(device.moment_arms(Q[3]), E[3])  # batched == single


def test_orthosis4_pairs_are_antagonists_over_the_working_range(orthosis4: Device) -> None:
    E = orthosis4.moment_arms(working_postures(orthosis4, 200))
    shoulder, elbow = 0, 1
    assert np.all(E[:, shoulder, 0] > 0.015) and np.all(E[:, shoulder, 1] < -0.015)
    assert np.all(E[:, elbow, 2] > 0.015) and np.all(E[:, elbow, 3] < -0.015)
    assert np.all(np.abs(E[:, shoulder, 2:]) < 1e-12) and np.all(np.abs(E[:, elbow, :2]) < 1e-12)


def test_ding2008_acts_on_each_dof_in_both_directions(ding2008: Device) -> None:
    n = len(ding2008.kinematic_coordinates)
    for q in working_postures(ding2008, 10):
        ts = ding2008.torque_limits(q)
        for c in ding2008.coordinates:
            for sign in (1.0, -1.0):
                tau = np.zeros(n)
                tau[ding2008.kinematic_coordinates.index(c)] = sign * 0.2  # [N·m]
                assert ts.contains(tau), (c, sign, q)


def test_the_seed_numbers_hold(orthosis4: Device) -> None:
    """60 N at 0.4 MPa for a 20 mm actuator with eta = 6250 N/m, at its shortest working length."""
    assert PAM_DEFAULTS == {"stiffness": 6250.0, "pressure_max": 0.4e6, "force_min": 0.0, "force_max": 60.0,
                            "diameter": 0.02}
    for a in orthosis4.pams:
        assert (a.stiffness, a.pressure_max, a.force_max, a.diameter) == (6250.0, 0.4e6, 60.0, 0.02)
    # The elbow flexor is shortest at the working range's most flexed posture (110°).
    q = np.radians([0.0, 110.0])
    L = orthosis4.lengths(q)[2]
    l0, lp = orthosis4.free_length[2]
    assert L == pytest.approx(lp + 60.0 / 6250.0, abs=2e-6)
    assert orthosis4.forces(q, [0.0, 0.0, 0.4e6, 0.0])[2] == pytest.approx(60.0, abs=2e-2)
    # Hooke: the force rises by eta * (l_0 - l_P) / P_max per pascal while taut.
    q = np.radians([0.0, 60.0])
    P = np.array([0.0, 0.0, 0.3e6, 0.0])
    dP = np.array([0.0, 0.0, 1e3, 0.0])
    slope = (orthosis4.forces(q, P + dP) - orthosis4.forces(q, P))[2] / 1e3
    assert slope == pytest.approx(6250.0 * (l0 - lp) / 0.4e6, rel=1e-9)


@pytest.mark.parametrize("name", ["orthosis4", "ding2008"])
def test_pressures_and_forces_round_trip(name: str) -> None:
    device = load_device(name)
    for q in working_postures(device, 25):
        lo, hi = device.force_limits(q)
        f = lo + (hi - lo) * RNG.random(device.n_actuators)
        P = device.pressures(q, f)
        assert np.all((P >= 0) & (P <= device.pressure_max))
        np.testing.assert_allclose(device.forces(q, P), f, atol=1e-9)
        taut = f > 0
        np.testing.assert_allclose(device.pressures(q, device.forces(q, P))[taut], P[taut], rtol=1e-9)
    Q = working_postures(device, 4)
    F = np.array([np.mean(device.force_limits(q), axis=0) for q in Q])
    np.testing.assert_allclose(device.forces(Q, device.pressures(Q, F)), F, atol=1e-9)  # batched


def test_a_force_needing_a_pressure_out_of_range_names_the_actuator(orthosis4: Device) -> None:
    q = np.radians([0.0, 110.0])  # elbow flexor at its shortest: 60 N needs all 0.4 MPa
    with pytest.raises(PressureRangeError, match="elbow_flexor") as e:
        orthosis4.pressures(q, [0.0, 0.0, 61.0, 0.0])
    assert "rating" in str(e.value)
    q = np.radians([0.0, 125.0])  # shorter still: 60 N is out of reach of 0.4 MPa
    with pytest.raises(PressureRangeError, match="elbow_flexor.*Pa") as e:
        orthosis4.pressures(q, [0.0, 0.0, 60.0, 0.0])
    assert e.value.pressure > 0.4e6
    with pytest.raises(PressureRangeError, match="shoulder_extensor.*outside"):
        orthosis4.forces(q, [0.0, 0.5e6, 0.0, 0.0])


def test_pull_only_pairs_make_both_signs_and_one_actuator_only_one(arm26: pmfc.Model, orthosis4: Device) -> None:
    ts = orthosis4.torque_limits(SEED_Q)
    assert ts.contains([0.0, 1.0]) and ts.contains([0.0, -1.0])
    assert ts.contains([1.0, 0.0]) and ts.contains([-1.0, 0.0])
    flexor_only = Device([orthosis4.pams[2]], arm26, coordinates=["r_elbow_flex"], name="one")
    one = flexor_only.torque_limits(SEED_Q)
    assert one.contains([0.0, 1.0]) and not one.contains([0.0, -1.0])
    with pytest.raises(DeviceTorqueError, match="r_elbow_flex.*nearest achievable 0") as e:
        flexor_only.distribute(SEED_Q, [0.0, -1.0])
    assert e.value.joints == ("r_elbow_flex",)
    assert any("elbow_flexor at lower limit" in a for a in e.value.at_limits)


def test_saturation_names_the_joint_the_nearest_torque_and_the_limits(orthosis4: Device) -> None:
    E = orthosis4.moment_arms(SEED_Q)
    most = E[1, 2] * 60.0  # the elbow flexor's torque at its rating [N·m]
    p = orthosis4.distribute(SEED_Q, [0.0, most - 1e-6])
    assert p[2] == pytest.approx(60.0, abs=1e-3)
    with pytest.raises(DeviceTorqueError) as e:
        orthosis4.distribute(SEED_Q, [0.0, most + 0.5])
    assert e.value.joints == ("r_elbow_flex",)
    assert e.value.nearest[1] == pytest.approx(most, rel=1e-9)
    assert any(a.startswith("elbow_flexor at upper limit 60") for a in e.value.at_limits)


def test_distribute_is_the_least_effort_or_least_pressure_split(orthosis4: Device) -> None:
    from scipy.optimize import minimize

    l0, lp = orthosis4.free_length.T
    for q in working_postures(orthosis4, 10):
        ts = orthosis4.torque_limits(q)
        p_ref = ts.lower + (ts.upper - ts.lower) * RNG.random(4)
        tau = ts.E @ p_ref
        for objective in ("effort", "pressure"):
            p = orthosis4.distribute(q, tau, objective=objective)
            assert np.max(np.abs(ts.E @ p - tau)) <= 1e-9
            assert np.all(p >= ts.lower - 1e-12) and np.all(p <= ts.upper + 1e-12)
            L = orthosis4.lengths(q)

            def phi(x: np.ndarray, objective: str = objective, L: np.ndarray = L) -> float:
                if objective == "effort":
                    return float(np.sum((x / 60.0) ** 2))
                return float(np.sum(((l0 - L + x / 6250.0) / (l0 - lp)) ** 2))

            def balance(x: np.ndarray, E: np.ndarray = ts.E, tau: np.ndarray = tau) -> np.ndarray:
                return E @ x - tau

            ref = minimize(phi, p_ref, constraints=[{"type": "eq", "fun": balance}],
                           bounds=list(zip(ts.lower, ts.upper, strict=True)), method="SLSQP",
                           options={"ftol": 1e-14, "maxiter": 500})
            assert phi(p) <= ref.fun + 1e-9
        # A preload keeps every actuator taut: co-contraction bounded below.
        p = orthosis4.distribute(q, tau, preload=5.0)
        assert np.all(p >= 5.0 - 1e-9) and np.max(np.abs(ts.E @ p - tau)) <= 1e-9


def test_zero_assist_is_all_vented(orthosis4: Device) -> None:
    q = np.radians([30.0, 60.0])
    p = orthosis4.distribute(q, np.zeros(2))
    np.testing.assert_allclose(p, 0.0, atol=1e-12)
    np.testing.assert_array_equal(orthosis4.pressures(q, p), 0.0)


def test_an_actuator_spanning_an_undeclared_joint_is_an_error(arm26: pmfc.Model, orthosis4: Device) -> None:
    d = Device(orthosis4.pams, arm26, coordinates=["r_elbow_flex"], name="elbow_only")
    with pytest.raises(ValueError, match="shoulder_flexor.*r_shoulder_elev"):
        d.moment_arms(SEED_Q)


def test_plan_with_the_device_is_sound(arm26: pmfc.Model, orthosis4: Device) -> None:
    tau = arm26.joint_torques(SEED_Q, hand_force=[0.0, -19.8, 0.0])
    plan = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.9}, device=orthosis4)
    assert plan.status == "feasible" and plan.verify().ok
    E = orthosis4.moment_arms(SEED_Q)
    assert np.max(np.abs(E @ plan.device_forces - plan.tau_assist)) <= 1e-9
    lo, hi = orthosis4.force_limits(SEED_Q)
    assert np.all(plan.device_forces >= lo - 1e-9) and np.all(plan.device_forces <= hi + 1e-9)
    assert plan.pressures is not None
    assert np.all((plan.pressures >= 0) & (plan.pressures <= 0.4e6))
    np.testing.assert_allclose(orthosis4.forces(SEED_Q, plan.pressures), plan.device_forces, atol=1e-9)
    est = pmfc.estimate(arm26, SEED_Q, plan.tau_human)
    np.testing.assert_allclose(est.forces, plan.forces, atol=1e-6 * arm26.fmax.max())
    assert est.forces[arm26.muscle_index("BIClong")] == pytest.approx(0.9 * plan.nominal.forces[3], rel=1e-6)


def test_a_target_beyond_the_device_is_infeasible_with_its_limits(arm26: pmfc.Model, orthosis4: Device) -> None:
    tau = arm26.joint_torques(SEED_Q, hand_force=[0.0, -19.8, 0.0])
    plan = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.5}, device=orthosis4)
    assert plan.status == "infeasible"
    text = " ".join(plan.reasons)
    assert "device force limits at this posture" in text and "elbow_flexor" in text
    assert "limits hit" in text
    # Ideal assist makes it; the pneumatic device's 60 N does not.
    assert pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.5}).feasible
    near = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.5}, device=orthosis4, relax=True)
    assert near.status == "relaxed" and near.verify().ok
    lo, hi = orthosis4.force_limits(SEED_Q)
    assert np.all(near.device_forces >= lo - 1e-9) and np.all(near.device_forces <= hi + 1e-9)
    achieved = near.targets[0].achieved / near.targets[0].nominal
    assert 0.5 < achieved < 1.0  # as far as the device's limits let it go
    # A ratio the device can just make is feasible, and the nearest plan could not do better.
    assert pmfc.plan(arm26, SEED_Q, tau, {"BIClong": achieved + 1e-3}, device=orthosis4).feasible
    assert not pmfc.plan(arm26, SEED_Q, tau, {"BIClong": achieved - 1e-3}, device=orthosis4).feasible


def test_unactuated_joints_get_exactly_zero_assist(arm26: pmfc.Model, orthosis4: Device) -> None:
    elbow = Device(orthosis4.pams[2:], arm26, coordinates=["r_elbow_flex"], name="elbow_pair")
    tau = arm26.joint_torques(SEED_Q, hand_force=[0.0, -19.8, 0.0])
    plan = pmfc.plan(arm26, SEED_Q, tau, {"TRIlat": 1.05}, device=elbow)
    assert plan.status == "feasible" and plan.verify().ok
    assert plan.tau_assist[0] == 0.0
    assert plan.actuators == ("elbow_flexor", "elbow_extensor")


def test_an_overstretched_actuator_makes_the_posture_unusable(arm26: pmfc.Model, orthosis4: Device) -> None:
    stretched = Device([PneumaticMuscle("tight", orthosis4.pams[3].bodies, orthosis4.pams[3].points,
                                        (0.20, 0.15))], arm26, name="tight")
    lo, hi = stretched.force_limits(SEED_Q)  # 23 cm long, free at 20 cm: 190 N at 0 Pa
    assert lo[0] > hi[0] == 60.0
    plan = pmfc.plan(arm26, SEED_Q, arm26.joint_torques(SEED_Q), {"TRIlat": 1.0}, device=stretched)
    assert plan.status == "infeasible"
    assert any("cannot be used at this posture" in r and "tight" in r for r in plan.reasons)


def test_device_posture_needs_the_device_coordinates(arm26: pmfc.Model, ding2008: Device) -> None:
    with pytest.raises(ValueError, match="needs coordinate 'elv_angle', which the model does not have"):
        ding2008.torque_set(arm26, SEED_Q)


def test_a_device_on_its_own_skeleton(arm26: pmfc.Model) -> None:
    """A ``skeleton`` block instead of ``model``: the device's own frame (a hinge about +z here)."""
    def body(name: str, parent: str, coordinate: str | None, translation: list[float]) -> dict:
        return {"name": name, "parent": parent, "joint": "revolute" if coordinate else "fixed",
                **({"coordinate": coordinate, "axis": [0, 0, 1]} if coordinate else {}),
                "translation": translation, "mass": 0.0, "com": [0.0, 0.0, 0.0], "inertia": np.zeros((3, 3)).tolist()}

    doc = {"format": "pmfc-device", "version": 1, "name": "hinge",
           "skeleton": {"coordinates": [{"name": "r_elbow_flex", "range": [0.0, 2.0]}],
                        "bodies": [body("upper", "ground", None, [0.0, 0.0, 0.0]),
                                   body("fore", "upper", "r_elbow_flex", [0.0, -0.3, 0.0])]},
           "actuators": [{"name": "flexor", "path": [{"body": "upper", "point": [0.03, -0.1, 0.0]},
                                                     {"body": "fore", "point": [0.03, -0.05, 0.0]}],
                          "free_length": [0.25, 0.15]}]}
    d = device_from_dict(doc, "hinge.json")
    assert d.model is None and d.kinematic_coordinates == ("r_elbow_flex",)
    # At 90° the line runs from (0.03, 0.2) to (0.05, 0.03) about the hinge: E = |x1 y2 - x2 y1| / l
    E = d.moment_arms([np.pi / 2])[0, 0]
    assert E == pytest.approx(abs(0.03 * 0.03 - 0.05 * 0.2) / np.hypot(0.02, 0.17), rel=1e-9)
    ts = d.torque_set(arm26, SEED_Q)  # matched to the model's coordinates by name
    assert ts.E[1, 0] == pytest.approx(E, rel=1e-12) and ts.E[0, 0] == 0.0


def test_device_file_errors_name_the_field(arm26: pmfc.Model, orthosis4: Device) -> None:
    doc = device_to_dict(orthosis4)
    again = device_from_dict(doc, "x.json")
    np.testing.assert_array_equal(again.moment_arms(SEED_Q), orthosis4.moment_arms(SEED_Q))
    bad = json.loads(json.dumps(doc))
    bad["actuators"][1]["free_length"] = [0.2, 0.3]
    with pytest.raises(ModelFileError, match=r"actuators\[1\].*0 < l_P < l_0"):
        device_from_dict(bad, "x.json")
    bad = json.loads(json.dumps(doc))
    bad["actuators"][0]["path"] = bad["actuators"][0]["path"][:1]
    with pytest.raises(ModelFileError, match=r"actuators\[0\].path.*two points"):
        device_from_dict(bad, "x.json")
    bad = json.loads(json.dumps(doc))
    bad["actuators"][2]["path"][0]["body"] = "r_humerous"
    with pytest.raises(ModelFileError, match=r"actuators\[2\].path\[0\].body.*did you mean 'r_humerus'"):
        device_from_dict(bad, "x.json")
    bad = json.loads(json.dumps(doc))
    bad["actuators"][1]["stifness"] = 1.0
    with pytest.raises(ModelFileError, match=r"actuators\[1\].stifness.*did you mean 'stiffness'"):
        device_from_dict(bad, "x.json")
    bad = json.loads(json.dumps(doc))
    bad["coordinates"] = ["r_elbow_flx"]
    with pytest.raises(ModelFileError, match=r"coordinates\[0\].*r_elbow_flx"):
        device_from_dict(bad, "x.json")
    bad = json.loads(json.dumps(doc))
    bad["defaults"] = {"stifness": 1.0}
    with pytest.raises(ModelFileError, match="defaults.stifness"):
        device_from_dict(bad, "x.json")


def test_bad_inputs_are_named(orthosis4: Device) -> None:
    with pytest.raises(ValueError, match="r_elbow_flex"):
        orthosis4.lengths([0.0, np.nan])
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        orthosis4.lengths([0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="objective"):
        orthosis4.distribute(SEED_Q, [0.0, 0.0], objective="cheap")
    with pytest.raises(ValueError, match="free_length"):
        PneumaticMuscle("x", ("base", "r_humerus"), [[0, 0, 0], [0, -0.1, 0]], (0.1, 0.2))


def test_idle_actuators_are_commanded_vented(arm26: pmfc.Model, orthosis4: Device) -> None:
    """A plan that needs no assist (targets at their nominal force) commands 0 Pa everywhere."""
    tau = arm26.joint_torques(SEED_Q, hand_force=[0.0, -5.0, 0.0])
    plan = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 1.0}, device=orthosis4)
    assert plan.feasible and plan.pressures is not None
    np.testing.assert_array_equal(plan.pressures, 0.0)
    q = np.array([0.8978, 0.8547])  # a split whose idle actuator came out at 3e-15 N
    for objective in ("effort", "pressure"):
        p = orthosis4.distribute(q, [1.3993, 0.9927], objective=objective)
        P = orthosis4.pressures(q, p)
        assert np.all((p > 1e-9) | (P == 0.0)), (p, P)


def test_plan_forces_are_the_devices_least_effort_split(arm26: pmfc.Model, orthosis4: Device) -> None:
    tau = arm26.joint_torques(SEED_Q, hand_force=[0.0, -19.8, 0.0])
    from scipy.optimize import minimize

    plan = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.95}, device=orthosis4)
    ts = orthosis4.torque_limits(SEED_Q)
    ref = minimize(lambda x: float(np.sum((x / 60.0) ** 2)), np.full(4, 30.0), method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda x: ts.E @ x - plan.tau_assist}],
                   bounds=list(zip(ts.lower, ts.upper, strict=True)), options={"ftol": 1e-14, "maxiter": 500})
    assert ref.success
    assert np.sum((plan.device_forces / 60.0) ** 2) <= ref.fun + 1e-9  # least effort, checked independently
    infeasible = pmfc.plan(arm26, SEED_Q, tau, {"BIClong": 0.5}, device=orthosis4)
    assert infeasible.status == "infeasible" and infeasible.pressures is None  # no commands for a non-plan


def test_distribute_at_an_unusable_posture_says_so(arm26: pmfc.Model, orthosis4: Device) -> None:
    tight = Device([PneumaticMuscle("tight", orthosis4.pams[3].bodies, orthosis4.pams[3].points, (0.20, 0.15))],
                   arm26, name="tight")
    with pytest.raises(DeviceTorqueError, match="cannot be used at this posture.*tight"):
        tight.distribute(SEED_Q, [0.0, 0.0])
    with pytest.raises(ValueError, match="preload"):
        orthosis4.distribute(SEED_Q, [0.0, 0.0], preload=-1.0)


def test_limits_outside_the_working_range_say_so(orthosis4: Device) -> None:
    assert orthosis4.working_range == {"r_shoulder_elev": pytest.approx((0.0, np.pi / 2), abs=1e-6),
                                       "r_elbow_flex": pytest.approx(np.radians([20.0, 110.0]), abs=1e-6)}
    inside = orthosis4.torque_limits(SEED_Q).notes
    assert not any("working range" in n for n in inside)
    outside = orthosis4.torque_limits(np.radians([0.0, 0.0])).notes  # elbow straight: flexor over-stretched
    assert "outside the device's working range: r_elbow_flex 0° not in [20°, 110°]" in outside[2]


def test_device_kinematics_are_safe_to_use_from_several_threads():
    """Threads (a sweep on a thread pool or dask's threaded workers) once shared Pinocchio's
    scratch data: a thread switch between a forward-kinematics call and the read of its
    result gave another posture's actuator lengths (37 of 400 here with a shared buffer)."""
    import sys
    from concurrent.futures import ThreadPoolExecutor

    model, dev = pmfc.load_model("arm26"), pmfc.load_device("orthosis4")
    rng = np.random.default_rng(0)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    Q = lo + (hi - lo) * rng.random((400, model.n_coordinates))

    def work(rows):
        return [dev.lengths(dev.device_posture(model, q)) for q in rows]

    serial = work(Q)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # a switch between any two Python steps
    try:
        with ThreadPoolExecutor(4) as ex:
            threaded = [r for part in ex.map(work, np.array_split(Q, 16)) for r in part]
    finally:
        sys.setswitchinterval(interval)
    assert sum(not np.array_equal(a, b) for a, b in zip(serial, threaded, strict=True)) == 0


# -- strict reading: unknown fields and bools ------------------------------------------------
def _device_error(orthosis4: Device, edit) -> ModelFileError:
    doc = json.loads(json.dumps(device_to_dict(orthosis4)))
    edit(doc)
    with pytest.raises(ModelFileError) as info:
        device_from_dict(doc, "dev.json")
    assert "dev.json" in str(info.value)
    return info.value


def test_unknown_top_level_field_names_the_close_one(orthosis4: Device) -> None:
    err = _device_error(orthosis4, lambda d: d.__setitem__("modle", "arm26"))
    assert err.field == "modle" and "unknown field; did you mean 'model'?" in str(err)


@pytest.mark.parametrize(
    "edit, field, close",
    [
        (lambda d: d["actuators"][0]["path"][1].__setitem__("pont", [0.0, 0.0, 0.0]), "actuators[0].path[1].pont",
         "'point'"),
        (lambda d: d["actuators"][3].__setitem__("force_mx", 50.0), "actuators[3].force_mx", "'force_max'"),
        (lambda d: d.__setitem__("defaults", {"pressure_mx": 3e5}), "defaults.pressure_mx", "'pressure_max'"),
    ],
)
def test_unknown_nested_field_names_the_close_one(orthosis4: Device, edit, field, close) -> None:
    err = _device_error(orthosis4, edit)
    assert err.field == field and f"unknown field; did you mean {close}" in str(err)


def test_unknown_field_in_own_skeleton_block() -> None:
    doc = {"format": "pmfc-device", "version": 1, "name": "hinge",
           "skeleton": {"coordinates": [{"name": "q", "range": [-1.0, 2.0]}],
                        "bodies": [{"name": "fore", "parent": "ground", "joint": "revolute", "coordinate": "q",
                                    "axis": [0, 0, 1], "translation": [0, 0, 0], "mass": 0.0, "com": [0, 0, 0],
                                    "inertia": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}]},
           "actuators": [{"name": "a", "path": [{"body": "ground", "point": [0.03, 0.2, 0.0]},
                                                {"body": "fore", "point": [0.03, -0.05, 0.0]}],
                          "free_length": [0.25, 0.15]}]}
    assert device_from_dict(doc, "hinge.json").kinematic_coordinates == ("q",)
    for edit, field, close in [
        (lambda d: d["skeleton"]["coordinates"][0].__setitem__("rang", [0, 1]), "skeleton.coordinates[0].rang",
         "'range'"),
        (lambda d: d["skeleton"]["bodies"][0].__setitem__("inerta", 0), "skeleton.bodies[0].inerta", "'inertia'"),
        (lambda d: d["skeleton"].__setitem__("bodys", []), "skeleton.bodys", "'bodies'"),
    ]:
        bad = json.loads(json.dumps(doc))
        edit(bad)
        with pytest.raises(ModelFileError) as info:
            device_from_dict(bad, "hinge.json")
        assert info.value.field == field and f"did you mean {close}" in str(info.value)


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["actuators"][1].__setitem__("force_max", True), "actuators[1].force_max"),
        (lambda d: d.__setitem__("defaults", {"force_max": True}), "defaults.force_max"),
        (lambda d: d["actuators"][0].__setitem__("free_length", [True, 0.1]), "actuators[0].free_length[0]"),
        (lambda d: d["actuators"][0]["path"][0]["point"].__setitem__(2, False), "actuators[0].path[0].point[2]"),
    ],
)
def test_bool_is_not_a_number(orthosis4: Device, edit, field) -> None:
    err = _device_error(orthosis4, edit)
    assert err.field == field and "expected a number, got" in str(err) and "(a boolean)" in str(err)


def test_strings_and_nan_are_not_numbers(orthosis4: Device) -> None:
    err = _device_error(orthosis4, lambda d: d["actuators"][0].__setitem__("stiffness", "6250"))
    assert err.field == "actuators[0].stiffness" and 'got the string "6250"' in str(err)
    err = _device_error(orthosis4, lambda d: d["working_range"].__setitem__("r_elbow_flex", [0.3, float("nan")]))
    assert err.field == "working_range.r_elbow_flex" and "finite" in str(err)
    err = _device_error(orthosis4, lambda d: d.__setitem__("coordinates", [1]))
    assert err.field == "coordinates[0]" and "expected a name (str)" in str(err)


def test_bundled_devices_round_trip_strictly() -> None:
    for name in list_devices():
        dev = load_device(name)
        back = device_from_dict(json.loads(json.dumps(device_to_dict(dev))), f"{name}.json")
        assert back.coordinates == dev.coordinates and back.n_actuators == dev.n_actuators
        q = np.zeros(len(dev.kinematic_coordinates))
        np.testing.assert_array_equal(back.moment_arms(q), dev.moment_arms(q))


def test_linear_device_bounds_are_one_number_or_one_per_actuator():
    E = 0.05 * np.eye(2)
    assert pmfc.LinearDevice(E, 0, 60).force_max.tolist() == [60.0, 60.0]
    assert pmfc.LinearDevice(E, [0, 1], [60, 70]).force_max.tolist() == [60.0, 70.0]
    for lo, hi, name in (([0], [60, 60], "force_min"), ([0, 0, 0], [60, 60], "force_min"),
                         ([[0, 0]], [[60, 60]], "force_min"), (0, [60, 60, 60], "force_max")):
        with pytest.raises(pmfc.PmfcValueError, match=f"{name} must be a number or one per actuator \\(2\\)"):
            pmfc.LinearDevice(E, lo, hi)
    with pytest.raises(pmfc.PmfcTypeError, match="force_max must be a number or 2 numbers"):
        pmfc.LinearDevice(E, 0, "x")
