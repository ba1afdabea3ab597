"""Plots of pmfc results (matplotlib, the extra ``pmfc[plot]``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .estimation import Estimate

__all__ = ["muscle_forces"]


def _pyplot() -> Any:
    try:
        import matplotlib

        if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
            import os

            if not os.environ.get("DISPLAY"):
                matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - only without matplotlib
        raise ImportError("pmfc.plot needs matplotlib: pip install 'pmfc[plot]'") from e
    return plt


def muscle_forces(est: Estimate, *, ax: Any = None, show_fmax: bool = True) -> Any:
    """Bar chart of the estimated muscle forces [N] of one posture.

    Parameters
    ----------
    est : Estimate
        A single-posture estimate (``pmfc.estimate``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    show_fmax : bool
        Mark each muscle's maximal force ``fmax`` [N].

    Returns
    -------
    matplotlib Axes
    """
    if est.is_batch:
        raise ValueError("muscle_forces draws one posture; pass est.frame(t)")
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(est.muscles) + 1.5), 3.2))
    x = np.arange(len(est.muscles))
    ax.bar(x, est.forces, color="tab:red", label="force")
    if show_fmax:
        ax.scatter(x, est.fmax, marker="_", s=200, color="k", label="fmax")
    many = len(est.muscles) > 8
    ax.set_xticks(x, est.muscles, rotation=45 if many else 0, ha="right" if many else "center")
    ax.set_ylabel("muscle force [N]")
    ax.set_title("Crowninshield estimate (solver " + est.solver + ")")
    ax.legend(frameon=False)
    ax.figure.tight_layout()
    return ax
