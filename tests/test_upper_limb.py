"""The bundled upper_limb and arm2d models (no MuJoCo needed: they load from JSON).

The comparison with MuJoCo itself is in ``test_mujoco_import.py``; the comparison with
the OpenSim MoBL reference (``../shared``) is at the end of this file and skips without
it. The seed's scenarios (Ding et al. 2008, Fig. 6/7 and Table II) run at the posture
of ``tests/benchmarks/report_upper_limb.py`` (see its ``SEED_POSTURE_NOTE``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import pmfc
from pmfc import feasibility

COORDINATES = ("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion", "pro_sup", "deviation", "flexion")
MOBL_MUSCLES = (
    "DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ", "PECM1", "PECM2", "PECM3",
    "LAT1", "LAT2", "LAT3", "CORB", "TRIlong", "TRIlat", "TRImed", "ANC", "SUP", "BIClong", "BICshort",
    "BRA", "BRD", "ECRL", "ECRB", "ECU", "FCR", "FCU", "PL", "PT", "PQ", "FDSL", "FDSR", "FDSM", "FDSI",
    "FDPL", "FDPR", "FDPM", "FDPI", "EDCL", "EDCR", "EDCM", "EDCI", "EDM", "EIP", "EPL", "EPB", "FPL", "APL",
)
#: Fig. 6 on upper_limb: upper arm vertical, elbow 90°, forearm pronated (palm down; the
#: wrist extensors, ECU among them, hold the hand), wrist straight. The seed's FCU case
#: runs with the forearm supinated (palm up), where the flexors hold it: with gravity
#: alone no posture loads ECU and FCU together in Crowninshield's optimum.
SEED_POSTURE_DEG = {"elv_angle": 90.0, "shoulder_elv": 0.0, "shoulder_rot": 0.0, "elbow_flexion": 90.0,
                    "pro_sup": 90.0, "deviation": 0.0, "flexion": 0.0}
SUPINATED = {**SEED_POSTURE_DEG, "pro_sup": -90.0}
DUMBBELL = (0.0, -19.8, 0.0)  # [N], the environment's force on the hand, y up


@pytest.fixture(scope="module")
def ul() -> pmfc.Model:
    return pmfc.load_model("upper_limb")


@pytest.fixture(scope="module")
def arm2d() -> pmfc.Model:
    return pmfc.load_model("arm2d")


@pytest.fixture(scope="module")
def seed(ul):
    q = np.radians([SEED_POSTURE_DEG[c] for c in ul.coordinates])
    tau = ul.joint_torques(q, hand_force=DUMBBELL)
    return q, tau, pmfc.estimate(ul, q, tau)


def _random(model, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    return lo + (hi - lo) * rng.random((n, model.n_coordinates))


# -- structure ------------------------------------------------------------------------------
def test_coordinates_muscles_and_provenance(ul):
    assert ul.coordinates == COORDINATES
    assert ul.muscles == MOBL_MUSCLES
    assert "upper_limb" in pmfc.list_models() and "arm2d" in pmfc.list_models()
    np.testing.assert_allclose(ul.gravity, [0.0, -9.81, 0.0])
    np.testing.assert_allclose(ul.ranges[COORDINATES.index("deviation")], [-0.17453293, 0.43633231])
    np.testing.assert_allclose(ul.ranges[COORDINATES.index("elbow_flexion")], [0.0, 2.269], atol=1e-3)
    md = ul.metadata
    assert md["license"] == "Apache-2.0" and "Holzbaur" in md["attribution"] and "MoBL" in md["attribution"]
    assert {"deviation", "SUPSP", "INFSP, TMIN, TMAJ"} <= set(md["corrections"])
    fmax = dict(zip(ul.muscles, ul.fmax, strict=True))
    assert fmax["SUPSP"] == pytest.approx(496.738, abs=1e-3)
    assert (fmax["INFSP"], fmax["TMIN"], fmax["TMAJ"]) == pytest.approx((1075.355, 269.5, 144.0), abs=1e-3)
    np.testing.assert_allclose(ul.pcsa * pmfc.SPECIFIC_TENSION, ul.fmax)
    # the girdle follows the elevation; shoulder1_r2 undoes the plane of elevation
    couplings = ul.skeleton_spec.couplings
    assert len(couplings) == 11
    assert {f.coordinate for f in couplings.values()} == {"shoulder_elv", "elv_angle"}
    assert couplings["shoulder1_r2"].coordinate == "elv_angle"
    assert md["accuracy_vs_mujoco"]["gravity_torque_Nm"]["max"] < 1e-9


def test_moment_arms_are_minus_length_derivatives(ul):
    Q = _random(ul, 40, seed=3)
    A = ul.moment_arms(Q)
    h = 1e-6
    for i in range(ul.n_coordinates):
        dq = np.zeros(ul.n_coordinates)
        dq[i] = h
        Qp = np.clip(Q + dq, ul.ranges[:, 0], ul.ranges[:, 1])
        Qm = np.clip(Q - dq, ul.ranges[:, 0], ul.ranges[:, 1])
        fd = -(ul.muscle_lengths(Qp) - ul.muscle_lengths(Qm)) / (Qp[:, i] - Qm[:, i])[:, None]
        np.testing.assert_allclose(A[:, i], fd, atol=1e-7)
    # muscles that do not cross a joint have no moment arm about it
    bra = ul.muscle_index("BRA")
    np.testing.assert_array_equal(A[:, [0, 1, 2, 4, 5, 6], bra], 0.0)
    assert np.all(A[:, ul.coordinate_index("elbow_flexion"), bra] > 0)  # a flexor everywhere


def test_signs_follow_mobl(ul):
    q = np.radians([90, 30, 0, 90, 0, 5, 0])
    A = ul.moment_arms(q)
    i = {c: ul.coordinate_index(c) for c in COORDINATES}
    a = {m: A[:, ul.muscle_index(m)] for m in ("ECU", "FCU", "ECRL", "APL", "PT", "SUP", "BRA", "TRIlong", "FCR")}
    assert a["ECU"][i["deviation"]] > 0 and a["FCU"][i["deviation"]] > 0  # ulnar deviators (sign corrected)
    assert a["ECRL"][i["deviation"]] < 0 and a["APL"][i["deviation"]] < 0  # radial deviators
    assert a["FCU"][i["flexion"]] > 0 and a["FCR"][i["flexion"]] > 0 and a["ECRL"][i["flexion"]] < 0
    assert a["PT"][i["pro_sup"]] > 0 and a["SUP"][i["pro_sup"]] < 0  # pronation positive
    assert a["BRA"][i["elbow_flexion"]] > 0 and a["TRIlong"][i["elbow_flexion"]] < 0


def test_dynamics_and_hand(ul, seed):
    q, tau, _ = seed
    tau0 = ul.joint_torques(q)
    e = ul.coordinate_index("elbow_flexion")
    s = ul.coordinate_index("shoulder_elv")
    # the dumbbell adds about 19.8 N x the forearm lever (elbow 90°, forearm forward)
    lever = ul.hand_position(q)[0] - ul.skeleton.marker_position("Elbow_Lateral_marker_r", q)[0]
    assert tau[e] - tau0[e] == pytest.approx(19.8 * abs(lever), rel=0.15)
    assert tau[e] > tau0[e] > 0 and tau[s] > tau0[s] > 0
    # the hand is in front of the shoulder, below it, at elbow 90°
    hand, shoulder = ul.hand_position(q), ul.skeleton.marker_position("Shoulder_marker_r", q)
    assert hand[0] - shoulder[0] > 0.25 and hand[1] < shoulder[1] - 0.2
    # torques are the Pinocchio dynamics projected through the couplings: consistent
    qd = np.full(7, 0.3)
    qdd = np.full(7, -0.5)
    sk = ul.skeleton
    np.testing.assert_allclose(ul.joint_torques(q, qd, qdd), sk.mass_matrix(q) @ qdd + sk.nonlinear_effects(q, qd),
                               atol=1e-10)


# -- the seed's scenarios --------------------------------------------------------------------
SCENARIOS = {
    "BRA x0.5": {"BRA": 0.5},
    "A": {"BRA": 1.0, "BRD": 1.0, "ECU": 0.5},
    "B": {"BRA": 1.0, "BRD": 1.0, "ECU": 1.3},
    "C": {"BRA": 0.5, "BRD": 0.5, "ECU": 1.0},
    "D": {"BRA": 0.5, "BRD": 0.5, "ECU": 0.5},
    "E": {"BRA": 0.5, "BRD": 0.5, "ECU": 1.3},
}
TRIPLE = {"BRA": 0.5, "BRD": 0.5, "FCU": 1.3}
#: Directions of change of non-target muscles (+1 up, -1 down) held by the plans, and the
#: sign of the device torque at a joint (+1 assist in the positive sense).
DIRECTIONS = {
    # With the shoulder muscles' paths MuJoCo's own (geometric), INFSP, TRIlong and the
    # pectoralis take up BIClong's share at the shoulder (with the earlier fits, which
    # missed TRIlong's shoulder moment arms by 9 and 14 mm here, DELT1 or SUBSC did).
    "BRA x0.5": ({"BIClong": -1, "BICshort": -1, "BRD": -1, "INFSP": -1, "TRIlong": +1, "PECM2": +1},
                 {"elbow_flexion": +1}),
    "A": ({"ECRL": +1, "EDCL": -1}, {"deviation": +1}),
    "B": ({"ECRL": -1, "EDCL": +1}, {"deviation": -1}),
    "C": ({"BIClong": -1, "BICshort": -1}, {"elbow_flexion": +1}),
    "D": ({"BIClong": -1, "ECRL": +1}, {"elbow_flexion": +1, "deviation": +1}),
    "E": ({"BIClong": -1, "ECRL": -1}, {"elbow_flexion": +1, "deviation": -1}),
}


def _posture(model, deg):
    q = np.radians([deg[c] for c in model.coordinates])
    tau = model.joint_torques(q, hand_force=DUMBBELL)
    return q, tau, pmfc.estimate(model, q, tau)


def test_seed_posture_nominal_forces(ul, seed):
    q, tau, est = seed
    assert est.kkt.ok
    f = dict(zip(ul.muscles, est.forces, strict=True))
    for m in ("BRA", "BRD", "ECU"):  # Table II's target muscles carry load (their ratios are defined)
        assert f[m] > 5.0, (m, f[m])
    assert f["FCU"] == 0.0 and f["DELT1"] > 100.0
    np.testing.assert_allclose(ul.moment_arms(q) @ est.forces, tau, atol=1e-8)
    _, _, sup = _posture(ul, SUPINATED)
    fs = dict(zip(ul.muscles, sup.forces, strict=True))
    assert fs["FCU"] > 5.0 and fs["ECU"] == 0.0  # palm up: the flexors hold the hand


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_seed_scenarios_feasible_with_ideal_device(ul, seed, name):
    q, tau, est = seed
    targets = SCENARIOS[name]
    plan = pmfc.plan(ul, q, tau, targets)
    assert plan.status == "feasible", plan.reasons  # as the paper reports on its 13-joint model
    assert plan.verify().ok
    f0 = est.forces
    for m, ratio in targets.items():
        j = ul.muscle_index(m)
        assert plan.forces[j] == pytest.approx(ratio * f0[j], rel=1e-6, abs=1e-6)
    np.testing.assert_allclose(plan.tau_human + plan.tau_assist, tau, atol=1e-8)
    up, joints = DIRECTIONS[name]
    for m, sign in up.items():
        j = ul.muscle_index(m)
        assert np.sign(plan.forces[j] - f0[j]) == sign, (m, f0[j], plan.forces[j])
        assert abs(plan.forces[j] - f0[j]) > 0.05 * f0[j]
    for c, sign in joints.items():
        assert np.sign(plan.tau_assist[ul.coordinate_index(c)]) == sign, (c, plan.tau_assist)


def test_seed_triple_with_fcu(ul, seed):
    q, tau, _ = seed
    with pytest.raises(pmfc.targets.TargetError, match="'FCU' carries no force"):
        pmfc.plan(ul, q, tau, TRIPLE)  # palm down: FCU is idle, a ratio of it is undefined
    q, tau, est = _posture(ul, SUPINATED)
    plan = pmfc.plan(ul, q, tau, TRIPLE)
    assert plan.status == "feasible" and plan.verify().ok
    for m, ratio in TRIPLE.items():
        assert plan.forces[ul.muscle_index(m)] == pytest.approx(ratio * est.forces[ul.muscle_index(m)], rel=1e-6)
    for m in ("BIClong", "PT"):
        j = ul.muscle_index(m)
        assert plan.forces[j] < 0.95 * est.forces[j]
    assert plan.tau_assist[ul.coordinate_index("elbow_flexion")] > 0


# -- the seed's scenarios with the bundled ding2008 ------------------------------------------
#: Each ding2008 actuator's intended DoFs with the sign of its moment arm about them, and
#: the MoBL muscle that pulls the same way at the seed posture.
DING_ROLES = {
    "elbow_flexor": ({"elbow_flexion": +1}, "BRA"),
    "elbow_extensor": ({"elbow_flexion": -1}, "TRIlong"),
    "pronator": ({"pro_sup": +1}, "PQ"),
    "supinator": ({"pro_sup": -1}, "SUP"),
    "wrist_palmar_radial": ({"flexion": +1, "deviation": -1}, "FCR"),
    "wrist_palmar_ulnar": ({"flexion": +1, "deviation": +1}, "FCU"),
    "wrist_dorsal_radial": ({"flexion": -1, "deviation": -1}, "ECRL"),
    "wrist_dorsal_ulnar": ({"flexion": -1, "deviation": +1}, "ECU"),
}
#: Verdicts with ding2008 (measured; see the README) and the sign of its elbow assist.
DING_SCENARIOS = {
    ("palm down", "BRA x0.5"): (SCENARIOS["BRA x0.5"], "feasible", +1),
    **{("palm down", n): (SCENARIOS[n], "feasible", sign) for n, sign in
       (("A", -1), ("B", +1), ("C", +1), ("D", +1), ("E", +1))},
    ("palm up", "BRA x0.5"): (SCENARIOS["BRA x0.5"], "feasible", +1),
    ("palm up", "BRA x0.5, BRD x0.5, FCU x1.3"): (TRIPLE, "feasible", +1),
}
PALMS = {"palm down": SEED_POSTURE_DEG, "palm up": SUPINATED}


@pytest.fixture(scope="module")
def ding() -> pmfc.Device:
    return pmfc.load_device("ding2008")


def _segment_lines(ul) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World end points of each cuffed segment's long axis at q = 0 (elbow straight, forearm neutral)."""
    names = ["humerus_r", "ulna_r", "lunate_r", "3proxph_r"]
    pos, _ = ul.skeleton.point_kinematics(np.zeros(7), names, np.zeros((4, 3)))
    shoulder, elbow, wrist, mcp = pos
    return {"humerus_r": (shoulder, elbow), "ulna_r": (elbow, wrist), "radius_r": (elbow, wrist),
            "thirdmc_r": (wrist, mcp)}


