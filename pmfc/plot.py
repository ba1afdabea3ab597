"""Plots of pmfc results (matplotlib, the extra ``pmfc[plot]``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .estimation import Estimate
from .planning import Plan

__all__ = ["muscle_forces", "rate_of_change", "feasibility_map", "simulation", "check_result"]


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
        act = plan.forces[idle] / plan.model.fmax[idle] if plan.model is not None else np.zeros(idle.sum())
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


_SIDES = {"left": (0.01, 0.5, 90, "left", "center"), "right": (0.99, 0.5, 90, "right", "center"),
          "bottom": (0.5, 0.01, 0, "center", "bottom"), "top": (0.5, 0.99, 0, "center", "top")}


def _axis_label(dim: str) -> tuple[str, float]:
    """Axis label and the factor from a sweep dimension's values to the plotted ones."""
    if dim.startswith("gamma_"):
        return f"{dim[6:]} ratio to nominal", 1.0
    if dim.startswith("force_"):
        return f"{dim[6:]} force [N]", 1.0
    if dim.startswith("activation_"):
        return f"{dim[11:]} activation", 1.0
    if dim.startswith("q_"):
        return f"{dim[2:]} [deg]", 180.0 / np.pi
    if dim == "load":
        return "hand load [N]", 1.0
    return dim, 1.0


def feasibility_map(result: Any, x: str | None = None, y: str | None = None, *, ax: Any = None,
                    select: Any = None, annotate: bool = True) -> Any:
    """The feasible region of a sweep over two of its dimensions, with its boundary and reasons.

    Feasible points are drawn green, infeasible ones grey-red, undecided (search limit)
    and undefined points hatched; the boundary is the 0.5 contour of the verdict. On
    each side of the feasible region the most common ``reason`` among the infeasible
    points on that side is written along that edge (what bounds the region there).

    Parameters
    ----------
    result : xarray.Dataset
        A :func:`pmfc.sweep` result.
    x, y : str, optional
        The dimensions along the horizontal and vertical axes (e.g. ``"gamma_BIClong"``,
        ``"q_r_elbow_flex"``, drawn in degrees); by default the last two sweep
        dimensions.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    select : mapping, optional
        Index positions (``{"load": 0}``) for the sweep's other dimensions; those of
        length 1 need none.
    annotate : bool
        Write the bounding reasons along the edges.

    Returns
    -------
    matplotlib Axes
        With ``ax.pmfc_reasons``, the mapping side -> reason that was written.

    Raises
    ------
    ValueError
        For a dimension the result does not have, or other dimensions left with more
        than one value.
    """
    plt = _pyplot()
    ds, x, y = _map_plane(result, x, y, select)
    status = ds["status"].transpose(y, x).values.astype(str)
    reason = ds["reason"].transpose(y, x).values.astype(str)
    xl, xf = _axis_label(x)
    yl, yf = _axis_label(y)
    xv = (ds[x].values if x in ds.coords else np.arange(ds.sizes[x])) * xf
    yv = (ds[y].values if y in ds.coords else np.arange(ds.sizes[y])) * yf
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 4.5))
    from matplotlib.colors import ListedColormap

    code = np.where(status == "feasible", 1.0, np.where(status == "infeasible", 0.0, 0.5))
    ax.pcolormesh(xv, yv, code, cmap=ListedColormap(["#e8b4b4", "#d9d9d9", "#8fd18f"]), vmin=0, vmax=1,
                  shading="nearest")
    odd = (status == "undecided") | (status == "undefined")
    if odd.any():
        ax.contourf(xv, yv, odd.astype(float), levels=[0.5, 1.5], colors="none", hatches=["xx"])
    feas = status == "feasible"
    if feas.any() and (~feas).any() and min(code.shape) >= 2:
        ax.contour(xv, yv, feas.astype(float), levels=[0.5], colors="k", linewidths=1.5)
    written = _write_side_reasons(ax, status, reason) if annotate and (status == "infeasible").any() else {}
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    n_odd = int(odd.sum())
    ax.set_title(f"feasible: {int(feas.sum())} of {feas.size} points"
                 + (f" ({n_odd} undecided/undefined, hatched)" if n_odd else ""), fontsize=9)
    ax.pmfc_reasons = written
    ax.figure.tight_layout()
    return ax


