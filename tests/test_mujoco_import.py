"""pmfc.io.mujoco: a small MJCF model, and the bundled upper_limb against MuJoCo's MyoArm.

Needs the 'mujoco' package (extra 'mujoco'); the upper_limb comparison also needs
'myo-sim' (extra 'myo-sim'). Without them these tests skip and say so.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip(
    "mujoco", reason="the MuJoCo importer tests need the 'mujoco' package (pip install 'pmfc[mujoco]')"
)

import pmfc  # noqa: E402
from pmfc.io import mujoco as pm  # noqa: E402

#: A three-segment arm: a shoulder hinge, a clavicle-like joint coupled to it by a
#: polynomial equality, an elbow whose axis is reversed by the importer, a finger held
#: bent, two muscles (one wrapping over a cylinder) and a site for the hand.
MJCF = """
<mujoco model="toy">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="torso" pos="0 0 1">
      <geom type="box" size="0.1 0.1 0.2" mass="10"/>
      <site name="origin_a" pos="0.05 0.02 0.1"/>
      <site name="origin_b" pos="-0.04 0.0 0.05"/>
      <body name="clav" pos="0.1 0 0.15">
        <joint name="clav" type="hinge" axis="0 1 0" pos="0 0 0" ref="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.05 0 0" size="0.01" mass="0.2"/>
        <body name="upper" pos="0.05 0 0" quat="0.9 0.1 0 0.2">
          <joint name="shoulder" type="hinge" axis="1 0 0.2" pos="0.01 0 0" range="-1 2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
          <geom name="wrap" type="cylinder" pos="0 0 -0.3" size="0.02 0.03" zaxis="1 0 0" contype="0" conaffinity="0"/>
          <site name="side" pos="0 -0.05 -0.3"/>
          <site name="mid_a" pos="0.02 0.03 -0.1"/>
          <body name="fore" pos="0 0 -0.3">
            <joint name="elbow" type="hinge" axis="-1 0 0" pos="0 0 0" range="-2.2 0"/>
            <geom type="capsule" fromto="0 0 0 0 0.0 -0.25" size="0.02" mass="1.2"/>
            <site name="ins_a" pos="0 0.02 -0.04"/>
            <site name="ins_b" pos="0 -0.02 -0.05"/>
            <site name="hand_site" pos="0 0 -0.27"/>
            <site name="wrist_marker" pos="0.01 0 -0.25"/>
            <body name="finger" pos="0 0 -0.27">
              <joint name="finger" type="hinge" axis="1 0 0" range="0 1.5"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.05" size="0.01" mass="0.05"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="clav" joint2="shoulder" polycoef="0 0.3 -0.05 0.01 0"/>
  </equality>
  <tendon>
    <spatial name="ta">
      <site site="origin_a"/><site site="mid_a"/><site site="ins_a"/>
    </spatial>
    <spatial name="tb">
      <site site="origin_b"/><geom geom="wrap" sidesite="side"/><site site="ins_b"/>
    </spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="ta" force="300"/>
    <general name="extensor" tendon="tb" gaintype="muscle" biastype="muscle"
             gainprm="0.75 1.05 200 200 0.5 1.6 1.5 1.3 1.2"
             biasprm="0.75 1.05 200 200 0.5 1.6 1.5 1.3 1.2" dyntype="muscle"/>
    <motor name="motor" joint="finger" gear="1"/>
  </actuator>
