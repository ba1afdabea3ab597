"""Property tests of the estimator on random models (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pmfc
from pmfc.solvers import available_solvers
from pmfc.solvers.cvxpy_ import solve_cvxpy
from pmfc.solvers.qpsolvers_ import solve_qpsolvers

SETTINGS = settings(max_examples=150, deadline=None)


@st.composite
def problems(draw, max_joints=4, max_muscles=10):
    """A random model, and a feasible batch of torques made from random activations."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    M = draw(st.integers(1, max_joints))
    N = draw(st.integers(M, max_muscles))
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.8)
    pcsa = rng.uniform(1e-4, 2e-3, N)
    model = pmfc.Model.from_arrays(A, pcsa=pcsa)
    T = draw(st.integers(1, 6))
    act = rng.uniform(0, 1, (T, N)) * (rng.uniform(size=(T, N)) < 0.7)
    # A few frames right at full activation of some muscles (saturation cases).
    act[rng.uniform(size=(T, N)) < 0.1] = 1.0
    tau = (act * model.fmax) @ A.T
    return model, tau


@SETTINGS
@given(problems())
def test_certified_and_equal_to_an_independent_qp(problem):
    model, tau = problem
    est = pmfc.estimate(model, np.zeros(model.n_coordinates), tau)
    assert est.kkt.ok
    # Independent answer: quadprog (or daqp) without pmfc's certification or polish.
    backend = "quadprog" if "quadprog" in available_solvers() else "daqp"
    B = model.paths.A * model.fmax
    a, _, ok = solve_qpsolvers(B, tau, np.ones(model.n_muscles), 2.0, solver=backend)
    for t in np.flatnonzero(ok):
        np.testing.assert_allclose(est.forces[t], a[t] * model.fmax, atol=1e-7 * model.fmax.max())
    # Torque balance and bounds in newtons.
    np.testing.assert_allclose(est.forces @ model.paths.A.T, tau, atol=1e-9 * np.abs(B).sum())
    assert np.all(est.forces >= 0) and np.all(est.forces <= model.fmax)


@SETTINGS
@given(problems(), st.integers(0, 2**32 - 1))
def test_response_map_round_trip(problem, seed):
    """Random eta -> f*(eta) -> tau -> estimate gives f*(eta) back."""
    model, _ = problem
    rng = np.random.default_rng(seed)
    A = model.paths.A
    # Scale eta so that activations spread over [0, 1] and beyond (saturation).
    eta = rng.normal(size=(5, model.n_coordinates))
    s = eta @ A * model.pcsa**2 / model.fmax
    eta *= rng.uniform(0.2, 2.0, (5, 1)) / np.maximum(np.abs(s).max(axis=1, keepdims=True), 1e-30)
    f_star = pmfc.response_forces(A, eta, pcsa=model.pcsa, fmax=model.fmax)
    tau = f_star @ A.T
    est = pmfc.estimate(model, np.zeros(model.n_coordinates), tau)
    np.testing.assert_allclose(est.forces, f_star, atol=1e-9 * model.fmax.max())
    # The estimate's own multipliers reproduce its forces through the map.
    f_eta = pmfc.response_forces(A, est.eta, pcsa=model.pcsa, fmax=model.fmax)
    np.testing.assert_allclose(f_eta, est.forces, atol=1e-9 * model.fmax.max())


@SETTINGS
@given(problems(), st.floats(0.05, 1.0))
def test_homogeneous_while_no_bound_is_active(problem, k):
    model, tau = problem
    q = np.zeros(model.n_coordinates)
    est = pmfc.estimate(model, q, tau)
    unsaturated = ~np.any(est.active_set == pmfc.kkt.SATURATED, axis=1)
    if not unsaturated.any():
        return
    scaled = pmfc.estimate(model, q, k * tau[unsaturated])
    np.testing.assert_allclose(scaled.forces, k * est.forces[unsaturated], atol=1e-9 * model.fmax.max())


@settings(max_examples=25, deadline=None)
@given(problems(max_joints=3, max_muscles=6), st.sampled_from([1.5, 3.0]))
def test_other_exponents_match_cvxpy(problem, r):
    model, tau = problem
    tau = 0.5 * tau  # keep clear of the capacity boundary, where cvxpy is least accurate
    est = pmfc.estimate(model, np.zeros(model.n_coordinates), tau, exponent=r)
    assert est.kkt.ok
    B = model.paths.A * model.fmax
    a, _, ok = solve_cvxpy(B, tau, np.ones(model.n_muscles), r)
    # a^r is flat near zero, so cvxpy's forces are loosely determined there; its
    # criterion value is not: pmfc's must equal it to cvxpy's accuracy.
    ours = np.sum(est.activations**r, axis=1)
    for t in np.flatnonzero(ok):
        theirs = np.sum(np.clip(a[t], 0, 1) ** r)
        assert abs(ours[t] - theirs) <= 1e-6 * max(1.0, theirs)
        np.testing.assert_allclose(est.forces[t], a[t] * model.fmax, atol=1e-2 * model.fmax.max())


@pytest.mark.parametrize("r", [1.5, 2.0, 3.0])
def test_objective_is_minimal_against_feasible_perturbations(r):
    """No feasible direction in the null space of A lowers the criterion."""
    rng = np.random.default_rng(7)
    A = rng.normal(0, 0.03, (2, 6))
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(2e-4, 1e-3, 6))
    tau = (0.3 * model.fmax) @ A.T
    est = pmfc.estimate(model, [0.0, 0.0], tau, exponent=r)
    null = np.linalg.svd(A)[2][2:]
    for _ in range(200):
        d = rng.normal(size=null.shape[0]) @ null
        f = est.forces + 1e-3 * model.fmax.max() * d * rng.uniform()
        if np.all(f >= 0) and np.all(f <= model.fmax):
            assert np.sum((f / model.pcsa) ** r) >= est.objective * (1 - 1e-12)


@settings(max_examples=15, deadline=None)
@given(problems(max_joints=3, max_muscles=8))
def test_every_installed_backend_agrees_on_random_models(problem):
    model, tau = problem
    q = np.zeros(model.n_coordinates)
    ref = pmfc.estimate(model, q, tau)
    for name in available_solvers(2.0):
        est = pmfc.estimate(model, q, tau, solver=name)
        assert est.kkt.ok, name
        np.testing.assert_allclose(est.forces, ref.forces, atol=1e-8 * model.fmax.max(), err_msg=name)
