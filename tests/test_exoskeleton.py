"""The 4-DoF exoskeleton of Ali & Tokhi (issue 25): DH kinematics against Pinocchio and an
independent DH product, the dynamics against energies computed from the DH frames alone,
anatomical directions, and the DH orthosis file."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

import pmfc
import pmfc.experiments
from pmfc.errors import ModelFileError, PmfcValueError
from pmfc.io.orthosisfile import orthosis_from_dict, orthosis_to_dict
from pmfc.orthosis import DHLink, Orthosis, OrthosisParams, dh_transform, lagrangian_dynamics


@pytest.fixture(scope="module")
def exo() -> Orthosis:
    return pmfc.load_orthosis("alitokhi4")


def _postures(o: Orthosis, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(o.ranges[:, 0], o.ranges[:, 1], (n, o.n_joints))


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    R = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    T = np.eye(4)
    T[:3, :3] = R
    return T


def _trans(axis: str, dist: float) -> np.ndarray:
    T = np.eye(4)
    T["xyz".index(axis), 3] = dist
    return T


def _dh_product(o: Orthosis, q: np.ndarray) -> list[np.ndarray]:
    """Frames 0..J by the textbook product Rz(theta) Tz(d) Tx(a) Rx(alpha), written out here."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = o.base_rotation, o.origin
    out = [T]
    for ln, qi in zip(o.dh, q, strict=True):
        T = T @ _rot("z", qi + ln.theta_offset) @ _trans("z", ln.d) @ _trans("x", ln.a) @ _rot("x", ln.alpha)
        out.append(T)
    return out


@pytest.mark.parametrize("name", ["alitokhi4", "odemis2018"])
def test_forward_kinematics_equals_pinocchio_and_the_dh_product(name):
    o = pmfc.load_orthosis(name)
    Q = _postures(o, 40, seed=1)
    fk = o.forward_kinematics(Q)
    assert fk.shape == (40, o.n_joints + 1, 4, 4)
    assert np.abs(fk - o.frame_poses(Q)).max() < 1e-12
    for q, frames in zip(Q, fk, strict=True):
        assert np.abs(np.stack(_dh_product(o, q)) - frames).max() < 1e-12
    assert np.array_equal(o.forward_kinematics(Q[3]), fk[3])  # one posture: no batch axis


def test_dh_transform_is_the_textbook_product():
    rng = np.random.default_rng(2)
    for th, d, a, al in rng.uniform(-3, 3, (20, 4)):
        want = _rot("z", th) @ _trans("z", d) @ _trans("x", a) @ _rot("x", al)
        assert np.abs(dh_transform(th, d, a, al) - want).max() < 1e-15


def test_the_chosen_dh_layout_holds_at_every_posture(exo):
    """z0, z1, z2 meet at the shoulder (a1 = a2 = 0, d = 0), z2 and z3 are parallel, a3 = L3, a4 = L4."""
    fk = exo.forward_kinematics(_postures(exo, 50, seed=3))
    assert np.abs(fk[:, 1, :3, 3] - fk[:, 0, :3, 3]).max() < 1e-15
    assert np.abs(fk[:, 2, :3, 3] - fk[:, 0, :3, 3]).max() < 1e-15
    assert np.abs(np.einsum("ti,ti->t", fk[:, 2, :3, 2], fk[:, 3, :3, 2]) - 1.0).max() < 1e-12
    for k in (0, 1):  # consecutive shoulder axes are perpendicular
        assert np.abs(np.einsum("ti,ti->t", fk[:, k, :3, 2], fk[:, k + 1, :3, 2])).max() < 1e-12
    assert np.allclose(np.linalg.norm(fk[:, 3, :3, 3] - fk[:, 2, :3, 3], axis=1), 0.3132, atol=1e-15)
    assert np.allclose(np.linalg.norm(fk[:, 4, :3, 3] - fk[:, 3, :3, 3], axis=1), 0.2808, atol=1e-15)