</mujoco>
"""

R_YUP = [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]


@pytest.fixture(scope="module")
def toy_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("mjcf") / "toy.xml"
    path.write_text(MJCF)
    return path


@pytest.fixture(scope="module")
def toy(toy_path):
    return pm.load(toy_path, coordinates=["shoulder", "elbow"], fixed={"finger": 0.7}, flip=["elbow"],
                   names={"shoulder": "sh", "flexor": "flex"}, hand="hand_site", world_rotation=R_YUP,
                   samples=400, holdout=100, max_degree=10)


def _random(model, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    return lo + (hi - lo) * rng.random((n, model.n_coordinates))


def test_toy_structure(toy):
    assert toy.coordinates == ("sh", "elbow")
    assert toy.muscles == ("flex", "extensor")  # the motor pulls on a joint: not a muscle
    np.testing.assert_allclose(toy.ranges, [[-1.0, 2.0], [0.0, 2.2]])  # elbow flipped
    np.testing.assert_allclose(toy.fmax, [300.0, 200.0])
    np.testing.assert_allclose(toy.gravity, [0.0, -9.81, 0.0])  # z-up turned y-up
    assert set(toy.skeleton_spec.couplings) == {"clav"}
    assert toy.metadata["held_joints"] == {"finger": 0.7}
    assert "wrist_marker" in toy.skeleton_spec.markers
    check = toy.metadata["skeleton_check"]
    assert check["max_body_position_error_m"] < 1e-9 and check["max_inverse_dynamics_error_Nm"] < 1e-9


def test_toy_matches_mujoco(toy, toy_path):
    ref = pm.Reference(toy_path, toy)
    Q = _random(toy, 60, seed=2)
    A, want = toy.moment_arms(Q), ref.moment_arms(Q)
    # straight segments are smooth: the fit is close; the wrap over the cylinder kinks
    # the extensor's length where it starts to touch, so that one is looser
    np.testing.assert_allclose(A[:, :, 0], want[:, :, 0], atol=3e-4)
    np.testing.assert_allclose(A[:, :, 1], want[:, :, 1], atol=3e-3)
    assert np.median(np.abs(A - want)) < 1e-4
    np.testing.assert_allclose(toy.muscle_lengths(Q), ref.lengths(Q), atol=5e-4)
    g = np.stack([toy.skeleton.gravity_torque(q) for q in Q])
    np.testing.assert_allclose(g, ref.gravity_torques(Q), atol=1e-9)
    # a flipped coordinate turns the other way: MuJoCo's elbow is -pmfc's
    m = mujoco.MjModel.from_xml_path(str(toy_path))
    d = mujoco.MjData(m)
    q = np.array([0.3, 1.0])
    d.qpos[:] = ref.joints.qpos(m, q[None])[0]
    assert d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "elbow")]] == -1.0
    mujoco.mj_kinematics(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "hand_site")
    np.testing.assert_allclose(toy.hand_position(q), np.asarray(R_YUP) @ d.site_xpos[site], atol=1e-12)


def test_toy_hand_force_and_dynamics(toy):
    # The hand force enters as -J^T F; the coupled dynamics are consistent.
    q, qd, qdd = np.array([0.4, 1.1]), np.array([0.5, -1.0]), np.array([1.0, 2.0])
    F = np.array([0.0, -19.8, 0.0])
    tau = toy.joint_torques(q, qd, qdd, hand_force=F)
    sk = toy.skeleton
    want = sk.mass_matrix(q) @ qdd + sk.nonlinear_effects(q, qd) - toy.hand_jacobian(q).T @ F
    np.testing.assert_allclose(tau, want, atol=1e-10)


def test_errors(toy_path):
    with pytest.raises(ValueError, match="unknown joints.*'nope'"):
        pm.load(toy_path, coordinates=["nope"])
    with pytest.raises(ValueError, match="follow other joints"):
        pm.load(toy_path, coordinates=["clav"])
    with pytest.raises(ValueError, match="do not pull on a tendon"):
        pm.load(toy_path, coordinates=["shoulder", "elbow"], muscles=["motor"])
    with pytest.raises(FileNotFoundError):
        pm.load(toy_path.parent / "missing.xml")


# -- the bundled upper_limb against the MyoArm ----------------------------------------------
@pytest.fixture(scope="module")
def myoarm():
    pytest.importorskip("myo_sim", reason="the MyoArm comparison needs 'myo-sim' (pip install 'pmfc[myo-sim]')")
    return pm.myo_sim_model("myoarm_r")


@pytest.fixture(scope="module")
def upper_limb():
    return pmfc.load_model("upper_limb")


@pytest.fixture(scope="module")
def comparison(myoarm, upper_limb):
    ref = pm.Reference(myoarm, upper_limb)
    Q = _random(upper_limb, 300, seed=7)
    return Q, upper_limb.moment_arms(Q), ref.moment_arms(Q), ref


def test_upper_limb_gravity_matches_mujoco(comparison, upper_limb):
    Q, _, _, ref = comparison
    g = np.stack([upper_limb.skeleton.gravity_torque(q) for q in Q])
    assert np.abs(g - ref.gravity_torques(Q)).max() <= 1e-3
    # and the hand force: MuJoCo's hand site moves as pmfc's hand point
    assert upper_limb.metadata["skeleton_check"]["max_body_position_error_m"] < 1e-9


def test_upper_limb_moment_arms_match_mujoco(comparison, upper_limb):
    Q, A, want, _ = comparison
    crosses = np.zeros(A.shape[1:], bool)
    for j, p in enumerate(upper_limb.paths.polynomials):
        for c in p.coordinates:
            crosses[upper_limb.coordinate_index(c), j] = True
    # a muscle that does not cross a coordinate has no moment arm about it in MuJoCo either
    assert np.abs(want[:, ~crosses]).max() < 1e-7
    err = np.abs(A - want)[:, crosses]
    lines = [f"moment arms vs MuJoCo at {len(Q)} random postures [mm]: median {1e3 * np.median(err):.3f}, "
             f"p90 {1e3 * np.percentile(err, 90):.3f}, p99 {1e3 * np.percentile(err, 99):.3f}, "
             f"max {1e3 * err.max():.2f}, within 1 mm {np.mean(err <= 1e-3):.4f}"]
    print("\n".join(lines))
    # Elbow, forearm and wrist: MuJoCo's paths are smooth there and the fit is within 1 mm.
    distal = [upper_limb.coordinate_index(c) for c in ("elbow_flexion", "pro_sup", "deviation", "flexion")]
    e_distal = np.abs(A - want)[:, distal][:, crosses[distal]]
    assert np.percentile(e_distal, 99) <= 1e-3
    # Shoulder: MuJoCo's wraps switch on, off and sides along surfaces of posture space,
    # where its lengths jump (DELT1's by up to 10 cm) or kink; the 16 muscles whose fit
    # missed 1 mm follow MuJoCo's own paths on pmfc's skeleton ("geometric"), exact there.
    geo = [j for j, p in enumerate(upper_limb.paths.polynomials) if p.__class__.__name__ == "MuscleGeometric"]
    assert len(geo) == 16
    assert np.abs(A - want)[:, :, geo].max() <= 1e-7
    shoulder = [upper_limb.coordinate_index(c) for c in ("elv_angle", "shoulder_elv", "shoulder_rot")]
    e_sh = np.abs(A - want)[:, shoulder][:, crosses[shoulder]]
    assert np.percentile(e_sh, 99) <= 2e-4 and e_sh.max() <= 1e-3
    assert np.median(err) <= 1e-5
    assert err.max() <= 1e-3


def test_import_mujoco_command(toy_path, tmp_path, capsys):
    """`pmfc import-mujoco` writes the model that pmfc.io.mujoco.load makes from the same options."""
    from pmfc.cli import main

    out = tmp_path / "toy.json"
    assert main(["import-mujoco", str(toy_path), "--coordinates", "shoulder,elbow", "--fixed", "finger=40",
                 "--flip", "elbow", "--hand", "hand_site", "--samples", "400", "--holdout", "100",
                 "--max-degree", "10", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}" in text and "2 coordinates ['shoulder', 'elbow']" in text and "held-out fit" in text
    model = pmfc.Model.from_file(out)
    direct = pm.load(toy_path, coordinates=["shoulder", "elbow"], fixed={"finger": np.radians(40.0)},
                     flip=["elbow"], hand="hand_site", samples=400, holdout=100, max_degree=10)
    Q = _random(direct, 20, seed=4)
    np.testing.assert_allclose(model.moment_arms(Q), direct.moment_arms(Q), atol=1e-12)
    assert model.metadata["held_joints"] == pytest.approx({"finger": np.radians(40.0)})
    assert main(["import-mujoco", str(toy_path), "--coordinates", "shouldr"]) == 1
    assert "unknown joints ['shouldr']" in capsys.readouterr().err
    # --geometric all: every muscle is MuJoCo's exact path, as load(geometric="all") makes it
    assert main(["import-mujoco", str(toy_path), "--coordinates", "shoulder,elbow", "--fixed", "finger=40",
                 "--flip", "elbow", "--samples", "100", "--holdout", "50", "--max-degree", "4",
                 "--geometric", "all", "-o", str(out)]) == 0
    geo = pmfc.Model.from_file(out)
    assert all(p.__class__.__name__ == "MuscleGeometric" for p in geo.paths.polynomials)
    ref = pm.Reference(toy_path, geo)
    np.testing.assert_allclose(geo.moment_arms(Q), ref.moment_arms(Q), atol=1e-12)


def test_tendon_structure_matches_mujoco_wrapping(myoarm, upper_limb):
    """The port of MuJoCo's wrap decisions says which geoms each shoulder tendon wraps over
    where MuJoCo does, and the straight spans' square roots add up to MuJoCo's length."""
    ref = pm.Reference(myoarm, upper_limb)
    smp = ref._sampler
    Q = _random(upper_limb, 400, seed=11)
    m, d = ref.m, smp.d
    P = ref.joints.qpos(m, Q)
    checked = 0
    for mu in ("DELT1", "DELT2", "SUPSP", "TMAJ", "PECM2", "LAT3", "CORB", "TRIlong", "BIClong"):
        j = upper_limb.muscle_index(mu)
        st = smp.structure(j)
        assert st is not None, mu
        R, dR, D = st.sample(Q)
        states = st.states(np.nan_to_num(D, nan=-1.0) >= 0, False)
        t = int(smp.tendons[j])
        for s in range(len(Q)):
            d.qpos[:] = P[s]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)
            objs = set(np.ravel(d.wrap_obj)[d.ten_wrapadr[t]:d.ten_wrapadr[t] + d.ten_wrapnum[t]].tolist())
            for n, (k, _, _, _) in enumerate(st.geoms):
                assert (st.spans[k][2] in objs) == (states[s, n] != 0), (mu, s, n)
            code = int(states[s] @ (4 ** np.arange(len(st.geoms))))
            if code == 0:  # all straight: the length is the sum of the spans' lengths
                assert np.sqrt(R[s, list(st.roots(0))]).sum() == pytest.approx(d.ten_length[t], abs=1e-12)
                checked += 1
        # the radicands' derivatives are those of the squared span lengths
        h = 1e-6
        for i in range(3):
            dq = np.zeros(upper_limb.n_coordinates)
            dq[i] = h
            fd = (st.sample(Q[:5] + dq)[0] - st.sample(Q[:5] - dq)[0]) / (2 * h)
            np.testing.assert_allclose(dR[:5, i], fd, atol=1e-9)
    assert checked > 1000


def _mujoco_path(m, t):
    """Tendon ``t`` of a compiled model as sites and wraps in MuJoCo's own body frames."""
    from pmfc.wrapping import WrapObject

    bname = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(m.nbody)]
    kinds = {int(mujoco.mjtWrap.mjWRAP_SPHERE): "sphere", int(mujoco.mjtWrap.mjWRAP_CYLINDER): "cylinder"}
    sites, wraps, pending = [], [], None
    for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
        tp, obj, prm = int(m.wrap_type[w]), int(m.wrap_objid[w]), int(m.wrap_prm[w])
        if tp == int(mujoco.mjtWrap.mjWRAP_SITE):
            if sites:
                wraps.append(pending)
            pending = None
            sites.append((bname[m.site_bodyid[obj]], np.array(m.site_pos[obj])))
        else:
            side = None if prm < 0 else (bname[m.site_bodyid[prm]], np.array(m.site_pos[prm]))
            pending = WrapObject(kinds[tp], bname[m.geom_bodyid[obj]], np.array(m.geom_pos[obj]),
                                 pm._quat(m.geom_quat[obj]), float(m.geom_size[obj][0]), side)
    return sites, wraps