def test_ding2008_is_fitted_to_upper_limb(ul, ding, seed):
    assert ding.model == "upper_limb" and ding.kinematic_coordinates == ul.coordinates
    assert ding.coordinates == ("elbow_flexion", "pro_sup", "deviation", "flexion")
    assert set(ding.actuators) == set(DING_ROLES)
    q = seed[0]
    E, A = ding.moment_arms(q), ul.moment_arms(q)
    for k, a in enumerate(ding.actuators):
        roles, muscle = DING_ROLES[a]
        for c in ul.coordinates:
            e = E[ul.coordinate_index(c), k]
            if c in roles:  # the intended sense, at least 4 mm, as its muscle counterpart's
                assert roles[c] * e > 0.004, (a, c, e)
                assert np.sign(A[ul.coordinate_index(c), ul.muscle_index(muscle)]) == roles[c], (a, muscle, c)
            else:
                assert abs(e) < 1e-12, (a, c, e)
    # the same senses everywhere in the working range (the coordinates it does not act on at the seed)
    rng = np.random.default_rng(11)
    Q = np.tile(q, (60, 1))
    for c, (lo, hi) in ding.working_range.items():
        Q[:, ul.coordinate_index(c)] = lo + (hi - lo) * rng.random(60)
    EQ = ding.moment_arms(Q)
    for k, a in enumerate(ding.actuators):
        for c, sign in DING_ROLES[a][0].items():
            assert np.all(sign * EQ[:, ul.coordinate_index(c), k] > 0), (a, c)
    # the cuffs: every path point 2-6 cm from its segment's long axis
    lines = _segment_lines(ul)
    for pam in ding.pams:
        pos, _ = ul.skeleton.point_kinematics(np.zeros(7), pam.bodies, pam.points)
        for b, x in zip(pam.bodies, pos, strict=True):
            s, t = lines[b]
            d = t - s
            off = np.linalg.norm(x - s - (x - s) @ d / (d @ d) * d)
            assert 0.02 <= off <= 0.06, (pam.name, b, off)
    # the seed posture is inside the working range: every actuator can pull 0-60 N there
    ts = ding.torque_set(ul, q)
    np.testing.assert_array_equal(ts.lower, 0.0)
    np.testing.assert_array_equal(ts.upper, 60.0)


