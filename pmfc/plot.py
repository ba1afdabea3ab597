"""Plots of pmfc results (matplotlib, the extra ``pmfc[plot]``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .estimation import Estimate
from .planning import Plan

__all__ = ["muscle_forces", "rate_of_change"]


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


def rate_of_change(plan: Plan, *, ax: Any = None) -> Any:
    """Rate of change of every muscle's force under a plan (the seed paper's Fig. 7).

    Bars show ``forces / nominal - 1`` (0: unchanged, -0.5: halved); target muscles in
    red, the others in blue, each target's wanted rate as a black tick. Muscles idle in
    the nominal state (no rate defined) are drawn as hatched bars of their planned
    activation instead.

    Parameters
    ----------
    plan : Plan
        A single plan (``pmfc.plan``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.

    Returns
    -------
    matplotlib Axes
    """
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(plan.muscles) + 1.5), 3.2))
    x = np.arange(len(plan.muscles))
    targets = {t.muscle: t for t in plan.targets}
    is_t = np.array([m in targets for m in plan.muscles])
    change = plan.change
    defined = np.isfinite(change)
    ax.bar(x[defined & ~is_t], change[defined & ~is_t], color="tab:blue", label="non-target")
    ax.bar(x[defined & is_t], change[defined & is_t], color="tab:red", label="target")
    idle = ~defined
    if idle.any():
        act = plan.forces[idle] / plan._model.fmax[idle] if plan._model is not None else np.zeros(idle.sum())
        ax.bar(x[idle], act, color="none", edgecolor="grey", hatch="//", label="idle in nominal (activation)")
    for m, t in targets.items():
        if t.nominal > 0:
            ax.scatter([plan.muscles.index(m)], [t.wanted / t.nominal - 1], marker="_", s=250, color="k")
    ax.axhline(0.0, color="k", lw=0.8)
    many = len(plan.muscles) > 8
    ax.set_xticks(x, plan.muscles, rotation=45 if many else 0, ha="right" if many else "center")
    ax.set_ylabel("rate of change")
    ax.set_title(f"plan: {plan.status}")
    ax.legend(frameon=False, fontsize=8)
    ax.figure.tight_layout()
    return ax