def test_wrapping_port_matches_mujoco_tendons(myoarm, upper_limb):
    """With MuJoCo's own body poses and Jacobians, pmfc.wrapping gives MuJoCo's ten_length and
    ten_J for every MyoArm muscle (spheres, cylinders, side sites, inside wraps)."""
    from pmfc.wrapping import BodyFrames, path_kinematics, wrap

    m = myoarm
    ref = pm.Reference(m, upper_limb)
    Q = _random(upper_limb, 300, seed=21)
    P = ref.joints.qpos(m, ref._full_postures(Q))
    d = mujoco.MjData(m)
    T = len(Q)
    R, X = np.empty((T, m.nbody, 3, 3)), np.empty((T, m.nbody, 3))
    Jl, Ja = np.empty((T, m.nbody, 3, m.nv)), np.empty((T, m.nbody, 3, m.nv))
    TL, TJ = np.empty((T, m.ntendon)), np.empty((T, m.ntendon, m.nv))
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for s in range(T):
        d.qpos[:] = P[s]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        TL[s], TJ[s] = d.ten_length, pm._dense_tendon_jacobian(m, d, mujoco)
        R[s], X[s] = d.xmat.reshape(-1, 3, 3), d.xpos
        for b in range(m.nbody):
            mujoco.mj_jacBody(m, d, jp, jr, b)
            Jl[s, b], Ja[s, b] = jp, jr
    frames = BodyFrames({mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): b for b in range(m.nbody)}, R, X, Jl, Ja)
    wrapped = inside = 0
    for mu in upper_limb.muscles:
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, upper_limb.metadata["mujoco"]["actuators"][mu])
        t = int(m.actuator_trnid[a, 0])
        sites, wraps = _mujoco_path(m, t)
        L, J, on = path_kinematics(frames, sites, wraps)
        np.testing.assert_allclose(L, TL[:, t], atol=1e-12, err_msg=mu)
        # the inside wraps' contact point comes from a Newton iteration that stops at MuJoCo's
        # tolerance (1e-6 on its equation); elsewhere the Jacobians agree to rounding
        np.testing.assert_allclose(J, TJ[:, t], atol=2e-8, err_msg=mu)
        wrapped += int(on.sum())
        # inside wraps that happened: MuJoCo's wrap length over the geom is 0 there
        xs = [frames.point(b, p) for b, p in sites]
        for span, w in enumerate(wraps):
            if w is None or w.side is None:
                continue
            xmat = np.einsum("tij,jk->tik", frames.rotation[:, frames.index[w.body]], w.rotation)
            wlen, _, _ = wrap(xs[span], xs[span + 1], frames.point(w.body, w.position), xmat, w.radius,
                              w.kind, frames.point(*w.side))
            inside += int(np.sum(wlen == 0.0))
    assert wrapped > 5000 and inside > 0


