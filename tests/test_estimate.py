"""Crowninshield estimation: closed forms, certificates, backends, errors."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc
from pmfc import kkt
from pmfc.errors import InfeasibleTorqueError, SolverNotFoundError
from pmfc.estimation import capacity_shortfall, estimate_from_arrays
from pmfc.solvers import available_solvers
from pmfc.testing import assert_kkt


def one_joint(arms, pcsa):
    return pmfc.Model.from_arrays(np.array([arms], float), pcsa=pcsa)


# --- closed forms -------------------------------------------------------------------
def test_one_joint_unsaturated_closed_form():
    # f_j = PCSA_j^2 a_j eta for a_j > 0, eta = tau / sum_{a_k > 0} PCSA_k^2 a_k^2.
    arms = np.array([0.04, 0.02, -0.03, 0.01])
    pcsa = np.array([4e-4, 9e-4, 5e-4, 2e-4])
    tau = 3.0
    pos = arms > 0
    eta = tau / np.sum(pcsa[pos] ** 2 * arms[pos] ** 2)
    expected = np.where(pos, pcsa**2 * arms * eta, 0.0)
    est = pmfc.estimate(one_joint(arms, pcsa), [0.0], [tau])
    np.testing.assert_allclose(est.forces, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(est.eta, [eta], rtol=1e-10)
    assert est.active_set.tolist() == [kkt.FREE, kkt.FREE, kkt.ZERO, kkt.FREE]
    assert_kkt(est)
    np.testing.assert_allclose(est.objective, np.sum((expected / pcsa) ** 2), rtol=1e-12)


def test_one_joint_saturation_closed_form():
    # fmax = (70, 700) N. At tau = 5 N·m nothing saturates: f = (20, 400) N.
    # At tau = 10 N·m muscle 2 would need 800 N: it saturates at 700 N (7 N·m) and
    # muscle 1 makes the remaining 3 N·m alone: 60 N.
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    np.testing.assert_allclose(model.fmax, [70.0, 700.0])
    np.testing.assert_allclose(pmfc.estimate(model, [0.0], [5.0]).forces, [20.0, 400.0], rtol=1e-12)
    est = pmfc.estimate(model, [0.0], [10.0])
    np.testing.assert_allclose(est.forces, [60.0, 700.0], rtol=1e-12)
    assert est.active_set.tolist() == [kkt.FREE, kkt.SATURATED]


def test_zero_torque_gives_zero_forces():
    model = one_joint([0.05, -0.01, 0.02], [1e-4, 1e-3, 5e-4])
    est = pmfc.estimate(model, [0.0], [0.0])
    np.testing.assert_array_equal(est.forces, 0.0)
    assert_kkt(est)


def test_exponent_three_one_joint_closed_form():
    # r = 3: f_j = PCSA_j^(3/2) (2/3 a_j eta)^(1/2); solve the scalar equation for eta.
    arms = np.array([0.04, 0.02])
    pcsa = np.array([4e-4, 9e-4])
    tau = 2.0
    # tau = sum a_j PCSA_j^1.5 sqrt(2/3 a_j eta)  =>  sqrt(eta) = tau / sum(...)
    k = np.sum(arms * pcsa**1.5 * np.sqrt(2.0 / 3.0 * arms))
    eta = (tau / k) ** 2
    expected = pcsa**1.5 * np.sqrt(2.0 / 3.0 * arms * eta)
    est = pmfc.estimate(one_joint(arms, pcsa), [0.0], [tau], exponent=3.0)
    np.testing.assert_allclose(est.forces, expected, rtol=1e-9)
    np.testing.assert_allclose(est.eta, [eta], rtol=1e-7)


# --- infeasible torques and bad input -----------------------------------------------
def test_torque_beyond_capacity_names_joint_and_shortfall():
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])  # capacity 0.05*70 + 0.01*700 = 10.5 N·m
    with pytest.raises(InfeasibleTorqueError) as info:
        pmfc.estimate(model, [0.0], [11.5])
    err = info.value
    np.testing.assert_allclose(err.shortfall, [1.0], atol=1e-9)
    assert "q0" in str(err) and "short by 1" in str(err)
    with pytest.raises(InfeasibleTorqueError, match="q0"):
        pmfc.estimate(model, [0.0], [-0.1])  # no muscle extends this joint


def test_batch_infeasible_lists_frames():
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    with pytest.raises(InfeasibleTorqueError) as info:
        pmfc.estimate(model, [0.0], [[1.0], [12.0], [2.0], [-1.0]])
    assert info.value.frames.tolist() == [1, 3]
    np.testing.assert_allclose(info.value.shortfall, [[1.5], [-1.0]], atol=1e-9)


def test_capacity_shortfall_zero_inside():
    B = np.array([[3.5, 7.0]])
    np.testing.assert_allclose(capacity_shortfall(B, np.array([[10.0], [11.0]])), [[0.0], [0.5]], atol=1e-12)


@pytest.mark.parametrize(
    "q, tau, match",
    [
        ([np.nan], [1.0], "q must be finite"),
        ([0.0], [np.inf], "tau must be finite"),
        ([0.0, 0.0], [1.0], r"q must have shape \(1,\)"),
        ([0.0], [[1.0, 2.0]], r"tau must have shape \(1,\) or \(T, 1\)"),
    ],
)
def test_bad_input_names_argument(q, tau, match):
    with pytest.raises(ValueError, match=match):
        pmfc.estimate(one_joint([0.05], [1e-4]), q, tau)


def test_bad_exponent_and_solver():
    model = one_joint([0.05], [1e-4])
    with pytest.raises(ValueError, match="exponent must be"):
        pmfc.estimate(model, [0.0], [1.0], exponent=1.0)
    with pytest.raises(SolverNotFoundError, match="choose one of"):
        pmfc.estimate(model, [0.0], [1.0], solver="nope")
    if "quadprog" in available_solvers():
        with pytest.raises(SolverNotFoundError, match="exponent 2 only"):
            pmfc.estimate(model, [0.0], [1.0], exponent=3.0, solver="quadprog")


def test_frame_mismatch():
    model = one_joint([0.05], [1e-4])
    with pytest.raises(ValueError, match="frames"):
        pmfc.estimate(model, [[0.0], [0.0]], [[1.0], [1.0], [1.0]])


# --- every backend on one reference problem -----------------------------------------
REF_A = np.array([[0.03, -0.02, 0.01, 0.04, 0.0], [0.01, 0.02, -0.03, 0.0, 0.02]])
REF_PCSA = np.array([5e-4, 8e-4, 3e-4, 2e-4, 6e-4])


@pytest.mark.parametrize("solver", available_solvers(2.0))
def test_every_backend_agrees(solver):
    model = pmfc.Model.from_arrays(REF_A, pcsa=REF_PCSA)
    taus = np.array([[5.0, 2.0], [-3.0, 4.0], [4.0, -3.0], [0.5, 0.1]])
    ref = pmfc.estimate(model, [0.0, 0.0], taus, solver="newton")
    est = pmfc.estimate(model, [0.0, 0.0], taus, solver=solver)
    assert_kkt(est)
    np.testing.assert_allclose(est.forces, ref.forces, atol=1e-9 * model.fmax.max())
    assert est.solver.startswith(solver)


def test_batch_equals_frames_and_broadcasts():
    model = pmfc.Model.from_arrays(REF_A, pcsa=REF_PCSA)
    taus = np.array([[5.0, 2.0], [-3.0, 4.0], [4.0, -3.0]])
    est = pmfc.estimate(model, [0.0, 0.0], taus)
    assert est.is_batch and len(est) == 3 and est.forces.shape == (3, 5)
    for t in range(3):
        one = pmfc.estimate(model, [0.0, 0.0], taus[t])
        np.testing.assert_allclose(est.forces[t], one.forces, atol=1e-12)
        np.testing.assert_allclose(est.frame(t).forces, one.forces, atol=1e-12)
    np.testing.assert_allclose(est.force("m1"), est.forces[:, 1])
    with pytest.raises(pmfc.UnknownMuscleError, match="m1"):
        est.force("m11x")


def test_results_are_read_only():
    est = pmfc.estimate(pmfc.Model.from_arrays(REF_A, pcsa=REF_PCSA), [0.0, 0.0], [5.0, 2.0])
    with pytest.raises(ValueError):
        est.forces[0] = 1.0


def test_estimate_from_arrays_per_frame_moment_arms():
    rng = np.random.default_rng(3)
    A = REF_A[None] * rng.uniform(0.8, 1.2, (4, 2, 5))
    taus = np.array([[5.0, 2.0], [-3.0, 4.0], [2.0, -1.0], [0.5, 0.1]])
    est = estimate_from_arrays(A, taus, pcsa=REF_PCSA)
    for t in range(4):
        one = pmfc.estimate(pmfc.Model.from_arrays(A[t], pcsa=REF_PCSA), [0.0, 0.0], taus[t])
        np.testing.assert_allclose(est.forces[t], one.forces, atol=1e-9)


def test_overridden_fmax_changes_bounds_not_weights():
    # fmax (70, 500) N is no longer proportional to PCSA; the criterion still weighs by
    # PCSA. Capacity 0.05*70 + 0.01*500 = 8.5 N·m. At 8 N·m the unbounded optimum
    # (32, 640) N breaks muscle 2's bound: it saturates at 500 N, muscle 1 makes 3 N·m.
    model = pmfc.Model.from_arrays(np.array([[0.05, 0.01]]), pcsa=[1e-4, 1e-3], fmax=[70.0, 500.0])
    with pytest.raises(InfeasibleTorqueError):
        pmfc.estimate(model, [0.0], [10.0])
    est = pmfc.estimate(model, [0.0], [8.0])
    np.testing.assert_allclose(est.forces, [60.0, 500.0], rtol=1e-12)
    f = pmfc.response_forces(est.moment_arms, est.eta, pcsa=model.pcsa, fmax=model.fmax)
    np.testing.assert_allclose(f, est.forces, rtol=1e-12)


def test_degenerate_dual_converges():
    # Found by hypothesis: tau lies in the span of two of four muscles' moment arms and
    # the two others sit exactly at the kink a_j(nu) = 0 (weakly active). The damped
    # Newton iteration used to stall at a residual of 1e-9 because the dual's gain fell
    # below its rounding error; steps are now judged by the residual there.
    from pmfc.solvers.newton import solve_newton

    A = np.array([
        [-0.00980672129427117, -0.07193471038036364, -0.05752818724969681, 0.0],
        [-0.00079680124732589, 0.0, -0.04349311801232859, 0.0182346743712432],
        [-0.02505480942044788, -0.02774430907841677, 0.08361011379918756, 0.0],
    ])
    fmax = np.array([231.49444903031596, 945.5326518964648, 1252.5144612370093, 567.5956107106863])
    B = A * fmax
    tau = B @ np.array([0.4801710975767137, 0.0, 0.7839832744445179, 0.0])
    for k in (1.0, 0.7642244719090372):
        a, _, converged, iterations = solve_newton(B, k * tau[None], np.ones(4))
        assert converged[0] and iterations[0] < 20
        np.testing.assert_allclose(a[0], k * np.array([0.4801710975767137, 0, 0.7839832744445179, 0]),
                                   atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_single_frame_newton_gives_the_batched_answers(seed):
    # One frame with r = 2 runs an unbatched copy of the iteration (speed); it must give
    # the batched one's answers. Loads up to beyond the capacity, cold and warm starts,
    # and the kink step (no free muscle at the start).
    from pmfc.solvers.newton import solve_newton

    rng = np.random.default_rng(seed)
    M, N = int(rng.integers(1, 5)), int(rng.integers(3, 12))
    B = rng.normal(0, 1.0, (M, N)) * (rng.uniform(size=(M, N)) < 0.7)
    c = rng.uniform(0.2, 3.0, N)
    for load in (1e-6, 0.3, 0.9, 1.5):
        tau = B @ (load * rng.uniform(0, 1, N))
        starts = [None, rng.normal(0, 1, M), np.full(M, -1e3)]  # the last: every muscle at zero
        for nu0 in starts:
            one = solve_newton(B, tau[None], c, nu0=None if nu0 is None else nu0[None])
            two = solve_newton(B, np.stack([tau, tau]), c, nu0=None if nu0 is None else np.stack([nu0, nu0]))
            assert one[2][0] == two[2][0], (load, nu0)
            if one[2][0]:  # (beyond the capacity neither converges)
                # Rounding (dot against einsum) may tip a line search on a flat stretch, so
                # the paths, not the answers, may differ; multipliers only along directions
                # no free muscle sees: certified alike.
                np.testing.assert_allclose(one[0][0], two[0][0], rtol=0, atol=1e-12)
                rep, _, _ = kkt.certify(B, tau[None], one[0], c, 2.0, one[1])
                assert rep.ok, rep


@pytest.mark.parametrize("r", [1.2, 1.5, 3.0, 4.0, 10.0])
def test_newton_handles_any_exponent_and_load(r):
    """Found in review: for r > 2 the Newton iteration stalled at small loads (the
    dual's gain fell below an absolute rounding threshold) and frames went to cvxpy."""
    rng = np.random.default_rng(7)
    A = rng.normal(0, 0.03, (2, 6))
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 1e-3, 6))
    tau = (rng.uniform(0, 0.5, 6) * model.fmax) @ A.T
    ref = pmfc.estimate(model, [0.0, 0.0], tau, exponent=r)
    assert np.all(ref.activations < 1)
    for lam in np.logspace(-9, 0, 10):
        est = pmfc.estimate(model, [0.0, 0.0], lam * tau, exponent=r)
        assert est.solver == "newton"
        # Without active upper bounds the optimum is homogeneous: a(lam tau) = lam a(tau).
        np.testing.assert_allclose(est.activations, lam * ref.activations, rtol=1e-7, atol=1e-12)