def _map_plane(result: Any, x: str | None, y: str | None, select: Any) -> tuple[Any, str, str]:
    """The sweep result reduced to the plane ``(x, y)`` (``select`` applied, the others squeezed), and ``x, y``."""
    ds = result
    inner = {"muscle", "joint", "actuator"}
    dims = [d for d in ds["feasible"].dims if d not in inner]
    if select:
        ds = ds.isel(dict(select))
        dims = [d for d in ds["feasible"].dims if d not in inner]
    if x is None or y is None:
        rest = [d for d in dims if d not in (x, y)]
        if x is None and y is None:
            if len(dims) < 2:
                raise ValueError(f"feasibility_map needs two sweep dimensions, the result has {dims}")
            y, x = dims[-2], dims[-1]
        elif x is None:
            x = rest[-1] if rest else None
        else:
            y = rest[-1] if rest else None
    if x is None or y is None or x not in dims or y not in dims:
        bad = x if x not in dims else y
        raise ValueError(f"the result has no dimension {bad!r}; its sweep dimensions are {dims}")
    extra = [d for d in dims if d not in (x, y) and ds.sizes[d] > 1]
    if extra:
        raise ValueError(f"dimensions {extra} have several values: pick one with select={{name: index}}")
    ds = ds.squeeze([d for d in dims if d not in (x, y)], drop=True) if len(dims) > 2 else ds
    return ds, x, y


def _write_side_reasons(ax: Any, status: np.ndarray, reason: np.ndarray) -> dict[str, str]:
    """Write, on each side of the feasible region, the most common reason of the infeasible points there.

    A point's side is where it lies from the feasible points' centre (the map's centre
    when none is feasible), by the larger of its offsets. Returns side -> reason written.
    """
    feas = status == "feasible"
    iy, ix = np.nonzero(status == "infeasible")
    if feas.any():
        fy, fx = np.nonzero(feas)
        cy, cx = fy.mean(), fx.mean()
    else:
        cy, cx = (status.shape[0] - 1) / 2, (status.shape[1] - 1) / 2
    dx = (ix - cx) / max(status.shape[1], 1)
    dy = (iy - cy) / max(status.shape[0], 1)
    side = np.where(np.abs(dx) >= np.abs(dy), np.where(dx < 0, "left", "right"),
                    np.where(dy < 0, "bottom", "top"))
    written: dict[str, str] = {}
    for sname in ("left", "right", "bottom", "top"):
        rs = [r for r, s_ in zip(reason[iy, ix], side, strict=True) if s_ == sname and r]
        if not rs:
            continue
        common = max(set(rs), key=rs.count)
        written[sname] = common
        px, py, rot, ha, va = _SIDES[sname]
        ax.text(px, py, common, transform=ax.transAxes, rotation=rot, ha=ha, va=va, fontsize=7,
                wrap=True, bbox={"boxstyle": "round", "fc": "white", "alpha": 0.7, "lw": 0})
    return written


def _axes_grid(plt: Any, axes: Any, n: int, width: float = 7.5, height: float = 2.1) -> list[Any]:
    """``n`` stacked axes sharing the time axis, or the ``axes`` given (checked for length)."""
    if axes is None:
        _, grid = plt.subplots(n, 1, figsize=(width, height * n + 0.6), sharex=True, squeeze=False)
        return list(grid[:, 0])
    axes = list(np.ravel(np.asarray(axes, dtype=object)))
    if len(axes) < n:
        raise ValueError(f"this plot needs {n} axes, got {len(axes)}")
    return axes[:n]


def _mark_modes(axes: Sequence[Any], switch_times: Sequence[float], modes: Sequence[str]) -> None:
    """A vertical line at every mode switch, labelled with the mode that starts there (top axes)."""
    for k, (ts, mode) in enumerate(zip(switch_times, modes, strict=True)):
        for ax in axes:
            if k > 0:
                ax.axvline(ts, color="0.35", ls="--", lw=0.9)
        axes[0].text(ts, 1.02, f" {mode}", transform=axes[0].get_xaxis_transform(), ha="left", va="bottom",
                     fontsize=8, color="0.2")


