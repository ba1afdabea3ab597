"""MuscleRegions lengths: square roots of radicands, regions picked by switch signs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pmfc
from pmfc.errors import ModelFileError
from pmfc.io._sampling import training_points
from pmfc.io.modelfile import model_from_dict, model_to_dict
from pmfc.io.pathfit import fit_path, fit_regions
from pmfc.paths import ROOT_FLOOR, MusclePolynomial, MuscleRegions, PolynomialPaths

C2 = ("s", "e")


def _poly(coords, coef_by_exp):
    """A polynomial in the raw coordinates (center 0, scale 1) from {exponents: coefficient}."""
    exps = np.array(list(coef_by_exp), dtype=int).reshape(len(coef_by_exp), len(coords))
    return MusclePolynomial(tuple(coords), np.zeros(len(coords)), np.ones(len(coords)), exps,
                            np.array(list(coef_by_exp.values()), float))


def _toy():
    """Region 0 where s - e < 0: 0.2 + sqrt(9e-4 (s - 0.3)^2 + 1e-6); region 1: 0.25 + 0.01 s e."""
    piece0 = _poly(C2, {(0, 0): 0.2})
    piece1 = _poly(C2, {(0, 0): 0.25, (1, 1): 0.01})
    rad = _poly(("s",), {(0,): 8.1e-5 + 1e-6, (1,): -5.4e-4, (2,): 9e-4})  # 9e-4 (s - 0.3)^2 + 1e-6
    switch = _poly(C2, {(1, 0): 1.0, (0, 1): -1.0})  # s - e
    return MuscleRegions(C2, (piece0, piece1), ((0,), ()), (rad,), (switch,), np.array([0, 1]))


def _want(Q):
    s, e = Q[:, 0], Q[:, 1]
    first = s - e < 0
    root = np.sqrt(9e-4 * (s - 0.3) ** 2 + 1e-6)
    L = np.where(first, 0.2 + root, 0.25 + 0.01 * s * e)
    As = np.where(first, -9e-4 * (s - 0.3) / root, -0.01 * e)
    Ae = np.where(first, 0.0, -0.01 * s)
    return L, np.stack([As, Ae], axis=1)


def _model(regions, plain=True):
    polys = [regions] + ([_poly(C2, {(0, 0): 0.3, (1, 0): -0.02})] if plain else [])
    return pmfc.Model("toy", C2, ("reg", "plain")[:len(polys)], [1e-4] * len(polys), PolynomialPaths(C2, polys),
                      ranges=[[-1.0, 1.0], [-1.0, 1.0]])


def test_regions_lengths_and_moment_arms():
    model = _model(_toy())
    Q = np.random.default_rng(0).uniform(-1, 1, (200, 2))
    L, A = _want(Q)
    np.testing.assert_allclose(model.muscle_lengths(Q)[:, 0], L, atol=1e-15)
    np.testing.assert_allclose(model.moment_arms(Q)[:, :, 0], A, atol=1e-12)
    np.testing.assert_allclose(model.moment_arms(Q)[:, 0, 1], 0.02)  # the plain muscle is untouched
    # the moment arms are the derivatives of the lengths inside each region
    h = 1e-7
    far = np.abs(Q[:, 0] - Q[:, 1]) > 1e-3
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = h
        fd = -(model.muscle_lengths(Q + dq) - model.muscle_lengths(Q - dq))[:, 0] / (2 * h)
        np.testing.assert_allclose(model.moment_arms(Q)[far, i, 0], fd[far], atol=1e-6)
    # one posture at a time gives the same
    np.testing.assert_allclose(model.moment_arms(Q[3]), model.moment_arms(Q[3:4])[0])


def test_regions_floor_and_validation():
    r = _toy()
    low = MuscleRegions(C2, r.pieces[:1], ((0,),), (_poly(("s",), {(0,): -1.0}),))
    paths = PolynomialPaths(C2, [low])
    np.testing.assert_allclose(paths.lengths(np.zeros((1, 2)))[0, 0], 0.2 + np.sqrt(ROOT_FLOOR))
    np.testing.assert_array_equal(paths.moment_arms(np.zeros((1, 2))), 0.0)
    with pytest.raises(ValueError, match="table"):
        MuscleRegions(C2, r.pieces, r.roots, r.radicands, r.switches, np.array([0]))
    with pytest.raises(ValueError, match="index"):
        MuscleRegions(C2, r.pieces, r.roots, r.radicands, r.switches, np.array([0, 2]))
    with pytest.raises(ValueError, match="radicands"):
        MuscleRegions(C2, r.pieces, ((1,), ()), r.radicands, r.switches, r.table)
    with pytest.raises(ValueError, match="subset"):
        MuscleRegions(("s",), r.pieces, r.roots, r.radicands, r.switches, r.table)


def test_regions_file_round_trip_and_errors(tmp_path):
    model = _model(_toy())
    model.to_file(tmp_path / "r.json")
    back = pmfc.Model.from_file(tmp_path / "r.json")
    Q = np.random.default_rng(1).uniform(-1, 1, (50, 2))
    np.testing.assert_array_equal(back.muscle_lengths(Q), model.muscle_lengths(Q))
    np.testing.assert_array_equal(back.moment_arms(Q), model.moment_arms(Q))
    doc = model_to_dict(model)
    assert doc["muscles"][0]["length"]["type"] == "regions"
    for path, value, where in (
        (("table",), [0, 1, 1], "table"),
        (("table",), [0, 5], "table"),
        (("pieces", 0, "roots"), [3], "pieces\\[0\\].roots"),
        (("radicands", 0, "coordinates"), ["e", "x"], "radicands\\[0\\].coordinates"),
        (("radicands", 0, "type"), "piecewise", "radicands\\[0\\].type.*'polynomial'"),
        (("pieces", 0), {"coordinates": ["e"], "center": [0], "scale": [1], "degree": 1, "coefficients": [0, 1]},
         "pieces\\[0\\].coordinates': unknown field"),
        (("pieces", 0, "root"), [0], "pieces\\[0\\].root': unknown field; did you mean 'roots'"),
        (("pieces", 0, "roots"), [0, 0], "pieces\\[0\\].roots.*twice"),
        (("pieces", 0, "length", "exponents"), [[0], [1]], "pieces\\[0\\].length.degree.*not both"),
        (("coordinates",), ["e", "e"], "length.coordinates\\[1\\].*twice"),
        (("table",), [0.5, 1], "table.*integers"),
        (("switch",), [], "length.switch': unknown field; did you mean 'switches'"),
    ):
        bad = json.loads(json.dumps(doc))
        node = bad["muscles"][0]["length"]
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        with pytest.raises(ModelFileError, match=where):
            model_from_dict(bad, "bad.json")


def test_regions_reduce_holds_switches():
    model = _model(_toy(), plain=False)
    s = np.linspace(-1, 1, 41)[:, None]
    for held in (-0.5, 0.2, 0.7):
        sub = model.reduce(["s"], {"e": held})
        Q = np.column_stack([s[:, 0], np.full(len(s), held)])
        np.testing.assert_allclose(sub.muscle_lengths(s), model.muscle_lengths(Q), atol=1e-15)
        np.testing.assert_allclose(sub.moment_arms(s)[:, 0], model.moment_arms(Q)[:, 0], atol=1e-12)
        # holding s makes the switch a constant: it is dropped and its region kept
        sub_e = model.reduce(["e"], {"s": held})
        reg = sub_e.paths.polynomials[0]
        assert isinstance(reg, MuscleRegions) and len(reg.switches) == 1  # s - e still moves with e
        assert reg.coordinates == ("e",)
        Qe = np.column_stack([np.full(len(s), held), s[:, 0]])
        np.testing.assert_allclose(sub_e.muscle_lengths(s), model.muscle_lengths(Qe), atol=1e-15)
        np.testing.assert_allclose(sub_e.moment_arms(s)[:, 0], model.moment_arms(Qe)[:, 1], atol=1e-12)
    only_s = MuscleRegions(C2, _toy().pieces, _toy().roots, _toy().radicands,
                           (_poly(("s",), {(1,): 1.0, (0,): -0.1}),), np.array([0, 1]))
    m2 = _model(only_s, plain=False)
    for held, piece in ((0.0, 0), (0.5, 1)):
        reg = m2.reduce(["e"], {"s": held}).paths.polynomials[0]
        assert reg.switches == () and reg.table.tolist() == [piece]


class _ToyStructure:
    """A path with one straight span (radicand) that a wrap takes over where s > e."""

    radicand_names = ["span"]
    decision_names = ["wrap.margin", "wrap.sides"]
    side_decisions = [False, True]

    def sample(self, Q):
        s, e = Q[:, 0], Q[:, 1]
        R = (9e-4 * (s - 0.3) ** 2 + 1e-6)[:, None]
        dR = np.zeros((len(Q), 2, 1))
        dR[:, 0, 0] = 1.8e-3 * (s - 0.3)
        D = np.column_stack([e - s, np.ones(len(Q))])
        return R, dR, D

    def regions(self, signs, merge_sides):
        return np.where(signs[:, 0], 0, 2)

    def roots(self, code):
        return (0,) if code == 0 else ()


class _ToySampler:
    lo, hi, default, n_muscles = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.zeros(2), 1

    def sample(self, Q, coords, which):
        L, A = _want(Q)
        return L[:, None], A[:, list(coords), None]

    def lengths(self, Q, which):
        return _want(Q)[0][:, None]


def test_fit_regions_beats_a_polynomial():
    sampler, structure = _ToySampler(), _ToyStructure()
    lo, hi = sampler.lo, sampler.hi
    Q = lo + (hi - lo) * (training_points(2, 900, 0) + 1) / 2
    Qt = lo + (hi - lo) * np.random.default_rng(2).random((400, 2))
    (L, A), (Lt, At) = _want(Q), _want(Qt)
    plain = fit_path(list(C2), lo, hi, Q, L, A, Q_test=Qt, lengths_test=Lt, moment_arms_test=At, max_degree=8)
    regions, stats = fit_regions(sampler, structure, 0, [0, 1], list(C2), (Q, L, A, Qt, Lt, At), plain.polynomial,
                                 rng=np.random.default_rng(3), max_degree=8, structure_samples=900,
                                 region_samples=300)
    assert stats["variant"] == "regions" and isinstance(regions, MuscleRegions)
    assert stats["holdout_wrong_region"] < 0.02
    assert stats["holdout_by_variant"]["regions"]["within_1mm"] > stats["holdout_by_variant"]["plain"]["within_1mm"]
    got = PolynomialPaths(C2, [regions]).moment_arms(Qt)[:, :, 0]
    err = np.abs(got - At)
    assert np.mean(err <= 1e-3) >= 0.97 and np.median(err) < 1e-4