def test_certificate_is_scale_free_for_high_exponents():
    """Found in review: stationarity was tested against max(1, |gradient|), so for r = 4
    any feasible answer with small activations passed."""
    B = np.array([[1.0, 1.0]])
    t = 1.5e-5
    good, *_ = pmfc.kkt.certify(B, np.array([[t]]), np.array([[t / 2, t / 2]]), np.ones(2), 3.0)
    bad, *_ = pmfc.kkt.certify(B, np.array([[t]]), np.array([[t, 0.0]]), np.ones(2), 3.0)
    assert good.ok and not bad.ok


def test_failed_backend_rows_are_never_returned(monkeypatch):
    from pmfc import solvers

    def broken(B, tau, c, r, *, lo=0.0):  # the backend interface (module docstring of pmfc.solvers)
        return np.full((tau.shape[0], c.shape[0]), np.nan), None, np.zeros(tau.shape[0], bool)

    monkeypatch.setitem(solvers._REGISTRY, "cvxpy", broken)
    model = pmfc.Model.from_arrays(np.array([[0.05, 0.01]]), pcsa=[1e-4, 1e-3])
    est = pmfc.estimate(model, [0.0], [0.0], solver="cvxpy")  # falls through to a real backend
    assert np.all(np.isfinite(est.forces)) and not est.solver.startswith("cvxpy")