def simulation(result: Any, *, axes: Any = None) -> Any:
    """A simulated exercise over time (the views of Ödemiş & Baysal 2018, Figs. 9–12).

    Panels, top to bottom: the joint angles [deg], simulated (solid) against the exercise
    (dashed); the tracking errors ``q_d - q`` [deg]; the motor torques [N·m] (samples
    clipped to the motors' torque limits marked ``x``);
    and, when the result carries muscle forces (any non-zero), the arm's muscle forces
    [N]. Every mode switch is a vertical line labelled with the mode that starts there.

    Parameters
    ----------
    result : SimulationResult
        A :func:`pmfc.simulation.simulate` result (or ``Check.simulation``).
    axes : sequence of matplotlib Axes, optional
        Where to draw: three axes (angles, errors, torques), plus a fourth for the muscle
        forces when the result has them; a new figure by default.

    Returns
    -------
    ndarray of matplotlib Axes
        The axes drawn on, top to bottom.

    Raises
    ------
    ValueError
        When fewer axes are given than panels are drawn.
    """
    plt = _pyplot()
    t = np.asarray(result.t)
    forces = np.asarray(result.muscle_forces)
    has_forces = forces.size > 0 and bool(np.any(forces != 0.0))
    axs = _axes_grid(plt, axes, 4 if has_forces else 3)
    cols = [list(result.model_coordinates).index(c) for c in result.coordinates]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (c, col) in enumerate(zip(result.coordinates, cols, strict=True)):
        colour = colours[j % len(colours)]
        axs[0].plot(t, np.degrees(result.q[:, col]), color=colour, label=f"{c}")
        axs[0].plot(t, np.degrees(result.q_desired[:, j]), color=colour, ls="--", lw=1.0, label=f"{c} desired")
        axs[1].plot(t, np.degrees(result.error[:, j]), color=colour, label=c)
        axs[2].plot(t, result.motor_torque[:, j], color=colour, label=c)
        sat = np.asarray(result.saturated[:, j], bool)
        if sat.any():
            axs[2].plot(t[sat], result.motor_torque[sat, j], "x", color=colour, ms=4, label=f"{c} saturated")
    axs[0].set_ylabel("joint angle [deg]")
    axs[1].set_ylabel("tracking error [deg]")
    axs[1].axhline(0.0, color="k", lw=0.6)
    axs[2].set_ylabel("motor torque [N·m]")
    axs[2].axhline(0.0, color="k", lw=0.6)
    if has_forces:
        for k, m in enumerate(result.muscles):
            if np.any(forces[:, k] != 0.0):
                axs[3].plot(t, forces[:, k], label=m, lw=1.1)
        axs[3].set_ylabel("muscle force [N]")
    for ax in axs:
        ax.legend(frameon=False, fontsize=7, loc="upper right", ncol=2 if ax is not axs[-1] or not has_forces else 3)
        ax.grid(alpha=0.3)
    _mark_modes(axs, result.switch_times, result.modes)
    axs[-1].set_xlabel("time [s]")
    if result.stopped:
        axs[0].set_title(f"stopped: {result.stopped}", fontsize=8, pad=14)
    axs[0].figure.tight_layout()
    return np.asarray(axs, dtype=object)


def check_result(check: Any, *, axes: Any = None) -> Any:
    """A :func:`pmfc.check` outcome: planned against simulated angles, motor torque against its limits.

    Top panel: every model coordinate's planned angle (dashed) and simulated angle
    (solid) [deg]. Bottom panel: the torque each orthosis motor applied (solid), the
    plan's feedforward ``tau_assist + M_o qdd + V_o qd + G_o`` (dashed) and the motors'
    torque limits ``±limit`` (dotted) [N·m]. The title gives the verdict and the first
    reason when the check failed.

    Parameters
    ----------
    check : Check
        A :func:`pmfc.check` result.
    axes : sequence of two matplotlib Axes, optional
        Where to draw (angles, torques); a new figure by default.

    Returns
    -------
    ndarray of matplotlib Axes
        The two axes drawn on.

    Raises
    ------
    ValueError
        When fewer than two axes are given.
    """
    plt = _pyplot()
    axs = _axes_grid(plt, axes, 2, height=2.4)
    t = np.asarray(check.t)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, c in enumerate(check.coordinates):
        colour = colours[i % len(colours)]
        axs[0].plot(t, np.degrees(check.q_planned[:, i]), color=colour, ls="--", lw=1.0, label=f"{c} planned")
        axs[0].plot(t, np.degrees(check.q[:, i]), color=colour, lw=1.4, alpha=0.8, label=f"{c} simulated")
    for j, c in enumerate(check.joints):
        colour = colours[j % len(colours)]
        axs[1].plot(t, check.motor_torque[:, j], color=colour, label=f"{c} applied")
        axs[1].plot(t, check.motor_planned[:, j], color=colour, ls="--", lw=1.0, label=f"{c} planned")
        lim = float(check.torque_limits[j])
        if np.isfinite(lim):
            for sign in (1.0, -1.0):
                axs[1].axhline(sign * lim, color=colour, ls=":", lw=1.0,
                               label=f"{c} limit ±{lim:g} N·m" if sign > 0 else None)
    axs[0].set_ylabel("joint angle [deg]")
    axs[1].set_ylabel("motor torque [N·m]")
    axs[1].set_xlabel("time [s]")
    for ax in axs:
        ax.legend(frameon=False, fontsize=7, loc="best", ncol=2)
        ax.grid(alpha=0.3)
    title = f"check {'passed' if check.ok else 'FAILED'}: max drift {float(np.max(check.drift)):.2g} rad"
    if check.reasons:
        first = check.reasons[0]
        title += "\n" + (first if len(first) <= 110 else first[:107] + "...")
    axs[0].set_title(title, fontsize=8)
    axs[0].figure.tight_layout()
    return np.asarray(axs, dtype=object)