@pytest.mark.parametrize("key", list(DING_SCENARIOS), ids=[f"{p}-{n}" for p, n in DING_SCENARIOS])
def test_seed_scenarios_with_ding2008(ul, ding, key):
    palm, _ = key
    targets, verdict, elbow_sign = DING_SCENARIOS[key]
    q, tau, est = _posture(ul, PALMS[palm])
    plan = pmfc.plan(ul, q, tau, targets, device=ding)
    assert plan.status == verdict, plan.reasons
    assert plan.verify().ok
    for m, ratio in targets.items():
        j = ul.muscle_index(m)
        assert plan.forces[j] == pytest.approx(ratio * est.forces[j], rel=1e-6)
    shoulder = [ul.coordinate_index(c) for c in ("elv_angle", "shoulder_elv", "shoulder_rot")]
    assert np.all(plan.tau_assist[shoulder] == 0.0)  # the device has no shoulder actuators
    E = ding.moment_arms(q)
    np.testing.assert_allclose(E @ plan.device_forces, plan.tau_assist, atol=1e-9)
    assert np.all((plan.device_forces >= -1e-9) & (plan.device_forces <= 60.0 + 1e-9))
    assert plan.pressures is not None and np.all((plan.pressures >= 0) & (plan.pressures <= 0.4e6))
    assert np.sign(plan.tau_assist[ul.coordinate_index("elbow_flexion")]) == elbow_sign


