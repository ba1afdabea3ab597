"""Linear feasibility, decided one way everywhere: rows at unit size, constant rows checked and dropped.

:func:`lp_verdict` is HiGHS's verdict on ``A x = b, G x <= h, lb <= x <= ub``;
:func:`point_exists` asks DAQP for the least-norm point of the same set (a quick guess,
never a proof). Both scale every row to a largest entry of 1 (:func:`unit_rows`), so a
tolerance of 1e-9 means the same for every row, and treat a row of rounding-level entries
(at most 1e-12 of the largest) as the constant it is.
"""

from __future__ import annotations

import daqp
import numpy as np

from .highs import solve_lp

__all__ = ["EmptyRow", "unit_rows", "lp_verdict", "lp_feasible", "point_exists"]


class EmptyRow(Exception):
    """A constraint row that no point can meet (a constant row with a nonzero right-hand side)."""


def lp_feasible(A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                 G: np.ndarray | None = None, h: np.ndarray | None = None) -> bool:
    """Whether ``A x = b, G x <= h, lb <= x <= ub`` may have a point: False only on HiGHS's proof."""
    return lp_verdict(A, b, lb, ub, G, h) is not False


def unit_rows(M: np.ndarray | None, v: np.ndarray | None, eq: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Rows ``M x = v`` (``eq``) or ``M x <= v`` at unit size (largest entry 1).

    A row of rounding-level entries (at most 1e-12 of the largest) is a constant: checked
    (``EmptyRow`` where it fails by more than 1e-9 of the right-hand sides' scale), then
    dropped. ``(None, None)`` where no row is left.
    """
    if M is None or v is None or M.shape[0] == 0:
        return None, None
    s = np.abs(M).max(axis=1, initial=0.0)
    flat = s <= 1e-12 * max(1.0, float(s.max(initial=0.0)))
    slack = 1e-9 * (1.0 + float(np.abs(v).max(initial=0.0)))
    if np.any(np.abs(v[flat]) > slack if eq else v[flat] < -slack):
        raise EmptyRow
    if flat.any():
        M, v, s = M[~flat], v[~flat], s[~flat]
    return (M / s[:, None], v / s) if M.shape[0] else (None, None)


def point_exists(A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, G: np.ndarray, h: np.ndarray) -> bool:
    """Whether DAQP finds a point of ``A x = b, G x <= h, lb <= x <= ub`` (rows at unit size) meeting each to 1e-9.

    The least-norm point (``min |x|^2 / 2``, strictly convex: DAQP's home ground); False
    where DAQP reports none, raises, or its point misses a row: a guess, never a proof.
    Rows of rounding-level entries are constants, checked and dropped as
    :func:`lp_verdict` does (:func:`unit_rows`).
    """
    try:
        A_, b_ = unit_rows(A, b, True)
        G_, h_ = unit_rows(G, h, False)
    except EmptyRow:
        return False
    n = A.shape[1]
    A_, b_ = (np.zeros((0, n)), np.zeros(0)) if A_ is None or b_ is None else (A_, b_)
    G_, h_ = (np.zeros((0, n)), np.zeros(0)) if G_ is None or h_ is None else (G_, h_)
    mi, me = len(h_), len(b_)
    rows = np.vstack([G_, A_])
    upper = np.concatenate([ub, h_, b_])
    lower = np.concatenate([lb, np.full(mi + me, -1e30)])
    sense = np.zeros(n + mi + me, dtype=np.intc)
    sense[n + mi:] = 5
    try:
        x, _, exitflag, _ = daqp.solve(np.eye(n), np.zeros(n), rows, np.where(np.isinf(upper), 1e30, upper),
                                       np.where(np.isinf(lower), -1e30, lower), sense)
    except Exception:  # noqa: BLE001 - no point found
        return False
    if exitflag <= 0:
        return False
    x = np.asarray(x)
    slack = 1e-9
    return bool(np.all(x >= lb - slack) and np.all(x <= ub + slack) and np.all(G_ @ x <= h_ + slack)
                and np.all(np.abs(A_ @ x - b_) <= slack))


def lp_verdict(A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                G: np.ndarray | None = None, h: np.ndarray | None = None) -> bool | None:
    """HiGHS's verdict on ``A x = b, G x <= h, lb <= x <= ub``; None when no method decides.

    Rows are scaled to unit size (1e-9 tolerance); a row of rounding-level entries is a
    constant (:func:`unit_rows`).
    """
    try:
        Aeq, beq = unit_rows(A, b, True)
        Gub, hub = unit_rows(G, h, False)
    except EmptyRow:
        return False
    for method, presolve in (("highs", False), ("highs", True), ("highs-ipm", True), ("highs-ds", False)):
        res = solve_lp(np.zeros(A.shape[1]), lb, ub, A_ub=Gub, b_ub=hub, A_eq=Aeq, b_eq=beq, method=method,
                       presolve=presolve, primal_tol=1e-9)
        if res.status in ("optimal", "infeasible"):
            return res.status == "optimal"
    return None
