"""Fit muscle-length polynomials to sampled lengths and moment arms.

Importers (:mod:`pmfc.io.opensim`) sample a muscle's musculotendon length ``L`` [m]
and its moment arms ``A_i = -dL/dq_i`` [m] at postures over the range of motion of
the coordinates it crosses, and this module turns the samples into a
:class:`~pmfc.paths.MusclePolynomial`:

* variables ``x_i = (q_i - center_i) / scale_i`` with ``center``/``scale`` the middle
  and half-width of the range, so ``x`` lies in [-1, 1];
* a total-degree monomial basis (every ``prod_i x_i^e_i`` with ``sum_i e_i <= d``);
* one weighted least-squares problem for lengths *and* moment arms together (the
  moment-arm rows are the exact derivative of the length rows), made robust by
  Huber reweighting so that isolated glitches in the source data (wrapping
  algorithms that jump for one sample) do not bend the fit;
* the degree ``d`` is chosen by the error on held-out samples.

Nothing here needs OpenSim.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations_with_replacement
from typing import Any

import numpy as np

from ..paths import MusclePolynomial

__all__ = ["total_degree_exponents", "design_matrices", "PathFit", "fit_path"]

#: Residual scales below which no sample is down-weighted [m]: lengths, moment arms.
_SIGMA_FLOOR_LENGTH = 1e-5
_SIGMA_FLOOR_ARM = 1e-4
#: Huber threshold in robust standard deviations.
_HUBER_C = 3.0
#: Held-out scores closer than this are equally good when choosing the degree [m].
_SCORE_FLOOR = 1e-9


def total_degree_exponents(n_vars: int, degree: int) -> np.ndarray:
    """Exponents of the total-degree monomial basis.

    Parameters
    ----------
    n_vars : int
        Number of variables ``C``.
    degree : int
        Largest total degree ``d`` (>= 0).

    Returns
    -------
    ndarray of int, shape (K, C)
        One row per monomial, ``K = binom(C + d, d)``, ordered by total degree and
        then lexicographically; row 0 is the constant term.
    """
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    rows = [np.zeros(n_vars, dtype=int)]
    for d in range(1, degree + 1):
        block = []
        for combo in combinations_with_replacement(range(n_vars), d):
            e = np.zeros(n_vars, dtype=int)
            for v in combo:
                e[v] += 1
            block.append(e)
        rows.extend(sorted(block, key=lambda e: tuple(-e)))
    return np.array(rows, dtype=int).reshape(len(rows), n_vars)


def design_matrices(
    X: np.ndarray, exponents: np.ndarray, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Basis values and their derivatives with respect to ``q``.

    Parameters
    ----------
    X : ndarray, shape (S, C)
        Normalised postures ``x = (q - center) / scale``.
    exponents : ndarray of int, shape (K, C)
        Monomial exponents.
    scale : ndarray, shape (C,)
        Normalisation scale [rad].

    Returns
    -------
    V : ndarray, shape (S, K)
        ``V[s, k] = prod_i x_si^e_ki``.
    dV : ndarray, shape (C, S, K)
        ``dV[i, s, k] = d V[s, k] / d q_i`` [1/rad].
    """
    S, C = X.shape
    dmax = int(exponents.max()) if exponents.size else 0
    P = np.ones((S, C, dmax + 1))
    for e in range(1, dmax + 1):
        P[:, :, e] = P[:, :, e - 1] * X
    V = np.ones((S, exponents.shape[0]))
    for i in range(C):
        V *= P[:, i, exponents[:, i]]
    dV = np.zeros((C, S, exponents.shape[0]))
    for i in range(C):
        ei = exponents[:, i]
        D = np.where(ei > 0, ei, 0) * P[:, i, np.maximum(ei - 1, 0)] / scale[i]
        for k in range(C):
            if k != i:
                D = D * P[:, k, exponents[:, k]]
        dV[i] = D
    return V, dV


@dataclass(frozen=True)
class PathFit:
    """A fitted length polynomial and its accuracy on held-out samples.

    Attributes
    ----------
    polynomial : MusclePolynomial
        The fit, ready for :class:`~pmfc.paths.PolynomialPaths`.
    degree : int
        Chosen total degree.
    stats : dict
        Held-out accuracy of the chosen degree (JSON-ready floats, SI units):
        ``coordinates``, ``degree``, ``terms``, ``train_samples``,
        ``holdout_samples``, ``length_rms_m``, ``length_median_m``, ``length_max_m``,
        ``moment_arm_rms_m``, ``moment_arm_median_m``, ``moment_arm_p90_m``,
        ``moment_arm_max_m``, ``moment_arm_max_by_coordinate_m`` and
        ``holdout_score_by_degree_m`` (the selection criterion per degree tried).
    """

    polynomial: MusclePolynomial
    degree: int
    stats: dict[str, Any] = field(default_factory=dict)


