"""pmfc.wrapping and MuscleGeometric: MuJoCo-style wrapping against closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc
from pmfc.paths import MuscleGeometric, PolynomialPaths
from pmfc.skeleton import BodySpec, Skeleton, SkeletonSpec
from pmfc.wrapping import SpatialTendons, WrapObject, path_kinematics, wrap

I3 = np.eye(3)


def _one(x0, x1, r, kind="sphere", side=None, R=I3, c=(0.0, 0.0, 0.0)):
    args = [np.atleast_2d(np.asarray(v, float)) for v in (x0, x1, c)]
    return wrap(args[0], args[1], args[2], np.asarray(R, float)[None], r, kind,
                None if side is None else np.atleast_2d(np.asarray(side, float)))


def _wrapped_length(x0, x1, r):
    """Shortest path from x0 to x1 around a circle at the origin (both outside, line through it)."""
    d0, d1 = np.linalg.norm(x0), np.linalg.norm(x1)
    theta = np.arccos(np.dot(x0, x1) / (d0 * d1))
    return np.sqrt(d0**2 - r**2) + np.sqrt(d1**2 - r**2) + r * (theta - np.arccos(r / d0) - np.arccos(r / d1))


def test_sphere_wrap_is_the_shortest_path_around_the_great_circle():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r = rng.uniform(0.01, 0.05)
        # two sites on opposite sides, so that the straight segment passes through the sphere
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        v = np.cross(u, rng.normal(size=3))
        v /= np.linalg.norm(v)
        x0 = rng.uniform(1.5, 4) * r * u + 0.1 * r * v
        x1 = -rng.uniform(1.5, 4) * r * u + 0.1 * r * v
        wlen, t0, t1 = _one(x0, x1, r)
        assert wlen[0] > 0
        total = np.linalg.norm(t0[0] - x0) + wlen[0] + np.linalg.norm(x1 - t1[0])
        assert total == pytest.approx(_wrapped_length(x0, x1, r), rel=1e-12)
        # tangent points on the sphere, the straight pieces tangent to it
        for t, x in ((t0[0], x0), (t1[0], x1)):
            assert np.linalg.norm(t) == pytest.approx(r, rel=1e-12)
            assert abs(np.dot(t, x - t)) < 1e-12


def test_no_wrap_cases_and_the_side_site():
    r = 0.02
    # the segment misses the sphere: straight
    assert _one([-0.05, 0.03, 0], [0.05, 0.03, 0], r)[0][0] == -1
    # a site inside the sphere: straight
    assert _one([-0.01, 0.0, 0], [0.05, 0.0, 0.001], r)[0][0] == -1
    # the segment misses it, but a side site on the other side pulls the path round
    side_far = [0.0, -0.05, 0.0]
    wlen, t0, t1 = _one([-0.05, 0.03, 0], [0.05, 0.03, 0], r, side=side_far)
    assert wlen[0] > 0 and t0[0, 1] < 0 and t1[0, 1] < 0
    # a side site on the segment's side leaves it straight
    assert _one([-0.05, 0.03, 0], [0.05, 0.03, 0], r, side=[0.0, 0.05, 0.0])[0][0] == -1
    # through the sphere, the side site picks the side
    up = _one([-0.05, 0.001, 0], [0.05, 0.001, 0], r, side=[0, 0.05, 0])
    down = _one([-0.05, 0.001, 0], [0.05, 0.001, 0], r, side=[0, -0.05, 0])
    assert up[1][0, 1] > 0 and down[1][0, 1] < 0
    # without a side site, the shorter way round
    free = _one([-0.05, 0.001, 0], [0.05, 0.001, 0], r)
    assert free[1][0, 1] > 0 and free[0][0] == pytest.approx(up[0][0])


def test_cylinder_wrap_is_a_helix():
    r = 0.02
    R = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # axis along world x
    x0, x1 = np.array([0.01, -0.05, 0.002]), np.array([0.04, 0.05, 0.002])
    wlen, t0, t1 = _one(x0, x1, r, "cylinder", R=R)
    total = np.linalg.norm(t0[0] - x0) + wlen[0] + np.linalg.norm(x1 - t1[0])
    # across the axis (world y-z) the shortest path round the circle, unrolled with the axial rise
    planar = _wrapped_length(np.array([x0[1], x0[2]]), np.array([x1[1], x1[2]]), r)
    assert total == pytest.approx(np.hypot(planar, x1[0] - x0[0]), rel=1e-12)
    for t in (t0[0], t1[0]):
        assert np.hypot(t[1], t[2]) == pytest.approx(r, rel=1e-12)


def test_inside_wrap_touches_the_circle_where_the_path_is_stationary():
    r = 0.02
    x0, x1 = np.array([0.03, -0.025, 0.0]), np.array([0.035, 0.03, 0.0])
    wlen, t0, t1 = _one(x0, x1, r, side=[0.005, 0.0, 0.0])  # side site inside: inside wrap
    assert wlen[0] == 0 and np.allclose(t0, t1)
    assert np.linalg.norm(t0[0]) == pytest.approx(r, rel=1e-9)
    total = np.linalg.norm(t0[0] - x0) + np.linalg.norm(x1 - t0[0])
    # the path through a point of the circle is stationary there: the nearest local minimum
    ang = np.arctan2(t0[0, 1], t0[0, 0]) + np.linspace(-0.3, 0.3, 20001)
    c = r * np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    brute = np.linalg.norm(c - x0, axis=1) + np.linalg.norm(x1 - c, axis=1)
    assert total == pytest.approx(brute.min(), abs=1e-10)
    # the segment crosses the circle: no inside wrap
    assert _one([0.03, -0.005, 0], [-0.03, 0.005, 0], r, side=[0.005, 0.0, 0.0])[0][0] == -1


def test_wrap_object_validation():
    with pytest.raises(ValueError, match="sphere"):
        WrapObject("torus", "b", np.zeros(3), I3, 0.01)
    with pytest.raises(ValueError, match="radius"):
        WrapObject("sphere", "b", np.zeros(3), I3, 0.0)
    with pytest.raises(ValueError, match="rotation"):
        WrapObject("sphere", "b", np.zeros(3), 2 * I3, 0.01)
    with pytest.raises(ValueError, match="wrap entries"):
        MuscleGeometric(("q0",), (("ground", np.zeros(3)), ("b", np.zeros(3))), ())


def _arm():
    """Two hinges (the second coupled to a dependent joint) and a path over a sphere and a cylinder."""
    z = np.zeros(3)

    def body(name, parent, coord, axis, t):
        return BodySpec(name, parent, "revolute", coord, np.asarray(axis, float), np.asarray(t, float), I3, 1.0,
                        z, 0.01 * I3)

    from pmfc.skeleton import JointFunction

    spec = SkeletonSpec(
        (body("upper", "ground", "sh", [0, 0, 1], [0, 0, 0]), body("girdle", "upper", "dep", [1, 0, 0], [0, -0.1, 0]),
         body("fore", "girdle", "el", [0, 0, 1], [0, -0.2, 0])),
        couplings={"dep": JointFunction("sh", np.zeros(0), np.zeros(1), np.array([[0.0, 0.3, 0.1]]))},
    )
    skel = Skeleton(spec, ("sh", "el"), np.array([0.0, -9.81, 0.0]))
    geo = MuscleGeometric(
        ("sh", "el"),
        (("ground", np.array([0.03, 0.05, 0.0])), ("girdle", np.array([0.02, -0.15, 0.01])),
         ("fore", np.array([0.015, -0.05, 0.0]))),
        (WrapObject("sphere", "upper", np.array([0.0, -0.02, 0.0]), I3, 0.015, ("upper", np.array([0.05, 0, 0]))),
         WrapObject("cylinder", "girdle", np.array([0.0, -0.1, 0.0]), I3, 0.012,
                    ("girdle", np.array([0.05, -0.1, 0])))),
        gear=1.5,
    )
    return skel, geo


def test_geometric_moment_arms_are_minus_length_derivatives():
    skel, geo = _arm()
    paths = PolynomialPaths(("sh", "el"), [geo], skeleton=skel)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1.0, 1.0, (40, 2))
    A = paths.moment_arms(Q)[:, :, 0]
    h = 1e-6
    checked = 0
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = h
        Lp, Lm, L0 = paths.lengths(Q + dq)[:, 0], paths.lengths(Q - dq)[:, 0], paths.lengths(Q)[:, 0]
        smooth = np.abs(Lp - 2 * L0 + Lm) < 1e-9  # away from a wrap switching on or off
        assert smooth.mean() > 0.8
        np.testing.assert_allclose(A[smooth, i], -(Lp - Lm)[smooth] / (2 * h), atol=1e-8)
        checked += smooth.sum()
    assert checked > 60
    # the gear scales the length
    plain = PolynomialPaths(("sh", "el"), [MuscleGeometric(geo.coordinates, geo.sites, geo.wraps)], skeleton=skel)
    np.testing.assert_allclose(paths.lengths(Q), 1.5 * plain.lengths(Q), rtol=1e-14)


def test_geometric_paths_need_their_skeleton():
    skel, geo = _arm()
    with pytest.raises(ValueError, match="need the skeleton"):
        PolynomialPaths(("sh", "el"), [geo])
    bad = MuscleGeometric(geo.coordinates, (("ground", np.zeros(3)), ("nowhere", np.zeros(3))), (None,))
    with pytest.raises(ValueError, match="lacks"):
        PolynomialPaths(("sh", "el"), [bad], skeleton=skel)
    # the model's skeleton must be the one the paths are evaluated on (the file writer and
    # reduce use the model's): none, or another, is an error
    paths = PolynomialPaths(("sh", "el"), [geo], skeleton=skel)
    other, _ = _arm()
    for spec in (None, other.spec):
        with pytest.raises(ValueError, match="give the model that skeleton"):
            pmfc.Model("arm", ("sh", "el"), ["m"], [1e-4], paths, gravity=[0, -9.81, 0], skeleton=spec)


def test_geometric_model_file_round_trip_and_reduce(tmp_path):
    skel, geo = _arm()
    model = pmfc.Model("arm", ("sh", "el"), ["m"], [1e-4], PolynomialPaths(("sh", "el"), [geo], skeleton=skel),
                       ranges=[[-1, 1], [-1, 1]], gravity=[0, -9.81, 0], skeleton=skel.spec)
    path = tmp_path / "arm.json"
    model.to_file(path)
    back = pmfc.Model.from_file(path)
    assert back.to_file(tmp_path / "again.json") is None
    assert (tmp_path / "again.json").read_text() == path.read_text()
    Q = np.random.default_rng(5).uniform(-1, 1, (10, 2))
    np.testing.assert_array_equal(back.moment_arms(Q), model.moment_arms(Q))
    np.testing.assert_array_equal(back.muscle_lengths(Q), model.muscle_lengths(Q))
    # held shoulder: the sub-model's path is the full one's at the held value
    sub = model.reduce(["el"], {"sh": 0.4})
    full = np.column_stack([np.full(10, 0.4), Q[:, 1]])
    np.testing.assert_allclose(sub.muscle_lengths(Q[:, 1:]), model.muscle_lengths(full), atol=1e-14)
    np.testing.assert_allclose(sub.moment_arms(Q[:, 1:])[:, 0], model.moment_arms(full)[:, 1], atol=1e-14)
    doc = path.read_text()
    assert '"type": "geometric"' in doc
    # a file whose path names a body the skeleton lacks
    import json

    d = json.loads(doc)
    d["muscles"][0]["length"]["sites"][0]["body"] = "nowhere"
    with pytest.raises(pmfc.ModelFileError, match="nowhere"):
        pmfc.io.modelfile.model_from_dict(d)


def test_wrap_takes_one_radius_per_row():
    """Rows with different radii (one call) give what one call per radius gives."""
    rng = np.random.default_rng(5)
    N = 400
    x0, x1 = rng.normal(size=(N, 3)) * 0.1, rng.normal(size=(N, 3)) * 0.1
    side = rng.normal(size=(N, 3)) * 0.06  # some inside the geom: inside wraps too
    r = rng.choice([0.02, 0.04, 0.07], size=N)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    xpos, xmat = np.zeros((N, 3)), np.repeat(R[None], N, axis=0)
    for kind in ("sphere", "cylinder"):
        for s in (None, side):
            wl, t0, t1 = wrap(x0, x1, xpos, xmat, r, kind, s)
            assert (wl > 0).any() and (wl < 0).any()
            for radius in np.unique(r):
                k = r == radius
                w1, u0, u1 = wrap(x0[k], x1[k], xpos[k], xmat[k], float(radius), kind, None if s is None else s[k])
                np.testing.assert_array_equal(wl[k], w1)
                on = w1 >= 0
                np.testing.assert_array_equal(t0[k][on], u0[on])
                np.testing.assert_array_equal(t1[k][on], u1[on])


def test_upper_limb_geometric_muscles_together_equal_each_alone():
    """The batched evaluation of all geometric muscles equals path_kinematics muscle by muscle."""
    model = pmfc.load_model("upper_limb")
    paths = model.paths
    assert isinstance(paths, PolynomialPaths)
    geo = [j for j, p in enumerate(paths.polynomials) if isinstance(p, MuscleGeometric)]
    assert len(geo) >= 10
    rng = np.random.default_rng(11)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    Q = lo + (hi - lo) * rng.random((300, len(lo)))
    L, A = model.muscle_lengths(Q), model.moment_arms(Q)
    muscles = [paths.polynomials[j] for j in geo]
    tendons = SpatialTendons([(m.sites, m.wraps) for m in muscles])
    bodies = sorted(set().union(*(m.bodies() for m in muscles)))
    frames = model.skeleton.body_frames(Q, bodies)
    _, _, wrapped = tendons.evaluate(frames)
    index = {c: i for i, c in enumerate(model.coordinates)}
    for n, (j, m) in enumerate(zip(geo, muscles, strict=True)):
        length, jac, on = path_kinematics(frames, m.sites, m.wraps)
        np.testing.assert_allclose(L[:, j], m.gear * length, rtol=0, atol=1e-12)
        crossed = [index[c] for c in m.coordinates]
        np.testing.assert_allclose(A[:, crossed, j], -m.gear * jac[:, crossed], rtol=0, atol=1e-12)
        others = np.setdiff1d(np.arange(len(index)), crossed)
        # about the coordinates it does not list, the exact Jacobian is zero (to rounding)
        assert np.abs(A[:, others, j]).max(initial=0.0) <= 1e-12
        np.testing.assert_array_equal(wrapped[:, tendons.wrap_path == n], on)
    # the postures exercise both sides of the wrapping decisions
    assert wrapped.any(axis=0).sum() >= 10 and (~wrapped).any(axis=0).sum() >= 10
