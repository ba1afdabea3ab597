"""Small linear programmes by HiGHS, called through highspy directly.

The planner and :mod:`pmfc.feasibility` ask HiGHS many small questions (is a node's
polytope empty? how far does a box's balance reach?). Through
``scipy.optimize.linprog`` each costs about a millisecond of set-up and option checks;
here one HiGHS instance per thread takes the model and answers in a fraction of that.
The methods are those of ``linprog``'s ``method=``: ``"highs"`` (HiGHS chooses),
``"highs-ds"`` (dual simplex) and ``"highs-ipm"`` (interior point).

:func:`linprog_highs` is the same question through ``scipy.optimize.linprog`` itself
(scipy's own build of HiGHS, its options and its answers), for the callers whose
numbers are those of ``linprog`` (:func:`pmfc.estimation.capacity_shortfall`).
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass

import highspy
import numpy as np

__all__ = ["LPResult", "WarmLP", "solve_lp", "solve_lps", "linprog_highs", "silence_banner"]

_SOLVERS = {"highs": "choose", "highs-ds": "simplex", "highs-ipm": "ipm"}
_local = threading.local()


@dataclass(frozen=True)
class LPResult:
    """HiGHS's answer to a linear programme.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"infeasible"`` or anything else HiGHS said.
    x : ndarray, shape (n,) or None
        The solution, where the status is ``"optimal"`` (in the variables' units).
    fun : float or None
        ``c^T x`` there.
    message : str
        ``linprog``'s message (:func:`linprog_highs`); empty from :func:`solve_lp`.
    col_dual, row_dual : ndarray or None
        The optimum's reduced costs and row duals, where asked for
        (:meth:`WarmLP.solve` with ``duals=True``); a non-zero one marks a binding bound.
    """

    status: str
    x: np.ndarray | None
    fun: float | None
    message: str = ""
    col_dual: np.ndarray | None = None
    row_dual: np.ndarray | None = None


_banner_lock = threading.Lock()
_banner_done = False


def silence_banner() -> None:
    """Construct one HiGHS instance with stdout closed (once per process, thread-safe).

    highspy prints its banner, once per process, on the first construction, whatever
    the options; a library must not write to its user's stdout. The redirection of file
    descriptor 1 is held under a lock: two threads interleaving it could leave stdout
    closed for good.
    """
    global _banner_done
    with _banner_lock:
        if _banner_done:
            return
        sys.stdout.flush()
        saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
        _banner_done = True


def _instance() -> highspy.Highs:
    """The calling thread's HiGHS instance (a model is passed anew for each question)."""
    h = getattr(_local, "highs", None)
    if h is None:
        silence_banner()
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        _local.highs = h
    return h


def solve_lp(c: np.ndarray, lb: np.ndarray, ub: np.ndarray, *, A_ub: np.ndarray | None = None,
             b_ub: np.ndarray | None = None, A_eq: np.ndarray | None = None, b_eq: np.ndarray | None = None,
             method: str = "highs", presolve: bool = True, primal_tol: float | None = None) -> LPResult:
    """``min c^T x`` s.t. ``A_ub x <= b_ub``, ``A_eq x = b_eq``, ``lb <= x <= ub`` (infinite bounds allowed).

    Parameters
    ----------
    c, lb, ub : ndarray, shape (n,)
        Costs and variable bounds (``±inf`` for none).
    A_ub, b_ub, A_eq, b_eq : ndarray, optional
        Dense inequality and equality rows.
    method : str
        ``"highs"``, ``"highs-ds"`` or ``"highs-ipm"``, as in ``scipy.optimize.linprog``.
    presolve : bool
        HiGHS's presolve.
    primal_tol : float, optional
        HiGHS's primal feasibility tolerance (its default, 1e-7, otherwise).

    Returns
    -------
    LPResult
        ``x`` and ``fun`` where the status is ``"optimal"``.
    """
    return solve_lps([c], lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, method=method, presolve=presolve,
                     primal_tol=primal_tol)[0]


def solve_lps(costs: list[np.ndarray] | np.ndarray, lb: np.ndarray, ub: np.ndarray, *, A_ub: np.ndarray | None = None,
              b_ub: np.ndarray | None = None, A_eq: np.ndarray | None = None, b_eq: np.ndarray | None = None,
              method: str = "highs", presolve: bool = True, primal_tol: float | None = None) -> list[LPResult]:
    """:func:`solve_lp` for several costs over one feasible set, each started from the last one's basis.

    The model is passed to HiGHS once; only the costs change between the solves (a
    bounding box of a polytope is ``2 n`` of them, each a few simplex steps from the
    previous). The parameters are those of :func:`solve_lp`, with ``costs`` of shape
    ``(k, n)``; one :class:`LPResult` per cost, in order.
    """
    costs = [np.asarray(c, dtype=float) for c in costs]
    n = len(costs[0])
    blocks = [M for M in (A_ub, A_eq) if M is not None and M.shape[0]]
    rows = np.vstack(blocks) if len(blocks) > 1 else blocks[0] if blocks else np.zeros((0, n))
    m_ub = 0 if A_ub is None else A_ub.shape[0]
    m_eq = 0 if A_eq is None else A_eq.shape[0]
    lower = np.concatenate([np.full(m_ub, -np.inf), b_eq if m_eq else np.zeros(0)])
    upper = np.concatenate([b_ub if m_ub else np.zeros(0), b_eq if m_eq else np.zeros(0)])
    # Column-wise storage of the dense rows, by numpy (scipy.sparse's checks cost more
    # than HiGHS's solve of these small LPs).
    cols = np.asarray(rows, dtype=float).T
    nonzero = cols != 0.0
    start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(nonzero.sum(axis=1), out=start[1:])
    index = np.nonzero(nonzero)[1].astype(np.int32)
    h = _instance()
    h.clearModel()
    h.setOptionValue("solver", _SOLVERS[method])
    h.setOptionValue("presolve", "on" if presolve else "off")
    h.setOptionValue("primal_feasibility_tolerance", 1e-7 if primal_tol is None else float(primal_tol))
    # The model by arrays (HighsLp's attributes would copy them element by element).
    passed = h.passModel(n, rows.shape[0], len(index), int(highspy.MatrixFormat.kColwise),
                         int(highspy.ObjSense.kMinimize), 0.0, costs[0], np.asarray(lb, float),
                         np.asarray(ub, float), lower, upper, start, index, cols[nonzero], np.zeros(n, dtype=np.int32))
    if passed == highspy.HighsStatus.kError:
        return [LPResult("model error", None, None)] * len(costs)
    out = []
    every = np.arange(n, dtype=np.int32)
    for k, c in enumerate(costs):
        if k:
            h.changeColsCost(n, every, c)
        h.run()
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kOptimal:
            x = np.asarray(h.getSolution().col_value)
            out.append(LPResult("optimal", x, float(h.getInfo().objective_function_value)))
        elif status == highspy.HighsModelStatus.kInfeasible:
            out.extend([LPResult("infeasible", None, None)] * (len(costs) - k))  # one feasible set for all
            break
        else:
            out.append(LPResult(h.modelStatusToString(status), None, None))
    return out


def linprog_highs(c: np.ndarray, lb: np.ndarray, ub: np.ndarray, *, A_ub: np.ndarray | None = None,
                  b_ub: np.ndarray | None = None, A_eq: np.ndarray | None = None, b_eq: np.ndarray | None = None,
                  method: str = "highs") -> LPResult:
    """``min c^T x`` s.t. ``A_ub x <= b_ub``, ``A_eq x = b_eq``, ``lb <= x <= ub``, by ``scipy.optimize.linprog``.

    The same problem as :func:`solve_lp`, answered by ``linprog(..., method=method)``
    with its default options: scipy's answers exactly, at ``linprog``'s cost of set-up
    (about a millisecond a call).

    Parameters
    ----------
    c, lb, ub : ndarray, shape (n,)
        Costs and variable bounds (``±inf`` for none).
    A_ub, b_ub, A_eq, b_eq : ndarray, optional
        Dense inequality and equality rows.
    method : str
        ``"highs"``, ``"highs-ds"`` or ``"highs-ipm"``.

    Returns
    -------
    LPResult
        Status ``"optimal"`` (with ``x`` and ``fun``), ``"infeasible"``, or else
        ``linprog``'s message; ``message`` is ``linprog``'s in every case.
    """
    from scipy.optimize import linprog

    bounds = [(float(lo) if np.isfinite(lo) else None, float(hi) if np.isfinite(hi) else None)
              for lo, hi in zip(lb, ub, strict=True)]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
    if res.status == 0:
        return LPResult("optimal", np.asarray(res.x), float(res.fun), str(res.message))
    return LPResult("infeasible" if res.status == 2 else str(res.message), None, None, str(res.message))


class WarmLP:
    """One linear programme whose costs and bounds change between solves, each warm-started.

    ``min c^T x`` s.t. ``row_lo <= A x <= row_hi``, ``col_lo <= x <= col_hi``. The rows'
    coefficients are passed to HiGHS once; a solve may change costs and any bounds, and
    HiGHS's dual simplex starts from the previous basis (a few steps, where a cold solve
    costs the set-up of a new model). An answer that is neither optimal nor infeasible is
    asked again from scratch, with presolve, then by the interior-point method, then by
    the primal simplex. The instance is its own (not the thread's :func:`solve_lp` one)
    and holds a lock: one solve at a time.

    Parameters
    ----------
    A : ndarray, shape (m, n)
        Dense rows.
    row_lo, row_hi : ndarray, shape (m,)
        Row bounds (``±inf`` for none).
    col_lo, col_hi : ndarray, shape (n,)
        Variable bounds.
    primal_tol : float
        HiGHS's primal feasibility tolerance.
    """

    def __init__(self, A: np.ndarray, row_lo: np.ndarray, row_hi: np.ndarray, col_lo: np.ndarray,
                 col_hi: np.ndarray, *, primal_tol: float = 1e-9) -> None:
        m, n = A.shape
        self.n, self.m = n, m
        cols = np.asarray(A, dtype=float).T
        nonzero = cols != 0.0
        start = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(nonzero.sum(axis=1), out=start[1:])
        index = np.nonzero(nonzero)[1].astype(np.int32)
        silence_banner()
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("solver", "simplex")
        h.setOptionValue("presolve", "off")
        h.setOptionValue("primal_feasibility_tolerance", float(primal_tol))
        passed = h.passModel(n, m, len(index), int(highspy.MatrixFormat.kColwise), int(highspy.ObjSense.kMinimize),
                             0.0, np.zeros(n), np.asarray(col_lo, float), np.asarray(col_hi, float),
                             np.asarray(row_lo, float), np.asarray(row_hi, float), start, index, cols[nonzero],
                             np.zeros(n, dtype=np.int32))
        if passed == highspy.HighsStatus.kError:
            raise ValueError("HiGHS refused the linear programme's model")
        self._h = h
        self._cols = np.arange(n, dtype=np.int32)
        self._rows = np.arange(m, dtype=np.int32)
        self._lock = threading.Lock()

    def solve(self, cost: np.ndarray, *, col_lo: np.ndarray | None = None, col_hi: np.ndarray | None = None,
              row_lo: np.ndarray | None = None, row_hi: np.ndarray | None = None, duals: bool = False) -> LPResult:
        """The optimum for ``cost`` with the bounds given (the others as last set).

        Parameters
        ----------
        cost : ndarray, shape (n,)
            The costs ``c`` of ``min c^T x``.
        col_lo, col_hi : ndarray, shape (n,), optional
            New variable bounds (both or neither).
        row_lo, row_hi : ndarray, shape (m,), optional
            New row bounds (both or neither).
        duals : bool
            Also return the optimum's reduced costs and row duals.

        Returns
        -------
        LPResult
            ``"optimal"`` with ``x`` and ``fun``, ``"infeasible"``, or HiGHS's last word
            where no method decided.
        """
        with self._lock:
            h = self._h
            h.changeColsCost(self.n, self._cols, np.asarray(cost, dtype=float))
            if col_lo is not None or col_hi is not None:
                assert col_lo is not None and col_hi is not None
                h.changeColsBounds(self.n, self._cols, np.asarray(col_lo, float), np.asarray(col_hi, float))
            if row_lo is not None or row_hi is not None:
                assert row_lo is not None and row_hi is not None
                h.changeRowsBounds(  # type: ignore[attr-defined]  # in highspy, not in its stubs
                    self.m, self._rows, np.asarray(row_lo, float), np.asarray(row_hi, float))
            for attempt in range(4):
                if attempt:  # from scratch: presolve, the interior-point method, then primal simplex
                    h.clearSolver()
                    h.setOptionValue("presolve", "on")
                    h.setOptionValue("solver", "ipm" if attempt == 2 else "simplex")
                    if attempt == 3:  # decides some nearly degenerate LPs the dual simplex leaves 'Unknown'
                        h.setOptionValue("simplex_strategy", 4)
                h.run()
                status = h.getModelStatus()
                if status in (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kInfeasible):
                    break
            if attempt:
                h.setOptionValue("presolve", "off")
                h.setOptionValue("solver", "simplex")
                h.setOptionValue("simplex_strategy", 1)
            if status == highspy.HighsModelStatus.kOptimal:
                sol = h.getSolution()
                x = np.asarray(sol.col_value)
                fun = float(h.getInfo().objective_function_value)
                if duals:
                    return LPResult("optimal", x, fun, col_dual=np.asarray(sol.col_dual),
                                    row_dual=np.asarray(sol.row_dual))
                return LPResult("optimal", x, fun)
            if status == highspy.HighsModelStatus.kInfeasible:
                return LPResult("infeasible", None, None)
            return LPResult(h.modelStatusToString(status), None, None)
