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
        # Sum of columns into muscles.
        self._gather = np.zeros((len(columns), len(self.polynomials)))
        self._gather[np.arange(len(columns)), self._col_muscle] = 1.0
        # Blocks: columns over the same normalised variables (coordinate, center,
        # scale) share one table of terms; each block is evaluated on its own, so the
        # cost is the sum over blocks of T x terms x variables.
        # A piece's block also keeps its interval, and is evaluated only on the frames
        # inside it.
        blocks: dict[tuple, list[int]] = {}
        for col, poly in enumerate(columns):
            key = tuple((index[n], float(c), float(sc))
                        for n, c, sc in zip(poly.coordinates, poly.center, poly.scale, strict=True))
            interval = (int(self._col_coord[col]), float(self._col_lo[col]), float(self._col_hi[col]))
            blocks.setdefault((key, interval), []).append(col)
        self._blocks = []
        for (key, interval), cols in blocks.items():
            rows: dict[tuple[int, ...], int] = {}
            for col in cols:
                for e in columns[col].exponents:
                    rows.setdefault(tuple(int(x) for x in e), len(rows))
            exps = np.array(list(rows), dtype=int).reshape(len(rows), len(key))
            coef = np.zeros((len(rows), len(cols)))
            for k, col in enumerate(cols):
                for e, c in zip(columns[col].exponents, columns[col].coefficients, strict=True):
                    coef[rows[tuple(int(x) for x in e)], k] += c
            self._blocks.append(_Block(
                coords=np.array([v[0] for v in key], dtype=int),
                center=np.array([v[1] for v in key]), scale=np.array([v[2] for v in key]),
                exponents=exps, coef=coef, columns=np.array(cols, dtype=int), interval=interval,
            ))
        self._n_columns = len(columns)

    def lengths(self, Q: np.ndarray) -> np.ndarray:
        """Muscle-tendon lengths.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad], in ``coordinates`` order (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, N)
            Lengths [m]. A piecewise length uses, in each frame, the piece whose
            interval ``[lo, hi)`` of its split coordinate holds the posture.
        """
        cols = np.zeros((Q.shape[0], self._n_columns))
        for b in self._blocks:
            rows = b.rows(Q)
            if rows is None:
                cols[:, b.columns] = b.terms(b.powers(Q)) @ b.coef
            elif rows.size:
                cols[np.ix_(rows, b.columns)] = b.terms(b.powers(Q[rows])) @ b.coef
        return cols @ self._gather  # a piece's column is zero outside its interval

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """Moment arms ``A[t, i, j] = -dL_j/dq_i``, the exact derivative of :meth:`lengths`.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad], in ``coordinates`` order (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, M, N)
            Moment arms [m]; a piecewise length is differentiated inside the piece that
            holds the posture.
        """
        cols = np.zeros((Q.shape[0], len(self.coordinates), self._n_columns))
        for b in self._blocks:
            rows = b.rows(Q)
            if rows is not None and rows.size == 0:
                continue
            P = b.powers(Q if rows is None else Q[rows])
            for v in range(len(b.coords)):
                e = b.exponents[:, v]
                dP = e * P[:, v, np.maximum(e - 1, 0)]  # d x^e / dx
                dT = b.terms(P, skip=v) * dP / b.scale[v]
                if rows is None:
                    cols[:, b.coords[v], b.columns] -= dT @ b.coef
                else:
                    cols[rows[:, None], b.coords[v], b.columns[None, :]] -= dT @ b.coef
        return cols @ self._gather  # (T, M, C) @ (C, N); pieces are zero outside their interval


@dataclass(frozen=True)
class _Block:
    """Columns of a :class:`PolynomialPaths` over the same normalised variables."""

    coords: np.ndarray  # (V,) model coordinate of each variable
    center: np.ndarray  # (V,)
    scale: np.ndarray  # (V,)
    exponents: np.ndarray  # (K, V)
    coef: np.ndarray  # (K, columns)
    columns: np.ndarray  # (columns,) indices into the PolynomialPaths' columns
    interval: tuple[int, float, float]  # (coordinate, lo, hi): where the columns hold

    def rows(self, Q: np.ndarray) -> np.ndarray | None:
        """Frames inside the block's interval (``None``: every frame)."""
        i, lo, hi = self.interval
        if lo == -np.inf and hi == np.inf:
            return None
        return np.flatnonzero((Q[:, i] >= lo) & (Q[:, i] < hi))

    def powers(self, Q: np.ndarray) -> np.ndarray:
        """Powers ``x_v^e``, shape (T, V, max exponent + 1)."""
        X = (Q[:, self.coords] - self.center) / self.scale
        deg = int(self.exponents.max()) if self.exponents.size else 0
        P = np.ones((Q.shape[0], X.shape[1], deg + 1))
        for e in range(1, deg + 1):
            P[:, :, e] = P[:, :, e - 1] * X
        return P

    def terms(self, P: np.ndarray, skip: int | None = None) -> np.ndarray:
        """Products ``prod_v x_v^(E[k, v])`` (T, K), leaving out variable ``skip``."""
        T = np.ones((P.shape[0], self.exponents.shape[0]))
        for v in range(self.exponents.shape[1]):
            if v != skip:
                T *= P[:, v, self.exponents[:, v]]
        return T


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
        """Lengths ``L(q) = L0 - A^T q``.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad] (2-D, even for one posture).

        Returns
        -------
        ndarray, shape (T, N)
            Lengths [m]; they equal ``L0`` at ``q = 0``.
        """
        return self.L0 - Q @ self.A

    def moment_arms(self, Q: np.ndarray) -> np.ndarray:
        """The constant moment-arm matrix, repeated over the frames.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad] (2-D, even for one posture); only ``T`` is used.

        Returns
        -------
        ndarray, shape (T, M, N)
            ``A`` [m] for each frame, as a read-only broadcast view (copy it to write).
        """
        return np.broadcast_to(self.A, (Q.shape[0],) + self.A.shape)