def test_batch_of_one_broadcasts_and_empty_batches_are_errors():
    model = pmfc.Model.from_arrays(REF_A, pcsa=REF_PCSA)
    taus = np.array([[5.0, 2.0], [-3.0, 4.0]])
    est = pmfc.estimate(model, [[0.0, 0.0]], taus)
    assert est.forces.shape == (2, 5)
    with pytest.raises(ValueError, match="at least one frame"):
        pmfc.estimate(model, [0.0, 0.0], np.zeros((0, 2)))
    with pytest.raises(ValueError, match="muscles has 2 names"):
        estimate_from_arrays(REF_A, taus, pcsa=REF_PCSA, muscles=["a", "b"])


# --- the certificate in newton-metres, scales and parameters (hardening) ---------------
HUGE_A = np.array([[0.02, -0.02, 0.01], [0.0, 0.03, -0.03]])


def test_torque_residual_is_reported_in_newton_metres_and_required():
    est = pmfc.estimate(pmfc.Model.from_arrays(REF_A, pcsa=REF_PCSA), [0.0, 0.0], [5.0, 2.0])
    res = np.abs(est.forces @ REF_A.T - [5.0, 2.0]).max()
    assert est.kkt.torque_residual == pytest.approx(res, abs=1e-15)
    assert est.kkt.torque_tol == pytest.approx(1e-9 * (1.0 + 5.0)) and est.kkt.ok
    # A feasible-looking answer 1 N·m off fails, however large the joints' capacity.
    B = HUGE_A * 7e15
    rep, _, _ = kkt.certify(B, np.array([[1.0, 1.0]]), np.array([[1e-14, 0.0, 0.0]]), np.ones(3), 2.0)
    assert rep.primal[0] < 1e-9 and not rep.ok and rep.torque_residual[0] > 0.5


