"""The straightforward cvxpy formulation (any exponent > 1), one frame at a time.

``min sum_j c_j a_j^r  s.t.  B a = tau, 0 <= a <= 1``; exponent 2 as a weighted sum
of squares, other exponents through ``cp.power`` (a power cone). Slow (milliseconds
per frame) but independent of pmfc's own method: the reference of the tests and the
baseline of the benchmarks.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

__all__ = ["solve_cvxpy"]


def solve_cvxpy(
    B: np.ndarray, tau: np.ndarray, c: np.ndarray, r: float, *, solver: str | None = None
) -> tuple[np.ndarray, None, np.ndarray]:
    """Solve each frame with cvxpy; returns activations (T, N), ``None``, success flags."""
    T, _ = tau.shape
    N = c.shape[0]
    a_var = cp.Variable(N)
    B_par = cp.Parameter((tau.shape[1], N))
    tau_par = cp.Parameter(tau.shape[1])
    if r == 2.0:
        objective = cp.sum_squares(cp.multiply(np.sqrt(c), a_var))
    else:
        objective = cp.sum(cp.multiply(c, cp.power(a_var, r)))
    prob = cp.Problem(cp.Minimize(objective), [B_par @ a_var == tau_par, a_var >= 0, a_var <= 1])
    a = np.full((T, N), np.nan)
    ok = np.zeros(T, dtype=bool)
    for t in range(T):
        B_par.value = B[t] if B.ndim == 3 else B
        tau_par.value = tau[t]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # inaccurate answers are certified (and polished) later
                prob.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if a_var.value is not None and prob.status in ("optimal", "optimal_inaccurate"):
            a[t] = np.clip(a_var.value, 0.0, 1.0) if prob.status == "optimal" else a_var.value
            ok[t] = prob.status == "optimal"
    return a, None, ok
