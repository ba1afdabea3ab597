"""pmfc.Model: moment arms, validation, file format, skeleton dynamics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pmfc
from pmfc.errors import ModelFileError, NoDynamicsError, UnknownMuscleError
from pmfc.io.modelfile import model_from_dict, model_to_dict
from pmfc.paths import MusclePolynomial, PolynomialPaths
from pmfc.skeleton import BodySpec, SkeletonSpec

G = 9.81


def random_poly_model(seed=0, skeleton=None, gravity=None):
    rng = np.random.default_rng(seed)
    coords = ("shoulder", "elbow", "wrist")
    polys, names = [], []
    for j, crossed in enumerate([("shoulder",), ("shoulder", "elbow"), ("elbow", "wrist"), ("wrist",),
                                 ("shoulder", "elbow", "wrist")]):
        C = len(crossed)
        exps = np.array([e for e in np.ndindex(*(4,) * C) if sum(e) <= 3])
        polys.append(MusclePolynomial(
            crossed, rng.uniform(-0.5, 0.5, C), rng.uniform(1.0, 2.0, C), exps,
            rng.normal(0, 0.02, len(exps)) + (np.arange(len(exps)) == 0) * 0.2,
        ))
        names.append(f"mus{j}")
    return pmfc.Model(
        "poly", coords, names, rng.uniform(1e-4, 1e-3, 5), PolynomialPaths(coords, polys),
        ranges=np.tile([-1.5, 1.5], (3, 1)), skeleton=skeleton, gravity=gravity,
    )


def test_moment_arms_are_minus_length_derivative():
    model = random_poly_model()
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1.4, 1.4, (20, 3))
    A = model.moment_arms(Q)
    assert A.shape == (20, 3, 5)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = -(model.muscle_lengths(Q + e) - model.muscle_lengths(Q - e)) / (2 * h)
        np.testing.assert_allclose(A[:, i, :], fd, atol=1e-9)
    # a muscle has no moment arm about a coordinate it does not cross
    assert np.all(A[:, 1:, 0] == 0.0) and np.all(A[:, 0, 3] == 0.0)
    # one frame equals the batch row
    np.testing.assert_allclose(model.moment_arms(Q[4]), A[4], rtol=1e-13, atol=1e-16)


def test_fmax_default_and_override():
    m = pmfc.Model.from_arrays(np.ones((1, 2)) * 0.02, pcsa=[1e-4, 2e-4])
    np.testing.assert_allclose(m.fmax, [70.0, 140.0])
    m = pmfc.Model.from_arrays(np.ones((1, 2)) * 0.02, pcsa=[1e-4, 2e-4], specific_tension=1e6)
    np.testing.assert_allclose(m.fmax, [100.0, 200.0])
    m = pmfc.Model.from_arrays(np.ones((1, 2)) * 0.02, pcsa=[1e-4, 2e-4], fmax=[50.0, 60.0])
    np.testing.assert_allclose(m.fmax, [50.0, 60.0])
    with pytest.raises(ValueError, match="fmax must be 2 positive"):
        pmfc.Model.from_arrays(np.ones((1, 2)), pcsa=[1e-4, 2e-4], fmax=[50.0, -1.0])
    with pytest.raises(ValueError, match="pcsa must be 2 positive"):
        pmfc.Model.from_arrays(np.ones((1, 2)), pcsa=[1e-4])


def test_from_arrays_names_and_errors():
    m = pmfc.Model.from_arrays(np.zeros((2, 3)), pcsa=np.ones(3) * 1e-4, coordinates=["a", "b"],
                               muscles=["BRA", "BIClong", "BICshort"])
    assert m.coordinates == ("a", "b") and m.muscles == ("BRA", "BIClong", "BICshort")
    assert m.moment_arms([0.3, 0.1]).shape == (2, 3)
    with pytest.raises(NoDynamicsError, match="no skeleton"):
        m.joint_torques([0.0, 0.0])
    with pytest.raises(UnknownMuscleError) as info:
        m.muscle_index("BIClng")
    assert "BIClong" in info.value.suggestions and "did you mean" in str(info.value)
    with pytest.raises(ValueError, match="muscles has 2 names"):
        pmfc.Model.from_arrays(np.zeros((2, 3)), pcsa=np.ones(3), muscles=["x", "y"])
    with pytest.raises(ValueError, match="duplicate muscle"):
        pmfc.Model.from_arrays(np.zeros((1, 2)), pcsa=np.ones(2), muscles=["x", "x"])


def test_posture_validation_names_coordinate():
    model = random_poly_model()
    with pytest.raises(ValueError, match="'elbow'.*finite|finite.*'elbow'"):
        model.moment_arms([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"coordinate 'wrist' is 2 rad .*outside its range \[-1.5, 1.5\]"):
        model.muscle_lengths([0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match=r"q must have shape \(3,\) or \(T, 3\)"):
        model.moment_arms(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="frame 1"):
        model.moment_arms([[0.0, 0.0, 0.0], [0.0, 9.0, 0.0]])


def test_model_file_round_trip(tmp_path):
    model = random_poly_model()
    path = tmp_path / "m.json"
    model.to_file(path)
    back = pmfc.Model.from_file(path)
    assert back.coordinates == model.coordinates and back.muscles == model.muscles
    Q = np.random.default_rng(2).uniform(-1, 1, (7, 3))
    np.testing.assert_array_equal(back.moment_arms(Q), model.moment_arms(Q))
    np.testing.assert_array_equal(back.fmax, model.fmax)
    const = pmfc.Model.from_arrays(np.arange(6.0).reshape(2, 3) / 100, pcsa=[1e-4, 2e-4, 3e-4],
                                   fmax=[1.0, 2.0, 3.0])
    back = model_from_dict(model_to_dict(const))
    np.testing.assert_array_equal(back.moment_arms([0.0, 0.0]), const.moment_arms([0.0, 0.0]))
    np.testing.assert_array_equal(back.fmax, [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    "edit, field, expected",
    [
        (lambda d: d.pop("coordinates"), "coordinates", "is missing"),
        (lambda d: d["muscles"][1].__setitem__("pcsa", -1.0), "muscles[1].pcsa", "positive"),
        (lambda d: d["muscles"][2]["length"].__setitem__("coordinates", ["elbw", "wrist"]),
         "muscles[2].length.coordinates[0]", "unknown coordinate 'elbw'"),
        (lambda d: d["muscles"][0]["length"].__setitem__("coefficients", [1.0]),
         "muscles[0].length.coefficients", "expected shape"),
        (lambda d: d["coordinates"][0].__setitem__("range", [1.0, -1.0]), "coordinates[0].range",
         "lower < upper"),
        (lambda d: d.__setitem__("format", "something"), "format", "pmfc-model"),
        (lambda d: d["muscles"][0].__setitem__("name", 3), "muscles[0].name", "expected str"),
    ],
)
def test_broken_file_names_file_and_field(tmp_path, edit, field, expected):
    doc = model_to_dict(random_poly_model())
    edit(doc)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError) as info:
        pmfc.Model.from_file(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and expected in str(info.value)


def test_unreadable_files(tmp_path):
    with pytest.raises(ModelFileError, match="no such file"):
        pmfc.Model.from_file(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        pmfc.Model.from_file(tmp_path / "bad.json")


# --- skeleton ----------------------------------------------------------------------
def two_link(m1=1.7, m2=1.5, l1=0.3, c1=0.13, c2=0.12, I1=0.05, I2=0.04):
    """Planar two-link arm in the x-y plane, hanging along -y at q = 0, axes +z."""
    bodies = (
        BodySpec("upper", "ground", "revolute", "shoulder", np.array([0, 0, 1.0]), np.zeros(3),
                 np.eye(3), m1, np.array([0, -c1, 0.0]), np.diag([I1, I1, I1])),
        BodySpec("fore", "upper", "revolute", "elbow", np.array([0, 0, 1.0]), np.array([0, -l1, 0.0]),
                 np.eye(3), m2, np.array([0, -c2, 0.0]), np.diag([I2, I2, I2])),
    )
    markers = {"hand": ("fore", np.array([0.0, -0.25, 0.0]))}
    return SkeletonSpec(bodies, markers, "fore", np.array([0.0, -0.25, 0.0]))


def pendulum_model():
    A = np.array([[0.02, -0.02], [0.01, -0.01]])
    from pmfc.paths import ConstantMomentArms

    return pmfc.Model("pend", ("shoulder", "elbow"), ("flex", "ext"), [1e-4, 1e-4],
                      ConstantMomentArms(A), ranges=[[-3.0, 3.0], [-3.0, 3.0]],
                      skeleton=two_link(), gravity=[0.0, -G, 0.0])


def test_gravity_and_dynamics_match_closed_form():
    m1, m2, l1, c1, c2, I1, I2 = 1.7, 1.5, 0.3, 0.13, 0.12, 0.05, 0.04
    model = pendulum_model()
    rng = np.random.default_rng(5)
    for q, qd, qdd in zip(rng.uniform(-2, 2, (10, 2)), rng.normal(size=(10, 2)), rng.normal(size=(10, 2)),
                          strict=True):
        q1, q2 = q
        # Angles from the downward vertical, counter-clockwise about +z.
        g1 = (m1 * c1 + m2 * l1) * G * np.sin(q1) + m2 * c2 * G * np.sin(q1 + q2)
        g2 = m2 * c2 * G * np.sin(q1 + q2)
        M11 = I1 + I2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * np.cos(q2))
        M12 = I2 + m2 * (c2**2 + l1 * c2 * np.cos(q2))
        M22 = I2 + m2 * c2**2
        h = m2 * l1 * c2 * np.sin(q2)
        C = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
        expected = np.array([[M11, M12], [M12, M22]]) @ qdd + C + np.array([g1, g2])
        np.testing.assert_allclose(model.joint_torques(q, qd, qdd), expected, atol=1e-10)
    np.testing.assert_allclose(model.skeleton.total_mass, m1 + m2)


def test_hand_force_and_jacobian():
    model = pendulum_model()
    q = np.array([0.4, 0.9])
    F = np.array([3.0, -19.8, 0.0])
    J = model.hand_jacobian(q)
    p = model.hand_position(q)
    # Hand at the end of a 0.3 m and a 0.25 m link hanging from the origin.
    np.testing.assert_allclose(p, [0.3 * np.sin(0.4) + 0.25 * np.sin(1.3),
                                   -0.3 * np.cos(0.4) - 0.25 * np.cos(1.3), 0.0], atol=1e-12)
    h = 1e-7
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        np.testing.assert_allclose(J[:, i], (model.hand_position(q + e) - model.hand_position(q - e)) / (2 * h),
                                   atol=1e-7)
    np.testing.assert_allclose(model.joint_torques(q, hand_force=F) - model.joint_torques(q), -J.T @ F,
                               atol=1e-12)
    batch = model.joint_torques(np.tile(q, (3, 1)), hand_force=F)
    np.testing.assert_allclose(batch, np.tile(model.joint_torques(q, hand_force=F), (3, 1)))
    with pytest.raises(ValueError, match="hand_force must have shape"):
        model.joint_torques(q, hand_force=[1.0, 2.0])


def test_bundled_data_found_in_installed_package():
    from pmfc.bundled import data_dir

    pkg = Path(pmfc.__file__).resolve().parent
    d = data_dir()
    if (pkg.parent / "data" / "models").is_dir():  # source checkout / editable install
        assert d in (pkg / "_data", pkg.parent / "data")
    else:  # a plain `pip install .`: the wheel carries data/ as pmfc/_data
        assert d == pkg / "_data"
    assert "arm26" in pmfc.list_models()
    with pytest.raises(KeyError, match="arm25|did you mean 'arm26'"):
        pmfc.load_model("arm25")
    # a path is not a bundled name: the error says how to read a file
    with pytest.raises(TypeError, match="use pmfc.Model.from_file"):
        pmfc.load_model(pmfc.bundled.model_path("arm26"))


def test_with_fmax_copies_and_revalidates():
    m = pmfc.Model.from_arrays(np.ones((1, 2)) * 0.02, pcsa=[1e-4, 2e-4])
    m2 = m.with_fmax([10.0, 20.0])
    np.testing.assert_allclose(m2.fmax, [10.0, 20.0])
    np.testing.assert_allclose(m.fmax, [70.0, 140.0])
    np.testing.assert_allclose(m.with_fmax(specific_tension=1e6).fmax, [100.0, 200.0])
    with pytest.raises(ValueError, match="fmax"):
        m.with_fmax([1.0])


def test_piecewise_lengths_follow_breaks_and_round_trip(tmp_path):
    from pmfc.paths import MusclePiecewise

    E = np.array([[0], [1], [2]])
    left = MusclePolynomial(("s",), np.array([0.0]), np.array([1.0]), E, np.array([0.30, 0.02, 0.0]))
    right = MusclePolynomial(("s",), np.array([0.0]), np.array([1.0]), E, np.array([0.31, -0.01, 0.0]))
    pw = MusclePiecewise("s", np.array([0.5]), (left, right))
    plain = MusclePolynomial(("s",), np.array([0.0]), np.array([1.0]), E, np.array([0.2, 0.0, 0.01]))
    model = pmfc.Model("pw", ("s",), ("jump", "plain"), [1e-4, 1e-4], PolynomialPaths(("s",), [pw, plain]),
                       ranges=[[-1.0, 1.0]])
    q = np.array([[-0.5], [0.4999], [0.5], [0.9]])
    np.testing.assert_allclose(model.muscle_lengths(q)[:, 0], [0.29, 0.30 + 0.02 * 0.4999, 0.305, 0.301])
    np.testing.assert_allclose(model.moment_arms(q)[:, 0, 0], [-0.02, -0.02, 0.01, 0.01])
    np.testing.assert_allclose(model.moment_arms(q)[:, 0, 1], -0.02 * q[:, 0])
    model.to_file(tmp_path / "pw.json")
    back = pmfc.Model.from_file(tmp_path / "pw.json")
    np.testing.assert_array_equal(back.muscle_lengths(q), model.muscle_lengths(q))
    doc = json.loads((tmp_path / "pw.json").read_text())
    doc["muscles"][0]["length"]["breaks"] = [0.5, 0.2]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="muscles\\[0\\].length.breaks"):
        pmfc.Model.from_file(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="need 2 pieces"):
        MusclePiecewise("s", np.array([0.5]), (left,))


def test_round_trip_is_bit_exact(tmp_path):
    from pmfc.paths import ConstantMomentArms

    const = pmfc.Model("c", ("a",), ("m0", "m1"), [1e-4, 3e-4],
                       ConstantMomentArms(np.array([[0.02, -0.01]]), rest_lengths=[0.3, 0.25]))
    back = model_from_dict(json.loads(json.dumps(model_to_dict(const))))
    np.testing.assert_array_equal(back.muscle_lengths([0.4]), const.muscle_lengths([0.4]))
    arm = pmfc.load_model("arm26")
    arm.to_file(tmp_path / "a.json")
    again = pmfc.Model.from_file(tmp_path / "a.json")
    np.testing.assert_array_equal(again.fmax, arm.fmax)
    np.testing.assert_array_equal(again.pcsa, arm.pcsa)
    Q = np.random.default_rng(0).uniform(arm.ranges[:, 0], arm.ranges[:, 1], (50, 2))
    np.testing.assert_array_equal(again.moment_arms(Q), arm.moment_arms(Q))
    np.testing.assert_array_equal(again.joint_torques(Q), arm.joint_torques(Q))
