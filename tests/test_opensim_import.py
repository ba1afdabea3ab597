"""pmfc.io.opensim and ``pmfc import-osim`` (need the opensim package and ../shared)."""

from __future__ import annotations

import numpy as np
import pytest

osim = pytest.importorskip(
    "opensim", reason="the OpenSim importer tests need the 'opensim' package (pip install 'pmfc[opensim]')"
)

import pmfc  # noqa: E402
from pmfc.cli import main  # noqa: E402
from pmfc.io import opensim as po  # noqa: E402

pytestmark = pytest.mark.opensim

FAST = {"max_degree": 4, "samples": 100, "holdout": 50}


@pytest.fixture(scope="module")
def imported(shared_models) -> pmfc.Model:
    """arm26.osim imported with the default settings (what make_arm26.py uses)."""
    return po.load(shared_models / "arm26.osim", name="arm26")


def _random_postures(model: pmfc.Model, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    return lo + (hi - lo) * rng.random((n, model.n_coordinates))


# -- arm26 ----------------------------------------------------------------------------
def test_import_reproduces_bundled_arm26(imported):
    bundled = pmfc.load_model("arm26")
    assert imported.coordinates == bundled.coordinates
    assert imported.muscles == bundled.muscles
    np.testing.assert_allclose(imported.ranges, bundled.ranges, rtol=0, atol=0)
    np.testing.assert_allclose(imported.fmax, bundled.fmax, rtol=1e-15)
    Q = _random_postures(bundled, 200, seed=3)
    np.testing.assert_allclose(imported.moment_arms(Q), bundled.moment_arms(Q), rtol=0, atol=1e-6)
    np.testing.assert_allclose(imported.muscle_lengths(Q), bundled.muscle_lengths(Q), rtol=0, atol=1e-6)
    qd = np.random.default_rng(4).uniform(-2, 2, Q.shape)
    np.testing.assert_allclose(
        imported.joint_torques(Q, qd, qd, hand_force=(1.0, -19.8, 2.0)),
        bundled.joint_torques(Q, qd, qd, hand_force=(1.0, -19.8, 2.0)),
        rtol=0, atol=1e-9,
    )
    assert imported.metadata["source_sha256"] == bundled.metadata["source_sha256"]


def test_import_matches_opensim_at_random_postures(imported, shared_models):
    # Evaluate OpenSim directly (independently of the importer's sampler).
    m = osim.Model(str(shared_models / "arm26.osim"))
    s = m.initSystem()
    coords = [m.getCoordinateSet().get(c) for c in imported.coordinates]
    muscles = [m.getMuscles().get(n) for n in imported.muscles]
    errs = []
    for q in _random_postures(imported, 30, seed=11):
        for c, v in zip(coords, q, strict=True):
            c.setValue(s, float(v))
        m.realizePosition(s)
        ldot = np.empty((len(coords), len(muscles)))
        for i in range(len(coords)):
            for k, cc in enumerate(coords):
                cc.setSpeedValue(s, 1.0 if k == i else 0.0)
            m.realizeVelocity(s)
            ldot[i] = [-mu.getLengtheningSpeed(s) for mu in muscles]
        errs.append(np.abs(imported.moment_arms(q) - ldot))
    err = np.array(errs)
    # The median entry is far inside 1 mm; the ellipsoid-wrap jumps of TRIlong and
    # BIClong about the shoulder are the only entries that can be worse.
    assert np.median(err) < 1e-4
    shoulder = imported.coordinate_index("r_shoulder_elev")
    wrapped = [imported.muscle_index("TRIlong"), imported.muscle_index("BIClong")]
    mask = np.ones(err.shape[1:], bool)
    mask[shoulder, wrapped] = False
    assert err[:, mask].max() < 1e-3


def test_cli_writes_loadable_file(shared_models, tmp_path, capsys, monkeypatch):
    out = tmp_path / "arm.json"
    args = ["import-osim", str(shared_models / "arm26.osim"), "-o", str(out),
            "--hand-marker", "r_radius_styloid", "--max-degree", "4", "--samples", "100",
            "--holdout", "50"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and "held-out fit errors" in printed
    model = pmfc.Model.from_file(out)
    assert model.coordinates == ("r_shoulder_elev", "r_elbow_flex")
    assert model.metadata["made_by"] == "pmfc.io.opensim"
    assert model.metadata["path_fit"]["settings"]["max_degree"] == 4
    np.testing.assert_allclose(model.hand_position([0.0, 0.0]),
                               pmfc.load_model("arm26").hand_position([0.0, 0.0]), atol=1e-12)
    # Without -o the file goes to the current folder, named after the .osim file.
    monkeypatch.chdir(tmp_path)
    assert main(["import-osim", str(shared_models / "arm26.osim"), "--max-degree", "2",
                 "--samples", "50", "--holdout", "20"]) == 0
    assert (tmp_path / "arm26.json").is_file()


def test_hand_marker_choice(shared_models):
    with pytest.raises(ValueError, match="hand marker 'wrist'.*r_radius_styloid"):
        po.load(shared_models / "arm26.osim", hand_marker="wrist", **FAST)
    m = po.load(shared_models / "arm26.osim", hand_marker="r_humerus_epicondyle", **FAST)
    assert m.metadata["hand_marker"] == "r_humerus_epicondyle"
    assert m.skeleton_spec.hand_body == "r_humerus"


def test_pathactuator_model_with_hand_load_body(shared_models, imported):
    # PathActuators count as muscles (optimal_force = Fmax); the welded hand_load body
    # adds its 19.8 N weight to the inverse dynamics.
    m = po.load(shared_models / "arm26_pathactuators_lb0_hand_load_19p8N.osim", **FAST)
    assert m.muscles == imported.muscles
    np.testing.assert_allclose(m.fmax, imported.fmax, rtol=1e-15)
    assert {v["type"] for v in m.metadata["opensim_muscles"].values()} == {"PathActuator"}
    q = [0.0, np.pi / 2]
    np.testing.assert_allclose(m.joint_torques(q), imported.joint_torques(q, hand_force=(0, -19.8, 0)),
                               rtol=0, atol=1e-9)


# -- MoBL: coordinate couplers, coupled wrist functions, markers ------------------------------
MOBL_MUSCLES = ["BRA", "PT", "DELT2", "ECU"]


@pytest.fixture(scope="module")
def mobl_reference(shared_models):
    import json

    return json.loads((shared_models / "MOBL_ARMS_fixed_41_moment_arms.json").read_text())


@pytest.fixture(scope="module")
def mobl(shared_models):
    """MOBL_ARMS_fixed_41 with four muscles and a coarse fit (OpenSim sampling is slow)."""
    return po.load(shared_models / "MOBL_ARMS_fixed_41.osim", hand_marker="Handle", muscles=MOBL_MUSCLES,
                   samples=300, holdout=40, max_degree=8, jump_tol=None)


def test_mobl_coordinates_couplers_and_markers(mobl, mobl_reference):
    assert mobl.coordinates == tuple(mobl_reference["independent_coordinates"])
    assert mobl.muscles == tuple(MOBL_MUSCLES)
    couplings = mobl.skeleton_spec.couplings
    # 13 couplers, plus the radiocarpal axes that deviation and flexion turn through splines
    assert {"sternoclavicular_r2", "unrothum_r3", "shoulder1_r2", "wrist_hand_r1", "wrist_hand_r3"} <= set(couplings)
    assert couplings["shoulder1_r2"].coordinate == "elv_angle"
    assert "radiocarpal_rotation3" in couplings
    assert {"Handle", "R.Elbow.Lateral"} <= set(mobl.skeleton_spec.markers)
    check = mobl.metadata["skeleton_check"]  # load() raises when these are off
    assert check["max_body_position_error_m"] < 1e-9 and check["max_inverse_dynamics_error_Nm"] < 1e-7
    ref_f = dict(zip(mobl_reference["muscle_names"], mobl_reference["Fmax"], strict=True))
    np.testing.assert_allclose(mobl.fmax, [ref_f[m] for m in MOBL_MUSCLES])


def test_mobl_gravity_and_moment_arms_match_reference(mobl, mobl_reference):
    P = mobl_reference["postures"]
    Q = np.array([p["q_independent"] for p in P])
    inside = np.all((Q >= mobl.ranges[:, 0] - 1e-9) & (Q <= mobl.ranges[:, 1] + 1e-9), axis=1)
    Q = np.clip(Q, mobl.ranges[:, 0], mobl.ranges[:, 1])
    # gravity through the couplers: C^T tau_all (reference computed by OpenSim's ID and dV/dq)
    g = np.array([p["gravity_torque"] for p in P])
    np.testing.assert_allclose(mobl.joint_torques(Q[inside]), g[inside], atol=1e-6)
    # geometric moment arms (-L dot with the coupled coordinates moving), through the fit
    idx = [mobl_reference["muscle_names"].index(m) for m in MOBL_MUSCLES]
    want = np.array([p["moment_arms_ldot"] for p in P])[:, :, idx]
    err = np.abs(mobl.moment_arms(Q) - want)[inside]
    # a coarse fit (300 samples, degree <= 8) of DELT2's wrapped, moving-point path is
    # off by up to ~7 mm; the others within 1.5 mm
    assert np.median(err) < 1e-4
    assert np.percentile(err, 90) < 2e-3
    assert err.max() < 1e-2, np.unravel_index(err.argmax(), err.shape)


def test_mobl_sampler_is_exact_ldot(shared_models, mobl_reference):
    # Without the fit: the importer's sampler reproduces OpenSim's constraint-consistent
    # lengthening speeds at the reference postures (the chain rule through the couplers).
    m = osim.Model(str(shared_models / "MOBL_ARMS_fixed_41.osim"))
    free, _ = po._classify_coordinates(osim, m, "mobl")
    couplers = po._couplers(osim, m, "mobl", {c.name: (c.lower, c.upper) for c in free})
    state = m.initSystem()
    muscles = [mu for mu in po._muscles(osim, m, "mobl")[0] if mu.name in ("PECM3", "FCU", "BIClong")]
    sampler = po._Sampler(m, state, free, muscles, "ldot", couplers)
    P = mobl_reference["postures"][:4]
    Q = np.array([p["q_independent"] for p in P])
    L, A = sampler.sample(Q, list(range(7)), range(len(muscles)))
    idx = [mobl_reference["muscle_names"].index(mu.name) for mu in muscles]
    want = np.array([p["moment_arms_ldot"] for p in P])[:, :, idx]
    np.testing.assert_allclose(A, want, atol=1e-9)
    np.testing.assert_allclose(L, np.array([p["mt_lengths"] for p in P])[:, idx], atol=1e-9)


def test_cli_reports_unsupported_model(tmp_path, capsys):
    path = _synthetic(tmp_path / "ball.osim", variant="ball")
    status = main(["import-osim", str(path), "-o", str(tmp_path / "ball.json")])
    assert status == 1
    err = capsys.readouterr().err
    assert "pmfc import-osim: error:" in err and "BallJoint" in err
    assert not (tmp_path / "ball.json").exists()


def test_missing_file_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.osim"):
        po.load(tmp_path / "nope.osim")


# -- a synthetic model: multi-axis CustomJoint, PinJoint, WeldJoint, locked coordinate ------
def _synthetic(path, *, variant=None):
    m = osim.Model()
    m.setName("synthetic")
    m.setGravity(osim.Vec3(0.3, -9.81, 0.1))
    g = m.getGround()
    b1 = osim.Body("b1", 1.2, osim.Vec3(0.01, -0.1, 0.02), osim.Inertia(0.01, 0.02, 0.015, 0.001, -0.002, 0.0005))
    b2 = osim.Body("b2", 0.8, osim.Vec3(-0.02, -0.12, 0.01), osim.Inertia(0.008, 0.004, 0.009, 0.0, 0.001, 0.0))
    b3 = osim.Body("b3", 0.5, osim.Vec3(0.0, -0.05, 0.03), osim.Inertia(0.002, 0.001, 0.002))
    for b in (b1, b2, b3):
        m.addBody(b)
    if variant == "ball":
        j1 = osim.BallJoint("j1", g, osim.Vec3(0, 1, 0), osim.Vec3(0, 0, 0), b1, osim.Vec3(0, 0, 0),
                            osim.Vec3(0, 0, 0))
    elif variant == "slider":
        j1 = osim.SliderJoint("j1", g, osim.Vec3(0, 1, 0), osim.Vec3(0, 0, 0), b1, osim.Vec3(0, 0, 0),
                              osim.Vec3(0, 0, 0))
    else:
        j1 = osim.PinJoint("j1", g, osim.Vec3(0.0, 1.0, 0.1), osim.Vec3(0.2, -0.1, 0.3),
                           b1, osim.Vec3(0.0, 0.05, 0.0), osim.Vec3(0.1, 0.0, -0.2))
    st = osim.SpatialTransform()

    def axis(k, ax, coord, func):
        ta = st.updTransformAxis(k)
        a = np.asarray(ax, float) / np.linalg.norm(ax)
        ta.setAxis(osim.Vec3(*a))
        if coord:
            names = osim.ArrayStr()
            names.append(coord)
            ta.setCoordinateNames(names)
        ta.set_function(func)

    axis(0, (0.2, 0.3, 0.9), "q2a", osim.LinearFunction(1.0, 0.1))  # intercept
    if variant == "spline":
        spline = osim.SimmSpline()
        for x in np.linspace(-2, 2, 9):
            spline.addPoint(x, 0.5 * x + 0.1 * x * x)
        axis(1, (1.0, 0.2, -0.1), "q2b", spline)
    else:
        axis(1, (1.0, 0.2, -0.1), "q2b", osim.LinearFunction(-1.0, 0.0))  # slope -1, oblique
    axis(2, (0.0, 0.0, 1.0), "q2c", osim.LinearFunction(1.0, 0.0))  # locked below
    axis(3, (1, 0, 0), None, osim.Constant(0.01))
    axis(4, (0, 1, 0), None, osim.Constant(-0.2))
    axis(5, (0, 0, 1), None, osim.Constant(0.015))
    j2 = osim.CustomJoint("j2", b1, osim.Vec3(0.0, -0.25, 0.0), osim.Vec3(0.0, 0.0, 0.1),
                          b2, osim.Vec3(0.01, 0.02, 0.0), osim.Vec3(0.0, 0.3, 0.0), st)
    j3 = osim.WeldJoint("j3", b2, osim.Vec3(0.0, -0.2, 0.0), osim.Vec3(0.1, 0.2, 0.3),
                        b3, osim.Vec3(0.0, 0.0, 0.0), osim.Vec3(0.0, 0.0, 0.0))
    for j in (j1, j2, j3):
        m.addJoint(j)
    ranges = {"q2a": (-0.8, 1.2), "q2b": (-0.6, 0.9), "q2c": (-0.5, 0.5)}
    for j in (j1, j2):
        for i in range(j.numCoordinates()):
            c = j.upd_coordinates(i)
            lo, hi = ranges.get(c.getName(), (-1.0, 1.5))
            c.setRangeMin(lo)
            c.setRangeMax(hi)
            c.setDefaultValue(0.3 if c.getName() == "q2c" else 0.0)
            if c.getName() == "q2c":
                c.setDefaultLocked(True)
    three = osim.PathActuator()
    three.setName("three")
    three.setOptimalForce(300.0)
    three.addNewPathPoint("p0", g, osim.Vec3(0.05, 1.1, 0.12))
    three.addNewPathPoint("p1", b1, osim.Vec3(0.04, -0.1, 0.02))
    three.addNewPathPoint("p2", b3, osim.Vec3(0.02, -0.05, 0.03))
    m.addForce(three)
    one = osim.PathActuator()
    one.setName("one")
    one.setOptimalForce(150.0)
    one.addNewPathPoint("p0", g, osim.Vec3(-0.05, 1.15, 0.1))
    one.addNewPathPoint("p1", b1, osim.Vec3(-0.03, -0.15, 0.0))
    m.addForce(one)
    m.addMarker(osim.Marker("tip", b3, osim.Vec3(0.0, -0.1, 0.0)))
    m.set_credits("synthetic test model. License: CC0")
    m.finalizeConnections()
    m.printToXML(str(path))
    return path


def test_synthetic_model_joint_chain(tmp_path):
    path = _synthetic(tmp_path / "synthetic.osim")
    m = po.load(path, hand_marker="tip", samples=1000, holdout=200, max_degree=10)
    # Locked q2c is frozen; the other three coordinates remain, in CoordinateSet order.
    assert m.coordinates == ("j1_coord_0", "q2a", "q2b")
    assert m.metadata["frozen_coordinates"] == {"q2c": 0.3}
    assert m.metadata["license"] == "CC0"
    bodies = [(b.name, b.parent, b.joint, b.coordinate) for b in m.skeleton_spec.bodies]
    assert bodies == [
        ("b1", "ground", "revolute", "j1_coord_0"),
        ("b2__q2a", "b1", "revolute", "q2a"),  # massless intermediate frame
        ("b2", "b2__q2a", "revolute", "q2b"),
        ("b3", "b2", "fixed", None),
    ]
    assert m.skeleton_spec.bodies[1].mass == 0.0
    check = m.metadata["skeleton_check"]  # load() raises when these are off
    assert check["max_body_position_error_m"] < 1e-9
    assert check["max_inverse_dynamics_error_Nm"] < 1e-7
    crossed = {mu: m.paths.polynomials[j].coordinates for j, mu in enumerate(m.muscles)}
    assert crossed == {"three": ("j1_coord_0", "q2a", "q2b"), "one": ("j1_coord_0",)}
    np.testing.assert_allclose(m.fmax, [300.0, 150.0])

    # Straight-line paths are smooth: the fit matches OpenSim closely, and the hand
    # point (marker 'tip') follows OpenSim's kinematics.
    om = osim.Model(str(path))
    s = om.initSystem()
    coords = [om.getCoordinateSet().get(c) for c in m.coordinates]
    acts = [osim.PathActuator.safeDownCast(om.getForceSet().get(n)) for n in m.muscles]
    for q in _random_postures(m, 10, seed=5):
        for c, v in zip(coords, q, strict=True):
            c.setValue(s, float(v))
        om.realizePosition(s)
        np.testing.assert_allclose(m.muscle_lengths(q), [a.getLength(s) for a in acts], atol=1e-5)
        for i, c in enumerate(coords):
            for cc in coords:
                cc.setSpeedValue(s, 0.0)
            c.setSpeedValue(s, 1.0)
            om.realizeVelocity(s)
            np.testing.assert_allclose(m.moment_arms(q)[i], [-a.getLengtheningSpeed(s) for a in acts],
                                       atol=1e-4)
        tip = om.getMarkerSet().get("tip").getLocationInGround(s)
        np.testing.assert_allclose(m.hand_position(q), [tip[0], tip[1], tip[2]], atol=1e-12)

    # Too few samples for a 5-point grid in three coordinates: Sobol points + corners.
    sparse = po.load(path, samples=60, holdout=40, max_degree=4)
    stats = sparse.metadata["path_fit"]["muscles"]
    assert stats["three"]["train_samples"] == 64 + 8
    assert stats["one"]["train_samples"] == 60  # one coordinate: a 60-point grid
    assert stats["three"]["moment_arm_rms_m"] < 5e-3


@pytest.mark.parametrize(
    ("variant", "message"),
    [
        ("slider", r"coordinate 'j1_coord_0' of joint 'j1' is translational"),
        ("ball", r"joint 'j1' \(BallJoint\) is not supported"),
    ],
)
def test_unsupported_synthetic_features_raise(tmp_path, variant, message):
    path = _synthetic(tmp_path / f"{variant}.osim", variant=variant)
    with pytest.raises(NotImplementedError, match=message):
        po.load(path, **FAST)


def test_synthetic_spline_axis_becomes_dependent_coordinate(tmp_path):
    # q2b turns its axis through a SimmSpline: a dependent coordinate of the skeleton,
    # which load() checks against OpenSim's body poses and inverse dynamics.
    path = _synthetic(tmp_path / "spline.osim", variant="spline")
    m = po.load(path, hand_marker="tip", **FAST)
    assert m.coordinates == ("j1_coord_0", "q2a", "q2b")
    f = m.skeleton_spec.couplings["j2_rotation2"]
    assert f.coordinate == "q2b"
    np.testing.assert_allclose(f.evaluate([-0.5, 0.0, 0.7]), [0.5 * x + 0.1 * x * x for x in (-0.5, 0.0, 0.7)],
                               atol=1e-3)  # the spline interpolates 0.5 x + 0.1 x²
    assert m.metadata["skeleton_check"]["max_inverse_dynamics_error_Nm"] < 1e-7


def test_the_import_leaves_nothing_on_stdout(capfd):
    """OpenSim announces a restored log level on stdout; the import's quiet logger keeps that off."""
    from pmfc.io.opensim import _quiet_logger

    osim.Logger.setLevelString("info")
    capfd.readouterr()
    with _quiet_logger(osim):
        osim.Logger.setLevelString("error")  # what an import's own calls may do
    out = capfd.readouterr().out
    assert "Set log level" not in out and out == ""
    assert osim.Logger.getLevelString().lower() == "info"  # restored
