"""Small dense problems over a box of variables, for the assist devices (:mod:`pmfc.device`).

:func:`bounded_least_squares` is scipy's bounded-variable least squares
(``scipy.optimize.lsq_linear``, BVLS) for the torque nearest a wanted one;
:func:`solve_box_qp` is DAQP (through qpsolvers) on an equality-constrained QP over a
box, the force distribution. Nothing here certifies: the device checks every answer
by its residuals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers
from scipy.optimize import lsq_linear

__all__ = ["bounded_least_squares", "BoxQPAnswer", "solve_box_qp"]


def bounded_least_squares(E: np.ndarray, r: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``argmin_x |E x - r|_2`` over ``lo <= x <= hi``, by BVLS to a tolerance of 1e-14.

    ``scipy.optimize.lsq_linear(E, r, bounds=(lo, hi), method="bvls", tol=1e-14)``;
    every bound must leave its variable room (``lo < hi``: hold fixed variables out
    before the call).

    Parameters
    ----------
    E : ndarray, shape (M, K)
        The matrix, e.g. actuator moment arms [m].
    r : ndarray, shape (M,)
        The right-hand side, e.g. a torque [N·m].
    lo, hi : ndarray, shape (K,)
        Bounds of the variables (``±inf`` for none), e.g. forces [N].

    Returns
    -------
    ndarray, shape (K,)
        The minimiser (the solver's ``x``), in the units of ``lo`` and ``hi``.
    """
    return np.asarray(lsq_linear(E, r, bounds=(lo, hi), method="bvls", tol=1e-14).x)


@dataclass(frozen=True)
class BoxQPAnswer:
    """DAQP's answer to :func:`solve_box_qp`, with qpsolvers' residuals of it.

    Attributes
    ----------
    found : bool
        Whether DAQP reports a solution.
    x : ndarray, shape (n,) or None
        The solution (None where none was found).
    dual_residual : float
        ``|P x + q + A^T y + z_box|_inf`` (qpsolvers' ``Solution.dual_residual``), in
        the problem's units; NaN where no solution was found.
    duality_gap : float
        qpsolvers' ``Solution.duality_gap`` (signed); NaN where no solution was found.
    """

    found: bool
    x: np.ndarray | None
    dual_residual: float
    duality_gap: float


def solve_box_qp(P: np.ndarray, q: np.ndarray, A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                 *, tol: float = 1e-12) -> BoxQPAnswer:
    """``min x^T P x / 2 + q^T x`` s.t. ``A x = b``, ``lb <= x <= ub``, by DAQP through qpsolvers.

    DAQP's primal and dual tolerances are both ``tol``; the residuals are those of
    qpsolvers' :class:`qpsolvers.Solution`, computed only where a solution was found.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Hessian (symmetric positive semidefinite), in the scaled units of ``x``.
    q : ndarray, shape (n,)
        Linear cost.
    A : ndarray, shape (m, n)
        Equality rows.
    b : ndarray, shape (m,)
        Their right-hand sides.
    lb, ub : ndarray, shape (n,)
        Bounds of the variables.
    tol : float
        DAQP's ``primal_tol`` and ``dual_tol``.

    Returns
    -------
    BoxQPAnswer
    """
    sol = qpsolvers.solve_problem(qpsolvers.Problem(P, q, A=A, b=b, lb=lb, ub=ub), solver="daqp",
                                  dual_tol=tol, primal_tol=tol)
    if not sol.found or sol.x is None:
        return BoxQPAnswer(bool(sol.found), None, float("nan"), float("nan"))
    return BoxQPAnswer(True, np.asarray(sol.x), float(sol.dual_residual()), float(sol.duality_gap()))