def test_positive_angles_are_the_anatomical_motions(exo):
    """World: y up, x anterior, z lateral (a right arm)."""
    end = lambda deg: exo.joint_positions(np.radians(deg))[-1]  # noqa: E731
    elbow = lambda deg: exo.joint_positions(np.radians(deg))[3]  # noqa: E731
    assert np.allclose(end([0, 0, 0, 0]), [0, -0.594, 0], atol=1e-15)  # hangs straight down
    abducted = elbow([30, 0, 0, 0])
    assert abducted[2] > 0.15 and abs(abducted[0]) < 1e-12 and abducted[1] > -0.3132  # sideways and up
    flexed = elbow([0, 0, 30, 0])
    assert flexed[0] > 0.15 and abs(flexed[2]) < 1e-12  # forward
    bent = end([0, 0, 0, 90])
    assert np.allclose(bent, [0.2808, -0.3132, 0], atol=1e-12)  # the forearm points forward
    rotated = end([0, 30, 0, 90])
    assert rotated[2] > 0.1  # external rotation swings the bent forearm out
    assert exo.coordinates == ("shoulder_abduction", "shoulder_rotation", "shoulder_flexion", "elbow_flexion")


def test_table_v_torque_limits_and_their_signs(exo):
    assert np.array_equal(exo.torque_bounds, [[-94, 134], [-np.inf, np.inf], [-110, 115], [-42, 72.5]])
    assert np.array_equal(exo.torque_limits, [134, np.inf, 115, 72.5])
    # odemis2018's symmetric limits read as bounds
    assert np.array_equal(pmfc.load_orthosis("odemis2018").torque_bounds, [[-40, 40], [-20, 20]])


def _energies(o: Orthosis, q: np.ndarray, qd: np.ndarray, h: float = 1e-6) -> tuple[float, float]:
    """Kinetic and potential energy from the DH frames alone (finite-difference frame velocities)."""
    fk = o.forward_kinematics(q)
    dfk = (o.forward_kinematics(q + h * qd) - o.forward_kinematics(q - h * qd)) / (2 * h)
    g = o.params.gravity
    kin = pot = 0.0
    for i, ln in enumerate(o.dh):
        T, dT = fk[i + 1], dfk[i + 1]
        R, dR = T[:3, :3], dT[:3, :3]
        c = T[:3, :3] @ ln.com + T[:3, 3]
        v = dR @ ln.com + dT[:3, 3]
        W = dR @ R.T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        kin += 0.5 * ln.mass * v @ v + 0.5 * w @ (R @ ln.inertia @ R.T) @ w
        pot += ln.mass * g * c[1]
    return kin, pot


def test_dynamics_match_energies_from_the_dh_frames(exo):
    """M(q) and G(q) from Pinocchio against T = qd^T M qd / 2 and G = dU/dq computed without it."""
    plant = pmfc.experiments.wearing_table_i(exo)
    rng = np.random.default_rng(4)
    for q in _postures(plant, 8, seed=5):
        qd = rng.normal(size=4)
        kin, _ = _energies(plant, q, qd)
        assert abs(0.5 * qd @ plant.mass_matrix(q) @ qd - kin) < 1e-7 * max(1.0, kin)
        h = 1e-6
        dU = [(_energies(plant, q + h * e, qd)[1] - _energies(plant, q - h * e, qd)[1]) / (2 * h) for e in np.eye(4)]
        assert np.abs(plant.gravity_torque(q) - np.array(dU)).max() < 1e-6
    assert np.abs(plant.gravity_torque(np.zeros(4))).max() < 1e-12  # hanging: no gravity torque
    assert plant.total_mass == pytest.approx(exo.total_mass + 2.17 + 1.30 + 0.49)


