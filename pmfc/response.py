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

from ._common import real
from .errors import PmfcTypeError, PmfcValueError
from .model import Model, as_frames

__all__ = ["response_forces", "response"]


def _exponent(exponent: Any) -> float:
    r = real(exponent, "exponent", "a number r > 1")
    if not (np.isfinite(r) and r > 1.0):
        raise PmfcValueError(f"exponent must be a finite number r > 1, got {exponent}")
    return r


def _array(x: Any, name: str, infinite: bool = False) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise PmfcValueError(f"{name} must be an array of numbers, got the string {x!r:.60}")
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise PmfcValueError(f"{name} must be an array of numbers, got {type(x).__name__} {x!r:.60}") from None
    if not np.all(~np.isnan(a) if infinite else np.isfinite(a)):
        raise PmfcValueError(f"{name} must be {'numbers, not NaN' if infinite else 'finite'}, got {x!r:.80}")
    return a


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
    A = _array(moment_arms, "moment_arms")
    eta = _array(eta, "eta")
    pcsa = _array(pcsa, "pcsa")
    fmax = _array(fmax, "fmax", infinite=True)
    r = _exponent(exponent)
    if A.ndim not in (2, 3) or A.shape[-2] == 0 or A.shape[-1] == 0:
        raise PmfcValueError(f"moment_arms must have shape (M, N) or (T, M, N) with M, N >= 1, got {A.shape}")
    M, N = A.shape[-2:]
    if eta.ndim not in (1, 2) or eta.shape[-1] != M:
        raise PmfcValueError(f"eta must have shape ({M},) or (T, {M}) to match moment_arms {A.shape}, got {eta.shape}")
    if A.ndim == 3 and eta.ndim == 2 and eta.shape[0] != A.shape[0]:
        raise PmfcValueError(f"eta has {eta.shape[0]} frames but moment_arms has {A.shape[0]}")
    if pcsa.shape != (N,) or np.any(pcsa <= 0):
        raise PmfcValueError(f"pcsa must be {N} positive areas [m²] (one per column of moment_arms), got shape "
                             f"{pcsa.shape}")
    if fmax.shape != (N,) or np.any(fmax < 0):
        raise PmfcValueError(f"fmax must be {N} forces >= 0 [N] (one per column of moment_arms), got shape "
                             f"{fmax.shape}")
    s = np.einsum("...mn,...m->...n", A, eta)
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
    if not isinstance(model, Model):
        hint = f"; load it first: pmfc.load_model({model!r})" if isinstance(model, str) else ""
        raise PmfcTypeError(f"model must be a pmfc.Model, got {type(model).__name__} {model!r:.60}{hint}")
    _exponent(exponent)
    A = model.moment_arms(q)
    E, batch = as_frames(eta, model.n_coordinates, "eta", model.coordinates)
    if batch and A.ndim == 3 and E.shape[0] != A.shape[0]:
        raise PmfcValueError(f"eta has {E.shape[0]} frames but q has {A.shape[0]}")
    out = response_forces(A, E if (batch or A.ndim == 3) else E[0], pcsa=model.pcsa,
                          fmax=model.fmax, exponent=exponent)
    return out
