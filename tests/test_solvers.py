"""pmfc.solvers.highs: HiGHS called directly gives linprog's answers, per thread, silently."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy.optimize import linprog

from pmfc.solvers.highs import WarmLP, solve_lp, solve_lps


def random_lp(seed):
    rng = np.random.default_rng(seed)
    n, m_ub, m_eq = int(rng.integers(2, 9)), int(rng.integers(0, 8)), int(rng.integers(0, 3))
    A_ub, A_eq = rng.normal(size=(m_ub, n)), rng.normal(size=(m_eq, n))
    x0 = rng.uniform(-1, 1, n)  # feasible for half of the seeds
    shift = 0.0 if seed % 2 == 0 else 5.0
    b_ub = A_ub @ x0 + rng.uniform(0, 1, m_ub)
    b_eq = A_eq @ x0 + shift
    lb = np.where(rng.uniform(size=n) < 0.3, -np.inf, -1.0)
    ub = np.where(rng.uniform(size=n) < 0.3, np.inf, 1.0)
    return rng.normal(size=n), lb, ub, A_ub, b_ub, A_eq, b_eq


@pytest.mark.parametrize("method", ["highs", "highs-ds", "highs-ipm"])
def test_solve_lp_agrees_with_linprog(method):
    agree = {"optimal": 0, "infeasible": 0}
    for seed in range(40):
        c, lb, ub, A_ub, b_ub, A_eq, b_eq = random_lp(seed)
        ref = linprog(c, A_ub=A_ub if len(b_ub) else None, b_ub=b_ub if len(b_ub) else None,
                      A_eq=A_eq if len(b_eq) else None, b_eq=b_eq if len(b_eq) else None,
                      bounds=list(zip(np.where(np.isfinite(lb), lb, None), np.where(np.isfinite(ub), ub, None),
                                      strict=True)), method=method)
        got = solve_lp(c, lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, method=method)
        if ref.status == 0:
            assert got.status == "optimal", (seed, got.status)
            assert got.fun == pytest.approx(ref.fun, rel=1e-7, abs=1e-7)
            assert np.all(A_ub @ got.x <= b_ub + 1e-7) and np.allclose(A_eq @ got.x, b_eq, atol=1e-7)
            agree["optimal"] += 1
        elif ref.status == 2:
            assert got.status == "infeasible", (seed, got.status)
            agree["infeasible"] += 1
    assert agree["optimal"] >= 5 and agree["infeasible"] >= 5, agree


def test_several_costs_and_a_warm_lp_agree_with_cold_solves():
    """solve_lps (one model, several costs) and WarmLP (costs and bounds changed) against fresh solve_lp calls."""
    rng = np.random.default_rng(5)
    seen = {"optimal": 0, "infeasible": 0}
    for seed in range(30):
        c, lb, ub, A_ub, b_ub, A_eq, b_eq = random_lp(seed)
        costs = [c, rng.normal(size=len(c)), -c]
        many = solve_lps(costs, lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq)
        A = np.vstack([A_ub, A_eq])
        lo = np.concatenate([np.full(len(b_ub), -np.inf), b_eq])
        hi = np.concatenate([b_ub, b_eq])
        warm = WarmLP(A, lo, hi, lb, ub)
        for k, cost in enumerate(costs):
            for got in (many[k], warm.solve(cost)):
                ref = solve_lp(cost, lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq)
                assert got.status == ref.status, (seed, k, got.status, ref.status)
                if ref.status == "optimal":
                    assert got.fun == pytest.approx(ref.fun, rel=1e-7, abs=1e-7)
                seen[ref.status] = seen.get(ref.status, 0) + 1
        # New bounds on the same rows: a box around the origin, then the first bounds again.
        for bounds in ((np.full(len(c), -0.1), np.full(len(c), 0.1)), (lb, ub)):
            got = warm.solve(c, col_lo=bounds[0], col_hi=bounds[1], duals=True)
            ref = solve_lp(c, bounds[0], bounds[1], A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq)
            assert got.status == ref.status, (seed, got.status, ref.status)
            if ref.status == "optimal":
                assert got.fun == pytest.approx(ref.fun, rel=1e-7, abs=1e-7)
                assert got.col_dual is not None and got.row_dual is not None
    assert seen["optimal"] >= 10 and seen["infeasible"] >= 10, seen


def test_solve_lp_in_threads_gives_each_its_own_answer():
    problems = [random_lp(s) for s in range(0, 40, 2)]  # the feasible ones

    def one(pr):
        c, lb, ub, A_ub, b_ub, A_eq, b_eq = pr
        return solve_lp(c, lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq).fun

    problems = [pr for pr in problems if one(pr) is not None]  # some are unbounded
    assert len(problems) >= 8
    alone = [one(pr) for pr in problems]
    with ThreadPoolExecutor(4) as ex:
        together = list(ex.map(one, problems * 5))
    assert together == pytest.approx(alone * 5, rel=1e-9, abs=1e-12)


def test_highs_writes_nothing_to_stdout():
    code = ("import numpy as np; from pmfc.solvers.highs import solve_lp; "
            "print(solve_lp(np.ones(2), np.zeros(2), np.ones(2)).status)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out == "optimal\n"


def test_first_lps_of_many_threads_leave_stdout_open():
    """Found in review: the banner's silencing redirects file descriptor 1; threads that
    interleaved it could leave stdout closed for good (a later print was lost)."""
    code = ("import sys, threading; import numpy as np; sys.setswitchinterval(1e-7)\n"
            "from pmfc.solvers.highs import solve_lp\n"
            "bar = threading.Barrier(8)\n"
            "def go():\n"
            "    bar.wait(); solve_lp(np.ones(2), np.zeros(2), np.ones(2))\n"
            "ts = [threading.Thread(target=go) for _ in range(8)]\n"
            "[t.start() for t in ts]; [t.join() for t in ts]\n"
            "print('stdout open', flush=True)\n")
    for _ in range(8):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        assert out == "stdout open\n"