def test_huge_pcsa_is_a_scale_error_not_a_wrong_certificate():
    model = pmfc.Model.from_arrays(HUGE_A, pcsa=[1e10] * 3)
    with pytest.raises(pmfc.errors.ScaleError, match=r"pcsa has a value of 1e\+10 m²") as info:
        pmfc.estimate(model, [0.0, 0.0], [1.0, 1.0])
    assert isinstance(info.value, ValueError) and info.value.quantity == "pcsa"


def test_large_pcsa_within_range_meets_the_torque():
    model = pmfc.Model.from_arrays(HUGE_A, pcsa=[50.0] * 3)  # capacities ~1e6 N·m, torque 1 N·m
    est = pmfc.estimate(model, [0.0, 0.0], [1.0, 1.0])
    assert_kkt(est)
    np.testing.assert_allclose(est.forces @ HUGE_A.T, [1.0, 1.0], atol=2e-9)


@pytest.mark.parametrize("k", [1e-200, 1e200])
@pytest.mark.parametrize("what", ["pcsa", "moment_arms", "tau", "fmax", "specific_tension"])
def test_extreme_scales_name_the_quantity(what, k):
    A, tau = REF_A.copy(), np.array([5.0, 2.0])
    kw = {"pcsa": REF_PCSA.copy()}
    if what == "pcsa":
        kw["pcsa"] = REF_PCSA * k
    elif what == "moment_arms":
        A = A * k
    elif what == "tau":
        tau = tau * k
    elif what == "fmax":
        kw["fmax"] = REF_PCSA * pmfc.SPECIFIC_TENSION * k
    else:
        kw["specific_tension"] = pmfc.SPECIFIC_TENSION * k
    if what == "tau" and k < 1:
        assert estimate_from_arrays(A, tau, **kw).kkt.ok  # tiny torques are fine
        return
    with pytest.raises(pmfc.errors.ScaleError, match="outside") as info:
        estimate_from_arrays(A, tau, **kw)
    assert info.value.quantity == what


