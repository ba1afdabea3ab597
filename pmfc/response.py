r"""The human response map (DESIGN §3.2).

For exponent ``r = 2`` the KKT conditions of Crowninshield's problem give the
wearer's optimal forces as a function of the joint multipliers :math:`\eta`:

.. math::

    f^*(\eta) = \mathrm{clip}(W A^T \eta,\; 0,\; f_{max}), \qquad W = \mathrm{diag}(\mathrm{PCSA}^2),

and for any exponent ``r > 1``

.. math::

    f^*_j(\eta) = \mathrm{clip}\!\left(\mathrm{PCSA}_j^{r/(r-1)}
        \left(\tfrac{2}{r}\, a_j^T \eta\right)^{1/(r-1)},\; 0,\; f_{max,j}\right)

(zero where :math:`a_j^T\eta \le 0`; :math:`a_j` is column ``j`` of ``A``). The
problem is strictly convex, so every :math:`\eta` gives the unique optimum for the
torque :math:`\tau(\eta) = A f^*(\eta)`: ``estimate(model, q, A @ f*(eta))`` returns
``f*(eta)`` again. :attr:`pmfc.Estimate.eta` is this :math:`\eta` [N/m⁵ for r = 2].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .model import Model, as_frames

__all__ = ["response_forces", "response"]


def response_forces(
    moment_arms: Any, eta: Any, *, pcsa: Any, fmax: Any, exponent: float = 2.0
) -> np.ndarray:
    """The response map ``f*(eta)`` from arrays.

    Parameters
    ----------
    moment_arms : array_like, shape (M, N) or (T, M, N)
        ``A`` [m].
    eta : array_like, shape (M,) or (T, M)
        Joint multipliers (module docstring).
    pcsa : array_like, shape (N,)
        [m²].
    fmax : array_like, shape (N,)
        [N].
    exponent : float
        ``r > 1``.

    Returns
    -------
    ndarray, shape (N,) or (T, N)
        Muscle forces [N].
    """
    A = np.asarray(moment_arms, dtype=float)
    eta = np.asarray(eta, dtype=float)
    pcsa = np.asarray(pcsa, dtype=float)
    fmax = np.asarray(fmax, dtype=float)
    s = np.einsum("...mn,...m->...n", A, eta)
    r = float(exponent)
    if r == 2.0:
        raw = pcsa**2 * s
    else:
        raw = pcsa ** (r / (r - 1.0)) * np.power(np.maximum(2.0 * s / r, 0.0), 1.0 / (r - 1.0))
    return np.clip(raw, 0.0, fmax)


def response(model: Model, q: Any, eta: Any, *, exponent: float = 2.0) -> np.ndarray:
    """The wearer's optimal muscle forces for joint multipliers ``eta``.

    Parameters
    ----------
    model : Model
        The model (its PCSA, fmax and moment arms).
    q : array_like, shape (M,) or (T, M)
        Posture(s) [rad].
    eta : array_like, shape (M,) or (T, M)
        Joint multipliers (module docstring).
    exponent : float
        ``r > 1``.

    Returns
    -------
    ndarray, shape (N,) or (T, N)
        Forces [N]; their torque ``A(q) @ f`` is the one whose optimum they are.
    """
    A = model.moment_arms(q)
    E, batch = as_frames(eta, model.n_coordinates, "eta", model.coordinates)
    out = response_forces(A, E if (batch or A.ndim == 3) else E[0], pcsa=model.pcsa,
                          fmax=model.fmax, exponent=exponent)
    return out