def test_the_elbow_flexors_lever_sets_table_ii_c_to_e(ul, ding, seed):
    """C-E need ~2.9 N·m from the elbow flexor (README): at 45 N (2.5 N·m) they are infeasible."""
    q, tau, _ = seed
    ts = ding.torque_set(ul, q)
    k = ding.actuators.index("elbow_flexor")
    assert 60.0 * ts.E[ul.coordinate_index("elbow_flexion"), k] > 3.2  # [N·m]
    upper = ts.upper.copy()
    upper[k] = 45.0
    weaker = pmfc.LinearDevice(ts.E, ts.lower, upper, actuators=ts.actuators)
    for name in ("C", "D", "E"):
        plan = pmfc.plan(ul, q, tau, SCENARIOS[name], device=weaker)
        assert plan.status == "infeasible", name
        assert any("elbow_flexor at upper bound" in r for r in plan.reasons), plan.reasons
        assert pmfc.plan(ul, q, tau, SCENARIOS[name], device=ding).feasible


@pytest.mark.parametrize("rating", [50.80, 50.84])
def test_ratings_at_the_verdicts_boundary_are_decided(ul, ding, seed, rating, monkeypatch):
    """Just below D's least flexor rating (50.86 N, README): both searches decide, alike.

    Measured (on the earlier fit of upper_limb, whose boundary was at 52.15 N) before exact
    boxes were pruned on their pattern's LP and pattern-search nodes no solver decides were
    split: the torque search was undecided after 5,000 boxes and the pattern search raised
    after 11 s.
    """
    q, tau, _ = seed
    ts = ding.torque_set(ul, q)
    upper = ts.upper.copy()
    upper[ding.actuators.index("elbow_flexor")] = rating
    device = pmfc.LinearDevice(ts.E, ts.lower, upper, actuators=ts.actuators)
    plan = pmfc.plan(ul, q, tau, SCENARIOS["D"], device=device)
    assert plan.certificate.get("proof") == "torque boxes" or plan.feasible
    with monkeypatch.context() as mp:  # the pattern search alone
        mp.setattr(feasibility, "decide", lambda *a, **k: feasibility.Decision("undecided", None, 0, 0))
        alone = pmfc.plan(ul, q, tau, SCENARIOS["D"], device=device)
    assert alone.status == plan.status