def test_bundled_scale_arm26_pcsa_times_1e12_is_an_error():
    model = pmfc.load_model("arm26")
    q = np.radians([10.0, 80.0])
    tau = model.joint_torques(q, hand_force=[0.0, -10.0, 0.0])
    A = model.paths.moment_arms(q[None])[0]
    with pytest.raises(pmfc.errors.ScaleError, match="pcsa"):
        estimate_from_arrays(A, tau, pcsa=model.pcsa * 1e12)
    est = estimate_from_arrays(A, tau, pcsa=model.pcsa * 1e4)  # 10 m², still meaningful
    assert_kkt(est)  # the torque within est.kkt.torque_tol among the rest


def test_capacity_shortfall_at_large_and_small_scales():
    B = np.array([[3.5, 7.0]])
    for k in (1e-9, 1e9):
        np.testing.assert_allclose(capacity_shortfall(B * k, np.array([[10.0], [11.0]]) * k),
                                   [[0.0], [0.5 * k]], atol=1e-9 * k)


@pytest.mark.parametrize("tol, err, match", [
    (-1, ValueError, "tol must be a finite number > 0"),
    (0.0, ValueError, "tol must be a finite number > 0"),
    (np.nan, ValueError, "tol must be a finite number > 0"),
    (np.inf, ValueError, "tol must be a finite number > 0"),
    ("x", TypeError, "tol must be a real number"),
    (None, TypeError, "tol must be a real number"),
    (True, TypeError, "tol must be a real number"),
    (1e-15, ValueError, r"tol must be within \[1e-12, 0.01\]"),
    (0.5, ValueError, r"tol must be within"),
])
def test_bad_tol_names_it(tol, err, match):
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    with pytest.raises(err, match=match):
        pmfc.estimate(model, [0.0], [5.0], tol=tol)
    with pytest.raises(err, match=match):
        estimate_from_arrays(np.array([[0.05, 0.01]]), [5.0], pcsa=[1e-4, 1e-3], tol=tol)