def test_toy_geometric_paths_are_mujocos(toy_path):
    """geometric='all': the toy's paths on pmfc's skeleton are MuJoCo's, to rounding."""
    model = pm.load(toy_path, coordinates=["shoulder", "elbow"], fixed={"finger": 0.7}, flip=["elbow"],
                    hand="hand_site", world_rotation=R_YUP, samples=100, holdout=50, max_degree=4,
                    geometric="all")
    assert all(p.__class__.__name__ == "MuscleGeometric" for p in model.paths.polynomials)
    assert model.metadata["path_fit"]["muscles"]["extensor"]["variant"] == "geometric"
    ref = pm.Reference(toy_path, model)
    Q = _random(model, 200, seed=9)
    np.testing.assert_allclose(model.muscle_lengths(Q), ref.lengths(Q), atol=1e-12)
    np.testing.assert_allclose(model.moment_arms(Q), ref.moment_arms(Q), atol=1e-12)
    with pytest.raises(ValueError, match="geometric must be"):
        pm.load(toy_path, geometric="yes")


def test_a_negative_gear_keeps_its_fit(tmp_path):
    """A tendon whose actuator has a negative gear is not described geometrically: it keeps its fit."""
    path = tmp_path / "neg.xml"
    path.write_text(MJCF.replace('<muscle name="flexor" tendon="ta" force="300"/>',
                                 '<muscle name="flexor" tendon="ta" force="300" gear="-1"/>'))
    model = pm.load(path, coordinates=["shoulder", "elbow"], fixed={"finger": 0.7}, flip=["elbow"],
                    hand="hand_site", world_rotation=R_YUP, samples=100, holdout=50, max_degree=4,
                    geometric="all")
    kinds = dict(zip(model.muscles, (p.__class__.__name__ for p in model.paths.polynomials), strict=True))
    assert kinds["flexor"] != "MuscleGeometric" and kinds["extensor"] == "MuscleGeometric"