def test_ding2008_palm_up_is_outside_its_pronation_range(ul, ding):
    """Palm up the pair's straight lines have crossed the pro_sup axis: neutral's lengths, roles swapped."""
    lo, hi = ding.working_range["pro_sup"]
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((0.0, 90.0), abs=1e-3)
    up = np.radians([SUPINATED[c] for c in ul.coordinates])
    neutral = np.radians([{**SUPINATED, "pro_sup": 0.0}[c] for c in ul.coordinates])
    k = [ding.actuators.index("pronator"), ding.actuators.index("supinator")]
    np.testing.assert_allclose(ding.lengths(up)[k], ding.lengths(neutral)[k], atol=1e-5)
    e_up = ding.moment_arms(up)[ul.coordinate_index("pro_sup"), k]
    e_neutral = ding.moment_arms(neutral)[ul.coordinate_index("pro_sup"), k]
    assert e_up[0] < 0 < e_up[1] and e_neutral[1] < 0 < e_neutral[0]
    np.testing.assert_allclose(e_up, -e_neutral, atol=1e-4)


# -- arm2d -------------------------------------------------------------------------------------
def test_arm2d_is_the_sagittal_reduction(ul, arm2d):
    assert arm2d.coordinates == ("shoulder_elv", "elbow_flexion")
    for m in ("DELT1", "PECM1", "DELT3", "BIClong", "BICshort", "BRA", "TRIlong", "TRIlat"):
        assert m in arm2d.muscles
    held = {"elv_angle": math.pi / 2, "shoulder_rot": 0.0, "pro_sup": 0.0, "deviation": 0.0, "flexion": 0.0}
    assert arm2d.metadata["reduced"]["fixed"] == pytest.approx(held)
    same = ul.reduce(["shoulder_elv", "elbow_flexion"], held, name="arm2d")
    assert same.muscles == arm2d.muscles
    Q2 = _random(arm2d, 30, seed=5)
    Q7 = np.zeros((30, 7))
    Q7[:, 0] = math.pi / 2
    Q7[:, [1, 3]] = Q2
    keep = [ul.muscle_index(m) for m in arm2d.muscles]
    np.testing.assert_allclose(arm2d.moment_arms(Q2), ul.moment_arms(Q7)[:, [1, 3]][:, :, keep], atol=1e-12)
    np.testing.assert_allclose(arm2d.muscle_lengths(Q2), ul.muscle_lengths(Q7)[:, keep], atol=1e-12)
    np.testing.assert_allclose(arm2d.joint_torques(Q2, hand_force=DUMBBELL),
                               ul.joint_torques(Q7, hand_force=DUMBBELL)[:, [1, 3]], atol=1e-10)


