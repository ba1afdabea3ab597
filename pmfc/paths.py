"""Muscle path representations: muscle-tendon lengths L(q) and moment arms -dL/dq.

Two representations share one small interface (``lengths(Q)``, ``moment_arms(Q)``
on a 2-D batch ``Q`` of shape ``(T, M)``):

* :class:`PolynomialPaths` -- each muscle's length is a polynomial in the
  (normalised) coordinates it crosses, as in polynomial musculotendon
  approximations, or such polynomials on intervals of one coordinate
  (:class:`MusclePiecewise`, for moment arms that jump); its moment arms are the
  exact derivative, so ``A = -dL/dq`` holds to rounding (inside each piece).
* :class:`ConstantMomentArms` -- a constant moment-arm matrix ``A`` with the lengths
  ``L(q) = L0 - A^T q`` that it implies (for :meth:`pmfc.Model.from_arrays`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["MusclePolynomial", "MusclePiecewise", "PolynomialPaths", "ConstantMomentArms"]


@dataclass(frozen=True)
class MusclePolynomial:
    """Length polynomial of one muscle.

    ``L(q) = sum_k c_k prod_i x_i^(e_ki)`` with ``x_i = (q_i - center_i) / scale_i``
    over the coordinates ``coordinates`` that the muscle crosses.

    Attributes
    ----------
    coordinates : tuple of str
        Names of the coordinates the muscle crosses (a subset of the model's).
    center, scale : ndarray, shape (C,)
        Normalisation of each crossed coordinate [rad].
    exponents : ndarray of int, shape (K, C)
        Exponent of each coordinate in each term.
    coefficients : ndarray, shape (K,)
        Term coefficients [m].
    """

    coordinates: tuple[str, ...]
    center: np.ndarray
    scale: np.ndarray
    exponents: np.ndarray
    coefficients: np.ndarray


@dataclass(frozen=True)
class MusclePiecewise:
    """Length of one muscle as polynomials on intervals of one coordinate.

    Piece ``k`` holds on ``breaks[k-1] <= q[coordinate] < breaks[k]`` (the first piece
    below ``breaks[0]``, the last from ``breaks[-1]`` up). It represents paths whose
    moment arm jumps at fixed angles, as OpenSim's wrapping surfaces can make it.

    Attributes
    ----------
    coordinate : str
        The coordinate whose range is split.
    breaks : ndarray, shape (K,)
        Increasing break angles [rad].
    pieces : tuple of MusclePolynomial
        ``K + 1`` polynomials over the same crossed coordinates.
    """

    coordinate: str
    breaks: np.ndarray
    pieces: tuple[MusclePolynomial, ...]

    def __post_init__(self) -> None:
        if len(self.pieces) != len(self.breaks) + 1:
            raise ValueError(f"{len(self.breaks)} breaks need {len(self.breaks) + 1} pieces, got {len(self.pieces)}")
        if np.any(np.diff(self.breaks) <= 0):
            raise ValueError(f"breaks must increase, got {list(self.breaks)}")
        if self.coordinate not in self.pieces[0].coordinates:
            raise ValueError(f"the split coordinate {self.coordinate!r} is not one the muscle crosses")

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The coordinates the muscle crosses."""
        return self.pieces[0].coordinates


class PolynomialPaths:
    """Muscle lengths as (piecewise) polynomials of the coordinates, moment arms as derivatives.

    Parameters
    ----------
    coordinates : sequence of str
        The model's coordinates, in order.
    polynomials : sequence of MusclePolynomial or MusclePiecewise
        One per muscle, in the model's muscle order.
    """

    def __init__(self, coordinates: Sequence[str], polynomials: Sequence[MusclePolynomial | MusclePiecewise]):
        self.coordinates = tuple(coordinates)
        self.polynomials = tuple(polynomials)
        index = {c: i for i, c in enumerate(self.coordinates)}
        # One column per polynomial (a piece of a piecewise length is a column of its
        # own); a column counts where its split coordinate lies in [lo, hi).
        columns: list[MusclePolynomial] = []
        col_muscle, col_coord, col_lo, col_hi = [], [], [], []
        for j, p in enumerate(self.polynomials):
            if isinstance(p, MusclePiecewise):
                edges = np.concatenate([[-np.inf], np.asarray(p.breaks, float), [np.inf]])
                for k, piece in enumerate(p.pieces):
                    columns.append(piece)
                    col_muscle.append(j)
                    col_coord.append(index[p.coordinate])
                    col_lo.append(edges[k])
                    col_hi.append(edges[k + 1])
            else:
                columns.append(p)
                col_muscle.append(j)
                col_coord.append(0)
                col_lo.append(-np.inf)
                col_hi.append(np.inf)
        self._col_muscle = np.array(col_muscle, dtype=int)
        self._col_coord = np.array(col_coord, dtype=int)
        self._col_lo, self._col_hi = np.array(col_lo), np.array(col_hi)
        self._piecewise = bool(np.any(np.isfinite(self._col_lo) | np.isfinite(self._col_hi)))
        # Sum of columns into muscles.
        self._gather = np.zeros((len(columns), len(self.polynomials)))
        self._gather[np.arange(len(columns)), self._col_muscle] = 1.0
        # Variables: distinct (coordinate, center, scale); terms: distinct exponent rows.
        var_key: dict[tuple[int, float, float], int] = {}
        term_key: dict[tuple[tuple[int, int], ...], int] = {}
        rows: list[tuple[int, int, float]] = []  # (term, column, coefficient)
        for j, poly in enumerate(columns):
            vids = []
            for name, c, s in zip(poly.coordinates, poly.center, poly.scale, strict=True):
                key = (index[name], float(c), float(s))
                vids.append(var_key.setdefault(key, len(var_key)))
            for e, coef in zip(poly.exponents, poly.coefficients, strict=True):
                key_t = tuple(sorted((v, int(p)) for v, p in zip(vids, e, strict=True) if p))
                k = term_key.setdefault(key_t, len(term_key))
                rows.append((k, j, float(coef)))
        nv, nk, nm = len(var_key), len(term_key), len(columns)
        self._var_coord = np.zeros(nv, dtype=int)
        self._var_center = np.zeros(nv)
        self._var_scale = np.ones(nv)
        for (ci, c, s), v in var_key.items():
            self._var_coord[v], self._var_center[v], self._var_scale[v] = ci, c, s
        self._exp = np.zeros((nk, nv), dtype=int)
        for key_t, k in term_key.items():
            for v, p in key_t:
                self._exp[k, v] = p
        self._coef = np.zeros((nk, nm))
        for k, j, coef in rows:
            self._coef[k, j] += coef
        self._maxdeg = int(self._exp.max()) if self._exp.size else 0

    def _powers(self, Q: np.ndarray) -> np.ndarray:
        """Powers ``x_v^e`` for every variable, shape (T, V, maxdeg + 1)."""
        X = (Q[:, self._var_coord] - self._var_center) / self._var_scale
        P = np.ones((Q.shape[0], X.shape[1], self._maxdeg + 1))
        for e in range(1, self._maxdeg + 1):
            P[:, :, e] = P[:, :, e - 1] * X
        return P

    def _terms(self, P: np.ndarray, skip: int | None = None) -> np.ndarray:
        """Product over variables of ``x_v^(E[k, v])``, leaving out variable ``skip``."""
        T = np.ones((P.shape[0], self._exp.shape[0]))
        for v in range(self._exp.shape[1]):
            if v != skip:
                T *= P[:, v, self._exp[:, v]]
        return T

    def _gather_matrix(self, Q: np.ndarray) -> np.ndarray:
        """Columns -> muscles: (C, N), or (T, C, N) where pieces depend on the posture."""
        if not self._piecewise:
            return self._gather
        x = Q[:, self._col_coord]
        on = (x >= self._col_lo) & (x < self._col_hi)
        return on[:, :, None] * self._gather

    def lengths(self, Q: np.ndarray) -> np.ndarray:
        """Muscle-tendon lengths [m], shape (T, N), for postures ``Q`` (T, M) [rad]."""
        cols = self._terms(self._powers(Q)) @ self._coef
        G = self._gather_matrix(Q)
        return cols @ G if G.ndim == 2 else np.einsum("tc,tcn->tn", cols, G)

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """Moment arms ``A[t, i, j] = -dL_j/dq_i`` [m], shape (T, M, N)."""
        P = self._powers(Q)
        cols = np.zeros((Q.shape[0], len(self.coordinates), self._coef.shape[1]))
        for v in range(self._exp.shape[1]):
            e = self._exp[:, v]
            dP = np.where(e > 0, e, 0) * P[:, v, np.maximum(e - 1, 0)]  # d x^e / dx
            dT = self._terms(P, skip=v) * dP / self._var_scale[v]
            cols[:, self._var_coord[v], :] -= dT @ self._coef
        G = self._gather_matrix(Q)
        return cols @ G  # (T, M, C) @ (C, N) or (T, C, N)


class ConstantMomentArms:
    """A constant moment-arm matrix and the lengths it implies.

    Parameters
    ----------
    moment_arms : array_like, shape (M, N)
        ``A[i, j] = -dL_j/dq_i`` [m].
    rest_lengths : array_like, shape (N,), optional
        ``L0``, the lengths at ``q = 0`` [m]; zero by default, so lengths are then
        relative.
    """

    def __init__(self, moment_arms: np.ndarray, rest_lengths: np.ndarray | None = None):
        self.A = np.array(moment_arms, dtype=float)
        self.A.setflags(write=False)
        n = self.A.shape[1]
        self.L0 = np.zeros(n) if rest_lengths is None else np.asarray(rest_lengths, float)

    def lengths(self, Q: np.ndarray) -> np.ndarray:
        """Lengths ``L0 - A^T q`` [m], shape (T, N)."""
        return self.L0 - Q @ self.A

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """The constant matrix, repeated over the T frames: shape (T, M, N)."""
        return np.broadcast_to(self.A, (Q.shape[0],) + self.A.shape)
