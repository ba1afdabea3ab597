"""Planning on random small models: sound, and the verdict is a proof (hypothesis)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import pmfc
from pmfc.errors import InfeasibleTorqueError


@st.composite
def planning_problems(draw):
    """Random model (N <= 8, M <= 3), a feasible task torque, 1-3 targets, maybe a device."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    M = draw(st.integers(1, 3))
    N = draw(st.integers(M + 1, 8))
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.8)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 1e-3, N))
    act = rng.uniform(0, 0.6, N) * (rng.uniform(size=N) < 0.8)
    tau = (act * model.fmax) @ A.T
    kind = draw(st.sampled_from(["ideal", "unactuated", "bounded"]))
    if kind == "ideal":
        device = None
    elif kind == "unactuated":
        device = pmfc.IdealDevice(joints=list(model.coordinates[: max(0, M - 1)]))
    else:
        K = draw(st.integers(1, 3))
        E = rng.normal(0.0, 0.05, (M, K))
        device = pmfc.LinearDevice(E, 0.0, rng.uniform(20.0, 200.0, K))
    n_t = draw(st.integers(1, min(3, N)))
    chosen = rng.choice(N, n_t, replace=False)
    gammas = rng.uniform(0.0, 2.0, n_t)
    gammas[rng.uniform(size=n_t) < 0.15] = 0.0
    # Muscles idle in the nominal state get an absolute target (a ratio of 0 N is an error).
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    targets = {
        model.muscles[j]: float(g) if f0[j] > 1e-6 * model.fmax[j] else pmfc.Activation(float(g) / 4)
        for j, g in zip(chosen, gammas, strict=True)
    }
    return model, tau, targets, device


def brute_force_feasible(model, tau, idx, alpha, device) -> bool:
    """Independent verdict: one LP per pattern of all muscles (3^N of them)."""
    ts = (device or pmfc.IdealDevice()).torque_set(model, np.zeros(model.n_coordinates))
    B = model.paths.A * model.fmax
    H = (B / 2.0).T
    M, N, K = model.n_coordinates, model.n_muscles, ts.E.shape[1]
    target = dict(zip(idx.tolist(), alpha.tolist(), strict=True))
    if any(al > 1 + 1e-9 for al in alpha):
        return False
    for pattern in itertools.product((-1, 0, 1), repeat=N):
        # variables nu (M), p (K); a is determined by the pattern
        A_ub, b_ub, A_eq, b_eq = [], [], [], []
        a_const = np.zeros(N)
        a_lin = np.zeros((N, M))
        ok = True
        for j, s in enumerate(pattern):
            if j in target:
                al = target[j]
                want = -1 if al <= 1e-9 else 1 if al >= 1 - 1e-9 else 0
                if s != want:
                    ok = False
                    break
            if s == -1:
                A_ub.append(np.r_[H[j], np.zeros(K)])
                b_ub.append(0.0)
            elif s == 1:
                A_ub.append(np.r_[-H[j], np.zeros(K)])
                b_ub.append(-1.0)
                a_const[j] = 1.0
            else:
                A_ub.append(np.r_[-H[j], np.zeros(K)])
                b_ub.append(0.0)
                A_ub.append(np.r_[H[j], np.zeros(K)])
                b_ub.append(1.0)
                a_lin[j] = H[j]
            if j in target and s == 0:
                A_eq.append(np.r_[H[j], np.zeros(K)])
                b_eq.append(target[j])
        if not ok:
            continue
        # B a(nu) + E p = tau
        A_eq.extend(np.hstack([B @ a_lin, ts.E]))
        b_eq.extend(tau - B @ a_const)
        bounds = [(None, None)] * M + [
            (None if not np.isfinite(lo) else lo, None if not np.isfinite(hi) else hi)
            for lo, hi in zip(ts.lower, ts.upper, strict=True)]
        res = linprog(np.zeros(M + K), A_ub=np.array(A_ub) if A_ub else None, b_ub=b_ub or None,
                      A_eq=np.array(A_eq), b_eq=b_eq, bounds=bounds, method="highs")
        if res.status == 0:
            return True
    return False