def _random_chain(seed: int, n: int = 4) -> Orthosis:
    """A DH chain with every parameter non-zero: twists, offsets, d, off-axis centres of mass, full inertias."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(n):
        Rq, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        inertia = Rq @ np.diag(rng.uniform(0.01, 0.02, 3)) @ Rq.T
        links.append(DHLink(
            body=f"b{i}", joint=f"j{i}", theta_offset=float(rng.uniform(-2, 2)), d=float(rng.uniform(-0.2, 0.2)),
            a=float(rng.uniform(-0.3, 0.3)), alpha=float(rng.uniform(-2, 2)), mass=float(rng.uniform(0.5, 2.0)),
            com=rng.uniform(-0.2, 0.2, 3), inertia=(inertia + inertia.T) / 2, lower=-3.0, upper=3.0))
    Rb, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(Rb) < 0:
        Rb[:, 0] *= -1
    return Orthosis(OrthosisParams("random", tuple(links), base_rotation=Rb), origin=rng.normal(size=3))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_dh_chains_dynamics_and_kinematics(seed):
    o = _random_chain(seed)
    Q = _postures(o, 6, seed=seed)
    assert np.abs(o.forward_kinematics(Q) - o.frame_poses(Q)).max() < 1e-12
    for q in Q:
        assert np.abs(np.stack(_dh_product(o, q)) - o.forward_kinematics(q)).max() < 1e-12
        qd = np.random.default_rng(seed + 10).normal(size=4)
        kin, _ = _energies(o, q, qd)
        assert abs(0.5 * qd @ o.mass_matrix(q) @ qd - kin) < 1e-7 * max(1.0, kin)
        h = 1e-6
        dU = [(_energies(o, q + h * e, qd)[1] - _energies(o, q - h * e, qd)[1]) / (2 * h) for e in np.eye(4)]
        assert np.abs(o.gravity_torque(q) - np.array(dU)).max() < 1e-6


def test_carrying_adds_a_load_by_the_parallel_axis_theorem(exo):
    ln = exo.dh[2]
    I2 = np.diag([0.01, 0.02, 0.025])
    c2 = np.array([-0.1, 0.02, 0.0])
    out = ln.carrying(2.0, c2, I2)
    m = ln.mass + 2.0
    c = (ln.mass * ln.com + 2.0 * c2) / m

    def shifted(mass, inertia, r):
        return inertia + mass * (r @ r * np.eye(3) - np.outer(r, r))

    want = shifted(ln.mass, ln.inertia, ln.com - c) + shifted(2.0, I2, c2 - c)
    assert out.mass == pytest.approx(m) and np.allclose(out.com, c, atol=1e-15)
    assert np.abs(out.inertia - want).max() < 1e-14
    with pytest.raises(PmfcValueError, match="mass"):
        ln.carrying(-1.0, c2, I2)
    with pytest.raises(PmfcValueError, match="com"):
        ln.carrying(1.0, ["a", "b", "c"], I2)
    with pytest.raises(PmfcValueError, match="symmetric"):
        ln.carrying(1.0, c2, [[1, 1, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(PmfcValueError, match="triangle"):
        ln.carrying(1.0, c2, np.diag([0.01, 0.01, 0.05]))
    assert ln.carrying(1.0, c2, np.zeros((3, 3))).mass == pytest.approx(ln.mass + 1.0)  # a point mass


def test_planar_orthosis_has_an_equivalent_dh_table():
    o = pmfc.load_orthosis("odemis2018")
    assert o.kinematics == "planar" and o.n_joints == 2
    assert [ln.a for ln in o.dh] == [0.28, 0.27]
    q = np.radians([40.0, 70.0])
    sk = o.skeleton
    P = o.joint_positions(q)
    assert np.abs(P[1] - sk.marker_position("orthosis_elbow", q)).max() < 1e-15
    assert np.abs(P[2] - sk.marker_position("orthosis_wrist", q)).max() < 1e-15


def test_the_closed_form_is_for_the_planar_orthosis(exo):
    with pytest.raises(PmfcValueError, match="DH chain"):
        lagrangian_dynamics(exo, np.zeros(4), np.zeros(4))


def test_postures_and_vectors_take_four_joints(exo):
    with pytest.raises(ValueError, match="4"):
        exo.mass_matrix(np.zeros(2))
    with pytest.raises(pmfc.errors.RangeOfMotionError, match="elbow_flexion"):
        exo.gravity_torque(np.radians([0, 0, 0, 170]))
    assert exo.inverse_dynamics(np.zeros((3, 4))).shape == (3, 4)


# -- the file ------------------------------------------------------------------------------
@pytest.fixture()
def doc(exo) -> dict:
    return json.loads(json.dumps(orthosis_to_dict(exo)))


def test_dh_file_round_trip(exo, doc):
    back = orthosis_from_dict(doc)
    assert back.params == exo.params
    assert doc["kinematics"] == "dh" and len(doc["links"]) == 4
    assert doc["links"][2]["theta_offset_deg"] == pytest.approx(90.0)


@pytest.mark.parametrize("edit, where, what", [
    (lambda d: d.update(kinematics="screw"), "kinematics", "one of"),
    (lambda d: d.update(base_rotation=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]), "base_rotation", "rotation"),
    (lambda d: d["links"][1].update(inertia=[[1, 0, 0], [0, 1, 0], [0, 0, 3]]), "inertia", "triangle"),
    (lambda d: d["links"][1].update(inertia=[[1, 0, 0], [0, 1, 0], [0, 0]]), "links[1].inertia", "shape"),
    (lambda d: d["links"][0].update(torque_lower=5.0), "links[0].torque_lower", "negative"),
    (lambda d: d["links"][3].update(lower_deg=150.0), "links[3]", "empty"),
    (lambda d: d["links"][2].update(com=[0, 0]), "links[2].com", "shape"),
    (lambda d: d["links"][2].update(theta_offset=1.0), "links[2].theta_offset", "theta_offset_deg"),
    (lambda d: d["links"][3].update(joint="shoulder_flexion"), "links[3].joint", "differ"),
    (lambda d: d["links"][0].update(body="ground"), "links[0].body", "ground"),
    (lambda d: d.update(links=[]), "links", "at least one"),
])
def test_dh_file_errors_name_the_field(doc, edit, where, what):
    bad = copy.deepcopy(doc)
    edit(bad)
    with pytest.raises(ModelFileError, match=what) as info:
        orthosis_from_dict(bad, "exo.json")
    assert where in str(info.value) and "exo.json" in str(info.value)


def test_a_planar_file_takes_no_base_rotation():
    d = orthosis_to_dict(pmfc.load_orthosis("odemis2018"))
    d["base_rotation"] = np.eye(3).tolist()
    with pytest.raises(ModelFileError, match="base_rotation"):
        orthosis_from_dict(d)


def test_dh_params_are_validated_in_python(exo):
    links = list(exo.params.links)
    links[1] = dataclasses.replace(links[1], mass=0.0)
    with pytest.raises(PmfcValueError, match=r"links\[1\].*mass"):
        Orthosis(dataclasses.replace(exo.params, links=tuple(links)))
    with pytest.raises(PmfcValueError, match="base_rotation"):
        Orthosis(dataclasses.replace(exo.params, base_rotation=np.diag([1.0, 1.0, -1.0])))
    with pytest.raises(PmfcValueError, match="base_rotation is for DH"):
        p = pmfc.load_orthosis("odemis2018").params
        Orthosis(dataclasses.replace(p, base_rotation=np.eye(3)))
    links = list(exo.params.links)
    links[0] = dataclasses.replace(links[0], com=["a", "b", "c"])
    with pytest.raises(PmfcValueError, match=r"shoulder_abduction'\)\.com"):
        Orthosis(dataclasses.replace(exo.params, links=tuple(links)))
    with pytest.raises(pmfc.errors.PmfcTypeError, match="gravity must be a number"):
        Orthosis(dataclasses.replace(exo.params, gravity="9.8"))
    one = OrthosisParams("pendulum", (DHLink("bob", "swing", 0.0, 0.0, 0.5, 0.0, 1.0, np.array([-0.25, 0, 0]),
                                              np.eye(3) * 0.01, -1.0, 1.0),))
    assert Orthosis(one).n_joints == 1