def _robust_lstsq(
    M: np.ndarray, b: np.ndarray, groups: np.ndarray, floors: np.ndarray,
    w0: np.ndarray | None = None, iters: int = 6,
) -> tuple[np.ndarray, np.ndarray]:
    """Huber-reweighted least squares; returns the coefficients and the row weights.

    Rows fall in ``groups`` (0 = lengths, 1 = moment arms); each group's residual
    scale is its median absolute residual (times 1.4826), never below
    ``floors[group]`` [units of b]. ``w0`` warm-starts the weights.
    """
    w = np.ones_like(b) if w0 is None else w0
    sw = np.sqrt(w)
    coef = np.linalg.lstsq(M * sw[:, None], b * sw, rcond=None)[0]
    for _ in range(iters):
        r = np.abs(M @ coef - b)
        sigma = np.empty_like(b)
        for g, fl in enumerate(floors):
            sel = groups == g
            if sel.any():
                sigma[sel] = max(fl, 1.4826 * float(np.median(r[sel])))
        u = r / (_HUBER_C * sigma)
        w_new = np.where(u <= 1.0, 1.0, 1.0 / np.maximum(u, 1.0))
        if np.max(np.abs(w_new - w)) < 0.02:
            break
        w = w_new
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(M * sw[:, None], b * sw, rcond=None)[0]
    return coef, w


def _score(eL: np.ndarray, eA: np.ndarray, w: float, trim: float) -> float:
    """Trimmed RMS of the per-sample error ``sqrt(|eA|^2 + (w eL)^2)`` [m].

    The worst ``trim`` fraction of samples is left out, so that a few held-out
    postures at a discontinuity of the source data do not decide the degree.
    """
    e2 = np.sort(np.sum(eA**2, axis=1) + (w * eL) ** 2)
    keep = max(1, int(np.ceil((1.0 - trim) * len(e2))))
    return float(np.sqrt(np.mean(e2[:keep])))


