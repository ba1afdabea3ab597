"""Training postures of the path fits (private module; its names are public to pmfc.io).

:func:`training_points` is used by :mod:`pmfc.io.pathfit` for the grids its fits are
trained on.
"""

from __future__ import annotations

import numpy as np

__all__ = ["training_points"]


def training_points(C: int, samples: int, seed: int) -> np.ndarray:
    """Normalised training postures in [-1, 1]^C: a Chebyshev-Lobatto grid, or Sobol points.

    Parameters
    ----------
    C : int
        Number of coordinates.
    samples : int
        Postures wanted: a tensor grid of ``floor(samples**(1/C))`` Chebyshev-Lobatto
        points per coordinate (at most 400), or, when that would be fewer than 5,
        ``samples`` (rounded up to a power of 2) scrambled Sobol points plus the
        ``2**C`` corners.
    seed : int
        Seed of the Sobol points.

    Returns
    -------
    ndarray, shape (S, C)
        The postures (one posture of no coordinates for ``C = 0``).
    """
    if C == 0:
        return np.zeros((1, 0))
    n = min(int(np.floor(samples ** (1.0 / C) + 1e-9)), 400)
    if n >= 5:
        nodes = -np.cos(np.pi * np.arange(n) / (n - 1))
        grids = np.meshgrid(*([nodes] * C), indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)
    from scipy.stats import qmc

    m = int(np.ceil(np.log2(samples)))
    pts = qmc.Sobol(d=C, scramble=True, seed=seed).random_base2(m) * 2 - 1
    corners = np.array(np.meshgrid(*([[-1.0, 1.0]] * C), indexing="ij")).reshape(C, -1).T
    return np.vstack([corners, pts])