def run(model, tau, targets, device, **kw):
    return pmfc.plan(model, np.zeros(model.n_coordinates), tau, targets, device=device, **kw)


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_fast_and_exact_verdicts_agree_and_plans_verify(problem):
    model, tau, targets, device = problem
    fast = run(model, tau, targets, device)
    exact = run(model, tau, targets, device, exact=True)
    event(f"{type(device).__name__ if device else 'ideal'}: {fast.status}")
    assert fast.status == exact.status
    for p in (fast, exact):
        if p.feasible:
            v = p.verify()
            assert v.ok, v
            for t in p.targets:
                assert abs(t.relative_error) <= 1e-6
            np.testing.assert_allclose(p.tau_human + p.tau_assist, p.tau_task, atol=1e-9)
            k = p.certificate["pattern_qp_kkt"]  # optimal within its pattern
            if np.isfinite(k["primal"]):
                assert k["primal"] <= 1e-7 and k["dual"] <= 1e-6 and abs(k["gap"]) <= 1e-6, k
    if fast.feasible:  # exact is the global optimum (up to the solver's 1e-10 proximal term)
        assert exact.nontarget_change <= fast.nontarget_change + 1e-7 * max(1.0, fast.nontarget_change)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(planning_problems())
def test_verdict_matches_brute_force_enumeration(problem):
    model, tau, targets, device = problem
    if model.n_muscles > 6:
        return
    fast = run(model, tau, targets, device)
    idx = np.array([model.muscle_index(t.muscle) for t in fast.targets])
    alpha = np.array([t.wanted for t in fast.targets]) / model.fmax[idx]
    assert fast.feasible == brute_force_feasible(model, tau, idx, alpha, device)


def test_nominal_infeasible_torque_raises():
    model = pmfc.Model.from_arrays(np.array([[0.05, 0.01]]), pcsa=[1e-4, 1e-3])
    with pytest.raises(InfeasibleTorqueError):
        pmfc.plan(model, [0.0], [100.0], {"m0": 0.5})


# Cases hypothesis found, kept as explicit regressions (each once broke the search).
REGRESSIONS = [
    # A null-space basis entry of 2e-16 let the objective pull y to 1e14, where rounding
    # broke the free target (the re-solve check caught it): y now always has a proximal term.
    ([[-0.0, -0.021743578195805656, 0.0], [0.018479516150692054, -0.035661382766485734, -0.061267508207532746]],
     [0.000973048468397675, 0.0008161820353822516, 0.00016463908833969635],
     [-0.6842715182964726, 4.673763118447366], {"m2": pmfc.Activation(0.011014430823587551), "m1": 0.0}),
    # A rounding-level coefficient (1e-17 y <= -0.5) made an infeasible node look feasible
    # for y = 1e17: rounding-level entries of H Z are now exact zeros.
    ([[0.0, -0.0, -0.027151736135713984, -0.0], [0.009437146334662664, -0.0, 0.04618627722572002, 0.019144676195904185],
      [0.0, 0.03023785815770948, 0.061909733717960984, -0.023386460329457487]],
     [0.00027040677600357433, 0.000566641548228653, 0.00020347088478565005, 0.0001371637590231348],
     [-1.6730377723714127, 3.1158305010073906, 6.565148337343896],
     {"m3": 1.8506044891307678, "m0": 1.9933162581235113}),
]


@pytest.mark.parametrize("A, pcsa, tau, targets", REGRESSIONS)
def test_regressions_found_by_hypothesis(A, pcsa, tau, targets):
    model = pmfc.Model.from_arrays(np.array(A), pcsa=pcsa)
    fast = run(model, np.array(tau), targets, None)
    exact = run(model, np.array(tau), targets, None, exact=True)
    assert fast.status == exact.status
    idx = np.array([model.muscle_index(t.muscle) for t in fast.targets])
    alpha = np.array([t.wanted for t in fast.targets]) / model.fmax[idx]
    if model.n_muscles <= 6:
        assert fast.feasible == brute_force_feasible(model, np.array(tau), idx, alpha, None)
    for p in (fast, exact):
        if p.feasible:
            assert p.verify().ok