def test_arm2d_fits_the_odemis_orthosis(arm2d):
    # shoulder flexion and elbow flexion turn about the orthosis' axis +z (y-up world)
    att = pmfc.load_orthosis("odemis2018").attach(arm2d)
    assert att.coordinates == ("shoulder_elv", "elbow_flexion")
    assert np.all(np.degrees(att.axis_misalignment) < 6.0)
    # positive shoulder_elv raises the hand forward; positive elbow flexion raises it too
    q = np.array([0.2, 0.5])
    h = 1e-3
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = h
        assert arm2d.hand_position(q + dq)[1] > arm2d.hand_position(q)[1]


# -- the OpenSim MoBL reference (../shared) -----------------------------------------------------
@pytest.fixture(scope="module")
def mobl(shared_models):
    return json.loads((shared_models / "MOBL_ARMS_fixed_41_moment_arms.json").read_text())


def test_compared_with_opensim_mobl(ul, mobl):
    # The MyoArm is not MoBL (its paths were re-made in MuJoCo); this only holds the
    # comparison of the README: most moment arms agree in sign, elbow and wrist closely.
    assert tuple(mobl["independent_coordinates"]) == ul.coordinates
    assert tuple(mobl["muscle_names"]) == ul.muscles
    Q = np.array([p["q_independent"] for p in mobl["postures"]])
    inside = np.all((Q >= ul.ranges[:, 0] - 1e-9) & (Q <= ul.ranges[:, 1] + 1e-9), axis=1)
    assert inside.sum() >= 8
    want = np.array([p["moment_arms_ldot"] for p in mobl["postures"]])[inside]
    got = ul.moment_arms(Q[inside])
    for c, min_agree in (("elbow_flexion", 0.9), ("pro_sup", 0.8), ("flexion", 0.85), ("deviation", 0.7),
                         ("shoulder_elv", 0.7)):
        i = ul.coordinate_index(c)
        sel = (np.abs(got[:, i]) > 2e-3) | (np.abs(want[:, i]) > 2e-3)
        agree = np.mean(np.sign(got[:, i][sel]) == np.sign(want[:, i][sel]))
        assert agree >= min_agree, (c, agree)