def _errors(
    coef: np.ndarray, V: np.ndarray, dV: np.ndarray, L: np.ndarray, A: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Length and moment-arm errors of a fit [m]: shapes (S,) and (S, C)."""
    eL = V @ coef - L
    if dV.shape[0] == 0:
        return eL, np.zeros((len(L), 0))
    eA = np.stack([-(dV[i] @ coef) for i in range(dV.shape[0])], axis=1) - A
    return eL, eA


def _as_rows(x: Any, C: int, name: str) -> np.ndarray:
    a = np.asarray(x, float)
    if a.ndim == 1 and C == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] != C:
        raise ValueError(f"{name} must have shape (S, {C}), got {a.shape}")
    return a


def fit_path(
    coordinates: Sequence[str],
    lower: Any,
    upper: Any,
    Q: Any,
    lengths: Any,
    moment_arms: Any,
    *,
    Q_test: Any,
    lengths_test: Any,
    moment_arms_test: Any,
    max_degree: int = 20,
    length_weight: float = 0.1,
    robust: bool = True,
    tolerance: float = 0.05,
    trim: float = 0.05,
    patience: int = 3,
    degree_step: int = 2,
    degrees: Sequence[int] | None = None,
) -> PathFit:
    """Fit one muscle's length polynomial to lengths and moment arms jointly.

    Minimises ``sum_s sum_i rho(A_fit,i(q_s) - A_i,s) + sum_s rho(w (L_fit(q_s) - L_s))``
    over the polynomial's coefficients, with ``rho`` the square (Huber's loss when
    ``robust``) and ``A_fit = -dL_fit/dq`` the exact derivative of the length
    polynomial, for each candidate total degree; then picks the degree on held-out
    samples.

    Parameters
    ----------
    coordinates : sequence of str
        The ``C`` coordinates the muscle crosses.
    lower, upper : array_like, shape (C,)
        Their ranges of motion [rad]; they set ``center`` and ``scale``.
    Q : array_like, shape (S, C)
        Training postures [rad] (columns in ``coordinates`` order).
    lengths : array_like, shape (S,)
        Musculotendon lengths at ``Q`` [m].
    moment_arms : array_like, shape (S, C)
        Moment arms ``-dL/dq_i`` at ``Q`` [m].
    Q_test, lengths_test, moment_arms_test : array_like
        Held-out samples, same layout; they choose the degree and give ``stats``.
    max_degree : int
        Largest total degree tried. Degrees whose basis has more than a third as many
        terms as there are fitted rows are skipped.
    degree_step : int
        Degrees tried: ``max_degree, max_degree - degree_step, ...`` down to 1, in
        increasing order (every other degree by default, to halve the work).
    length_weight : float
        Weight ``w`` of the length rows relative to the moment-arm rows [1/rad]. Where
        the source's lengths and moment arms agree this hardly matters; where they
        disagree (approximate wrapping), a small weight makes the fit follow the
        moment arms and the lengths then only fix the constant.
    robust : bool
        Huber-reweight rows whose residual is far above the typical one (and above
        10 µm for lengths, 0.1 mm for moment arms), so that jumps of the source data
        do not bend the fit elsewhere.
    tolerance : float
        The smallest degree whose held-out score is within ``1 + tolerance`` of the
        best one (plus 1 nm, so that fits exact to rounding tie) is chosen.
    trim : float
        Fraction of the worst held-out samples left out of the score (the score is
        the trimmed RMS of ``sqrt(|A error|^2 + (w L error)^2)`` [m]); the reported
        statistics use every held-out sample.
    patience : int
        Stop trying higher degrees after this many without a 1 % better score.
    degrees : sequence of int, optional
        Candidate degrees to try instead of the ones ``max_degree`` and
        ``degree_step`` give.

    Returns
    -------
    PathFit
        The polynomial, its degree and held-out statistics.
    """
    coordinates = tuple(coordinates)
    C = len(coordinates)
    lo = np.asarray(lower, float).reshape(C)
    hi = np.asarray(upper, float).reshape(C)
    if np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)) or np.any(hi <= lo):
        raise ValueError(f"ranges of {coordinates} must be finite with lower < upper, got {lo}, {hi}")
    center, scale = (lo + hi) / 2, (hi - lo) / 2
    Q, A = _as_rows(Q, C, "Q"), _as_rows(moment_arms, C, "moment_arms")
    Qt, At = _as_rows(Q_test, C, "Q_test"), _as_rows(moment_arms_test, C, "moment_arms_test")
    L = np.asarray(lengths, float).reshape(-1)
    Lt = np.asarray(lengths_test, float).reshape(-1)
    if not (len(Q) == len(L) == len(A)) or not (len(Qt) == len(Lt) == len(At)):
        raise ValueError("postures, lengths and moment arms must have the same number of samples")
    if len(L) == 0 or len(Lt) == 0:
        raise ValueError("fit_path needs training samples and held-out samples")
    for nm, arr in (("lengths", L), ("moment_arms", A), ("lengths_test", Lt), ("moment_arms_test", At)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{nm} of the muscle crossing {coordinates} must be finite")
    if not length_weight > 0:
        raise ValueError(f"length_weight must be positive [1/rad], got {length_weight}")
    X, Xt = (Q - center) / scale, (Qt - center) / scale
    n_rows = len(L) * (1 + C)
    if C == 0:
        candidates: list[int] = [0]
    else:
        if degrees is None:
            cand = sorted(range(max(1, max_degree), 0, -max(1, degree_step)))
        else:
            cand = sorted(set(int(d) for d in degrees))
        candidates = [d for d in cand if len(total_degree_exponents(C, d)) * 3 <= n_rows] or [1]
    w = float(length_weight)
    groups = np.concatenate([np.zeros(len(L), int), np.ones(len(L) * C, int)])
    floors = np.array([w * _SIGMA_FLOOR_LENGTH, _SIGMA_FLOOR_ARM])
    b = np.concatenate([w * L] + [A[:, i] for i in range(C)])
    fits = []
    weights = None
    best, since_best = np.inf, 0
    for d in candidates:
        E = total_degree_exponents(C, d)
        V, dV = design_matrices(X, E, scale)
        M = np.vstack([w * V] + [-dV[i] for i in range(C)])
        if robust:
            coef, weights = _robust_lstsq(M, b, groups, floors, weights)
        else:
            coef = np.linalg.lstsq(M, b, rcond=None)[0]
        Vt, dVt = design_matrices(Xt, E, scale)
        eL, eA = _errors(coef, Vt, dVt, Lt, At)
        score = _score(eL, eA, w, trim)
        fits.append((d, E, coef, eL, eA, score))
        if score < 0.99 * best:
            best, since_best = score, 0
        else:
            since_best += 1
            if since_best >= patience:
                break
    best = min(f[-1] for f in fits)
    d, E, coef, eL, eA, score = next(
        f for f in fits if f[-1] <= (1 + tolerance) * best + _SCORE_FLOOR
    )
    poly = MusclePolynomial(coordinates, center, scale, E, coef)
    absA = np.abs(eA)
    stats: dict[str, Any] = {
        "coordinates": list(coordinates),
        "degree": int(d),
        "terms": int(len(E)),
        "train_samples": int(len(L)),
        "holdout_samples": int(len(Lt)),
        "length_rms_m": float(np.sqrt(np.mean(eL**2))),
        "length_median_m": float(np.median(np.abs(eL))),
        "length_max_m": float(np.abs(eL).max()),
        "moment_arm_rms_m": float(np.sqrt(np.mean(eA**2))) if C else 0.0,
        "moment_arm_median_m": float(np.median(absA)) if C else 0.0,
        "moment_arm_p90_m": float(np.percentile(absA, 90)) if C else 0.0,
        "moment_arm_max_m": float(absA.max()) if C else 0.0,
        "moment_arm_max_by_coordinate_m": {c: float(absA[:, i].max()) for i, c in enumerate(coordinates)},
        "holdout_score_by_degree_m": {str(f[0]): f[-1] for f in fits},
    }
    return PathFit(poly, int(d), stats)