@pytest.mark.parametrize("exponent, err, match", [
    (1.0, ValueError, "exponent must be a finite number > 1"),
    (0.5, ValueError, "exponent must be a finite number > 1"),
    (-2, ValueError, "exponent must be a finite number > 1"),
    (np.nan, ValueError, "exponent must be a finite number > 1"),
    (np.inf, ValueError, "exponent must be a finite number > 1"),
    ("2", TypeError, "exponent must be a real number"),
    (None, TypeError, "exponent must be a real number"),
    (30, pmfc.errors.ScaleError, "exponent 30 is above 10"),
    (10.5, pmfc.errors.ScaleError, "exponent 10.5 is above 10"),
])
def test_bad_exponent_names_it(exponent, err, match):
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    with pytest.raises(err, match=match):
        pmfc.estimate(model, [0.0], [5.0], exponent=exponent)
    with pytest.raises(err, match=match):
        estimate_from_arrays(np.array([[0.05, 0.01]]), [5.0], pcsa=[1e-4, 1e-3], exponent=exponent)


def test_exponent_limit_itself_and_integers_work():
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    assert_kkt(pmfc.estimate(model, [0.0], [5.0], exponent=10))
    assert_kkt(pmfc.estimate(model, [0.0], [5.0], exponent=np.int64(3)))


@pytest.mark.parametrize("solver", [2, ["newton"], b"newton"])
def test_solver_of_the_wrong_type_names_it(solver):
    model = one_joint([0.05, 0.01], [1e-4, 1e-3])
    with pytest.raises(TypeError, match="solver must be a backend name"):
        pmfc.estimate(model, [0.0], [5.0], solver=solver)


@pytest.mark.parametrize("kw, err, match", [
    ({"specific_tension": -1.0}, ValueError, "specific_tension must be a positive finite"),
    ({"specific_tension": np.nan}, ValueError, "specific_tension must be a positive finite"),
    ({"specific_tension": "x"}, TypeError, "specific_tension must be a real number"),
    ({"pcsa": "ab"}, TypeError, "pcsa must be an array of numbers"),
    ({"pcsa": [1e-4, 0.0]}, ValueError, "pcsa must be 2 positive finite"),
    ({"fmax": [70.0, -1.0]}, ValueError, "fmax must be 2 positive finite"),
    ({"fmax": ["a", "b"]}, TypeError, "fmax must be an array of numbers"),
    ({"muscles": "ab"}, TypeError, "muscles must be a sequence of muscle names"),
    ({"coordinates": [3]}, TypeError, r"coordinates\[0\] must be a coordinate name \(a string\), got int 3"),
])
def test_estimate_from_arrays_parameters_named(kw, err, match):
    args = {"pcsa": [1e-4, 1e-3], **kw}
    with pytest.raises(err, match=match):
        estimate_from_arrays(np.array([[0.05, 0.01]]), [5.0], **args)


def test_estimate_from_arrays_moment_arms_of_strings():
    with pytest.raises(TypeError, match="moment_arms must be an array of numbers"):
        estimate_from_arrays([["a", "b"]], [5.0], pcsa=[1e-4, 1e-3])


@pytest.mark.parametrize("B, tau, match", [
    (np.array([[np.nan, 1.0]]), np.array([[1.0]]), "B must be finite"),
    (np.ones(3), np.array([[1.0]]), "B must be finite, of shape"),
    (np.ones((1, 2)), np.array([1.0]), r"tau must have shape \(T, 1\)"),
    (np.ones((2, 1, 2)), np.ones((3, 1)), r"tau must have shape \(T, 1\) with T = 2"),
    (np.ones((1, 2)), np.array([[np.inf]]), "tau must be finite"),
])
def test_capacity_shortfall_checks_its_arguments(B, tau, match):
    with pytest.raises(ValueError, match=match):
        capacity_shortfall(B, tau)
