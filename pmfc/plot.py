"""Plots of pmfc results (matplotlib, the extra ``pmfc[plot]``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import real
from .errors import PmfcTypeError, PmfcValueError
from .estimation import Estimate
from .planning import Plan

__all__ = ["muscle_forces", "muscle_forces_over_time", "rate_of_change", "feasibility_map", "simulation",
           "joint_tracking", "check_result"]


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
        raise PmfcValueError("muscle_forces draws one posture; pass est.frame(t)")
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


def muscle_forces_over_time(est: Estimate, time: Any, *, ax: Any = None, muscles: Sequence[str] | None = None) -> Any:
    """The estimated muscle forces [N] of a motion against time [s], one line per muscle.

    Past ten muscles the colours repeat with another line style (dashed, then dotted,
    then dash-dotted), and the legend, beside the axes, takes a column per 20 muscles.

    Parameters
    ----------
    est : Estimate
        A batch estimate, one frame per time (``pmfc.estimate`` of a motion's postures
        and torques).
    time : array_like, shape (T,)
        The time of each frame [s] (``Motion.time``), ``T = len(est)``.
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    muscles : sequence of str, optional
        The muscles to draw, in this order; every muscle of ``est`` by default.

    Returns
    -------
    matplotlib Axes

    Raises
    ------
    PmfcValueError
        For a single-posture ``est``, a ``time`` that is not ``T`` finite numbers, an
        empty ``muscles`` or a muscle given twice.
    PmfcTypeError
        For an ``est`` that is not an Estimate, a ``time`` that is not numbers or a
        ``muscles`` that is a string or holds something other than strings.
    UnknownMuscleError
        For a name in ``muscles`` that is not a muscle of ``est``, with the close matches.
    """
    if not isinstance(est, Estimate):
        raise PmfcTypeError(f"est must be a pmfc.Estimate, got {type(est).__name__}")
    if not est.is_batch:
        raise PmfcValueError("muscle_forces_over_time draws a batch of frames over time; for one posture use "
                             "muscle_forces(est)")
    t = _times(time, len(est))
    names = _muscle_names(est, muscles)
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 3.6))
    styles = ("-", "--", ":", "-.")
    for k, m in enumerate(names):
        ax.plot(t, est.force(m), linestyle=styles[(k // 10) % len(styles)], color=f"C{k % 10}", label=m)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("muscle force [N]")
    if t[-1] > t[0]:
        ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_title(f"Crowninshield estimate over {len(est)} frames (solver {est.solver})", fontsize=10)
    ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8 if len(names) > 10 else None,
              ncol=max(1, -(-len(names) // 20)))
    ax.figure.tight_layout()
    return ax


def _times(time: Any, n: int) -> np.ndarray:
    """``time`` as ``n`` finite floats [s]; PmfcTypeError/PmfcValueError naming it."""
    if isinstance(time, (str, bytes)):
        raise PmfcTypeError(f"time must be an array of times [s], got the string {time!r:.40}")
    try:
        t = np.asarray(time, dtype=float)
    except (TypeError, ValueError):
        raise PmfcTypeError(f"time must be an array of times [s], got {type(time).__name__}") from None
    if t.shape != (n,):
        raise PmfcValueError(f"time must have shape (T,) = ({n},), one time [s] per frame of est, got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise PmfcValueError(f"time must be finite; time[{int(np.argmin(np.isfinite(t)))}] is not")
    return t


def _muscle_names(est: Estimate, muscles: Any) -> list[str]:
    """The muscles to draw: every muscle of ``est``, or ``muscles`` checked (each a muscle of ``est``, once)."""
    if muscles is None:
        return list(est.muscles)
    if isinstance(muscles, (str, bytes)):
        raise PmfcTypeError(f"muscles must be a sequence of names (['{muscles!s:.40}']), got the string "
                            f"{muscles!r:.40}")
    try:
        names = list(muscles)
    except TypeError:
        raise PmfcTypeError(f"muscles must be a sequence of names, got {type(muscles).__name__}") from None
    if not names:
        raise PmfcValueError("muscles is empty: name at least one muscle, or leave it out for all")
    for m in names:
        if not isinstance(m, str):
            raise PmfcTypeError(f"muscles must hold names (str), got {type(m).__name__} {m!r:.40}")
        est.force(m)  # an UnknownMuscleError with the close names
    dup = sorted({m for m in names if names.count(m) > 1})
    if dup:
        raise PmfcValueError(f"muscles names {dup} more than once; give each once")
    return names


#: Above this many muscles, :func:`rate_of_change` draws horizontal bars, sorted, by default.
HORIZONTAL_ABOVE = 12


def rate_of_change(plan: Plan, *, ax: Any = None, orientation: str | None = None, sort: bool | None = None,
                   top: int | None = None, limit: float | None = None) -> Any:
    """Rate of change of every muscle's force under a plan (Fig. 7 of Ding, Ueda & Ogasawara 2008).

    Bars show ``forces / nominal - 1`` in percent (0: unchanged, -50 %: halved); target
    muscles in red, the others in blue, each target's wanted rate as a black bar across
    it. Muscles idle in the nominal state (no rate defined) are drawn as hatched bars of
    their planned activation [%] instead, their names in grey. The legend names every
    style drawn.

    Up to :data:`HORIZONTAL_ABOVE` muscles the bars stand in the model's order (the
    paper's view); above, they lie horizontally, sorted from the largest increase down
    (idle muscles last), the figure's height growing with the muscle count, and the
    targets' and the ``top`` largest other changes are written at their bars. A change
    far beyond all the others (more than 4x the next) is cut at the axis' end, its value
    written there, so that the others stay readable.

    Parameters
    ----------
    plan : Plan
        A single plan (``pmfc.plan``).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default (sized for the muscle count).
    orientation : {"vertical", "horizontal"}, optional
        The bars' direction; by default horizontal above :data:`HORIZONTAL_ABOVE` muscles.
    sort : bool, optional
        Sort the bars by their change (idle muscles last); by default when horizontal.
    top : int, optional
        How many of the largest non-target changes get their value written (besides the
        targets'); by default 6 when horizontal, 0 when vertical.
    limit : float, optional
        The axis' extent on the change side [rate, 1 = 100 %]; bars beyond are cut there
        with their value written. By default only an outlying change is cut;
        ``numpy.inf`` cuts none.

    Returns
    -------
    matplotlib Axes

    Raises
    ------
    PmfcTypeError, PmfcValueError
        For a ``plan`` that is not one :class:`pmfc.Plan`, an ``orientation`` other than
        the two, a ``sort`` that is not a bool, a ``top`` that is not an integer >= 0, or a
        ``limit`` that is not a number > 0.
    """
    _check_bar_options(plan, sort, top, limit)
    plt = _pyplot()
    bars = _Bars.of(plan, orientation, sort, top)
    n, horizontal = len(bars.names), bars.horizontal
    own = ax is None
    if ax is None:  # sized for the muscles: a row (horizontal) or a column (vertical) of 0.19 in / 0.7 in each
        size = (6.4, 0.19 * n + 1.9) if horizontal else (max(5.0, 0.7 * n + 1.8), 3.8)
        _, ax = plt.subplots(figsize=size)
    lim = bars.limit(limit)
    drawn = np.clip(bars.val, -lim, lim) if np.isfinite(lim) else bars.val
    handles = _draw_bars(ax, bars, drawn, lim)
    _write_values(ax, bars, drawn, lim)
    labels = _bar_axes(ax, bars, drawn, lim)
    title = f"plan {plan.status}" + (": " + ", ".join(f"{t.muscle} {t.label}" for t in plan.targets)
                                     if plan.targets else "")
    if plan.model is not None and getattr(plan.model, "name", None):
        title = f"{plan.model.name} " + title
    for _ in range(2):  # the title wrapped to the axes as laid out, then laid out again with it
        _fit_title(ax, [title], fontsize=10)
        _legend_below(ax, handles, own, fontsize=8)
    if not horizontal and _overlapping(ax.figure, labels):  # names too long to stand side by side
        for lab in labels:
            lab.set(rotation=40, ha="right", rotation_mode="anchor")
        _legend_below(ax, handles, own, fontsize=8)
    return ax


def _check_bar_options(plan: Any, sort: Any, top: Any, limit: Any) -> None:
    """:func:`rate_of_change`'s options checked, naming the one that is off (``orientation``: :meth:`_Bars.of`)."""
    if not isinstance(plan, Plan):
        raise PmfcTypeError(f"plan must be one pmfc.Plan (draw a batch's plans one at a time), got "
                            f"{type(plan).__name__}")
    if sort is not None and not isinstance(sort, (bool, np.bool_)):
        raise PmfcTypeError(f"sort must be True or False, got {type(sort).__name__}")
    if top is not None and (isinstance(top, (bool, np.bool_)) or not isinstance(top, (int, np.integer)) or top < 0):
        raise PmfcValueError(f"top must be an integer >= 0 (how many other changes to write), got {top!r}")
    if limit is not None:
        limit = real(limit, "limit", "a number > 0 [rate, 1 = 100 %]")
        if not limit > 0:  # NaN too
            raise PmfcValueError(f"limit must be > 0 [rate, 1 = 100 %] (numpy.inf cuts none), got {limit!r}")


@dataclass(frozen=True)
class _Bars:
    """What :func:`rate_of_change` draws, in the bars' order: names, values, which are targets or idle."""

    names: list[str]
    val: np.ndarray  # the rate of change, or the planned activation of an idle muscle
    dfn: np.ndarray  # whether the rate is defined (the muscle is not idle in the nominal state)
    is_t: np.ndarray  # whether it is a target
    wanted: dict[str, float]  # each target's wanted rate
    horizontal: bool
    top: int

    @classmethod
    def of(cls, plan: Plan, orientation: str | None, sort: bool | None, top: int | None) -> _Bars:
        """The bars of ``plan``, with :func:`rate_of_change`'s defaults for the options left None."""
        n = len(plan.muscles)
        if orientation is None:
            orientation = "horizontal" if n > HORIZONTAL_ABOVE else "vertical"
        if orientation not in ("vertical", "horizontal"):
            raise PmfcValueError(f"orientation must be 'vertical' or 'horizontal', got {orientation!r}")
        horizontal = orientation == "horizontal"
        sort = horizontal if sort is None else bool(sort)
        top = (6 if horizontal else 0) if top is None else max(int(top), 0)
        targets = {t.muscle: t for t in plan.targets}
        change = np.asarray(plan.change, dtype=float)
        defined = np.isfinite(change)
        if plan.model is not None:
            activation = np.asarray(plan.forces, dtype=float) / np.asarray(plan.model.fmax, dtype=float)
        else:
            activation = np.zeros(n)
        value = np.where(defined, change, activation)
        order = np.arange(n)
        if sort:  # largest increase first, the idle muscles last (by activation)
            order = np.array(sorted(range(n), key=lambda j: (not defined[j], -value[j])), dtype=int)
        names = [plan.muscles[j] for j in order]
        return cls(names, value[order], defined[order], np.array([m in targets for m in names], dtype=bool),
                   {m: t.wanted / t.nominal - 1 for m, t in targets.items() if t.nominal > 0}, horizontal, top)

    def limit(self, limit: float | None) -> float:
        """The axis' extent on the change side: ``limit``, or by default an outlier's cut (inf: none)."""
        if limit is not None:
            return float(limit)
        shown = np.concatenate([self.val[self.dfn], list(self.wanted.values()), [0.0]])
        mags = np.sort(np.abs(shown))[::-1]
        if len(mags) > 1 and mags[1] > 0 and mags[0] > 4 * mags[1]:
            return float(1.6 * mags[1])
        return float("inf")


def _draw_bars(ax: Any, bars: _Bars, drawn: np.ndarray, lim: float) -> list[Any]:
    """The bars (non-targets, targets, idle muscles), the wanted marks and the zero line; the legend's handles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    horizontal, dfn, is_t = bars.horizontal, bars.dfn, bars.is_t
    pos = np.arange(len(bars.names))
    bar = ax.barh if horizontal else ax.bar
    kw = {"height": 0.75} if horizontal else {"width": 0.75}
    handles: list[Any] = []
    for mask, colour, label in ((dfn & ~is_t, "tab:blue", "non-target"), (dfn & is_t, "tab:red", "target")):
        if mask.any():
            bar(pos[mask], drawn[mask], color=colour, zorder=2, **kw)
            handles.append(Patch(color=colour, label=label))
    idle = ~dfn
    if idle.any():
        bar(pos[idle], drawn[idle], color="none", edgecolor="grey", hatch="///", zorder=2, **kw)
        handles.append(Patch(facecolor="none", edgecolor="grey", hatch="///",
                             label="idle in nominal (grey name):\nplanned activation [%]"))
    for k, m in enumerate(bars.names):
        if m in bars.wanted:
            w = float(np.clip(bars.wanted[m], -lim, lim)) if np.isfinite(lim) else bars.wanted[m]
            span = (k - 0.5, k + 0.5)
            (ax.vlines(w, *span, color="k", lw=2.2, zorder=3) if horizontal
             else ax.hlines(w, *span, color="k", lw=2.2, zorder=3))
    if bars.wanted:
        handles.append(Line2D([], [], color="k", lw=2.2, label="wanted (target)"))
    (ax.axvline if horizontal else ax.axhline)(0.0, color="k", lw=0.8, zorder=2.5)
    return handles


def _write_values(ax: Any, bars: _Bars, drawn: np.ndarray, lim: float) -> None:
    """Values written at the bars: the targets', the largest others' and any cut at the axis' end."""
    val, dfn, horizontal = bars.val, bars.dfn, bars.horizontal
    extent = np.abs(np.concatenate([drawn, [0.0]])).max()
    pad = 0.02 * (extent if extent > 0 else 1.0)
    ranked = _largest(val, dfn & ~bars.is_t, bars.top)
    cut = [k for k in range(len(val)) if dfn[k] and abs(val[k]) > lim]
    for k in sorted(set(ranked) | set(np.flatnonzero(bars.is_t & dfn).tolist()) | set(cut)):
        v = float(val[k])
        text = f"{100 * v:+.0f}%" if abs(v) >= 0.095 else f"{100 * v:+.1f}%"
        d = float(drawn[k])
        inside = k in cut  # at the axis' end: written inside the bar
        sgn = 1.0 if d >= 0 else -1.0
        at = d - sgn * pad if inside else d + sgn * pad
        style = {"fontsize": 7, "color": "white" if inside else "0.15", "zorder": 4,
                 "fontweight": "bold" if inside else "normal"}
        if horizontal:
            ha = ("right" if sgn > 0 else "left") if inside else ("left" if sgn > 0 else "right")
            ax.text(at, k, text, ha=ha, va="center", **style)
        else:
            va = ("top" if sgn > 0 else "bottom") if inside else ("bottom" if sgn > 0 else "top")
            ax.text(k, at, text, ha="center", va=va, rotation=90 if inside else 0, **style)


def _bar_axes(ax: Any, bars: _Bars, drawn: np.ndarray, lim: float) -> list[Any]:
    """The muscle names (idle ones grey), the percent axis and its room for the written values; the name labels."""
    from matplotlib.ticker import PercentFormatter

    n, horizontal = len(bars.names), bars.horizontal
    pos = np.arange(n)
    fmt = PercentFormatter(1.0, decimals=None)
    if horizontal:
        ax.set_yticks(pos, bars.names, fontsize=8)
        ax.set_ylim(n - 0.5, -0.5)  # the first muscle on top
        ax.xaxis.set_major_formatter(fmt)
        ax.set_xlabel("rate of change, planned / nominal force - 1 [%]")
        ax.grid(axis="x", alpha=0.3, zorder=0)
        labels = ax.get_yticklabels()
    else:
        ax.set_xticks(pos, bars.names, fontsize=9)
        ax.set_xlim(-0.6, n - 0.4)
        ax.yaxis.set_major_formatter(fmt)
        ax.set_ylabel("rate of change [%]\n(planned / nominal force - 1)")
        ax.grid(axis="y", alpha=0.3, zorder=0)
        labels = ax.get_xticklabels()
    for lab, d in zip(labels, bars.dfn, strict=True):
        if not d:
            lab.set_color("0.45")
    # Room for the values written beyond the bars.
    lo, hi = (ax.get_xlim() if horizontal else ax.get_ylim())
    span = hi - lo
    lo2, hi2 = (lo - 0.08 * span if lo < 0 else lo), hi + 0.08 * span
    if np.isfinite(lim):
        lo2, hi2 = max(lo2, -lim), min(hi2, lim)
        if drawn.min() >= 0:
            lo2 = min(lo, 0.0)
    (ax.set_xlim if horizontal else ax.set_ylim)(lo2, hi2)
    return labels


def _largest(val: np.ndarray, among: np.ndarray, top: int) -> list[int]:
    """The indices of the ``top`` largest changes ``val`` among ``among``: half increases, half decreases.

    A side with fewer changes leaves its share to the other; changes under 0.05 % are not counted.
    """
    idx = np.flatnonzero(among & (np.abs(val) > 5e-4))
    up = [int(k) for k in idx[np.argsort(-val[idx], kind="stable")] if val[k] > 0]
    down = [int(k) for k in idx[np.argsort(val[idx], kind="stable")] if val[k] < 0]
    n_up = min(len(up), max((top + 1) // 2, top - len(down)))
    return up[:n_up] + down[:top - n_up]


def _fit_title(ax: Any, lines: Sequence[str], fontsize: float) -> None:
    """The title of ``ax``: each of ``lines`` on its own, wrapped to the axes' width (as drawn now)."""
    renderer = ax.figure.canvas.get_renderer()
    room = ax.get_window_extent(renderer).width * 0.98
    width = max(len(line) for line in lines)
    while True:
        ax.set_title(_wrap("\n".join(lines), width), fontsize=fontsize)
        if width <= 20 or ax.title.get_window_extent(renderer).width <= room:
            return
        width = max(int(width * 0.92), 20)


def _legend_below(ax: Any, handles: list[Any], own: bool, fontsize: float) -> None:
    """The legend: below the axes across the figure (a figure of its own), else where it hides least.

    Lays the figure out (``tight_layout``) with room for it.
    """
    fig = ax.figure
    if not handles:
        fig.tight_layout()
        return
    if not own:
        ax.legend(handles=handles, loc="best", frameon=True, framealpha=0.8, fontsize=fontsize - 1)
        fig.tight_layout()
        return
    for old in list(fig.legends):
        old.remove()
    renderer = fig.canvas.get_renderer()
    width = fig.get_size_inches()[0] * fig.dpi
    ncol = len(handles)
    while True:  # as many columns as fit the figure's width
        leg = fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
                         frameon=False, fontsize=fontsize)
        if ncol == 1 or leg.get_window_extent(renderer).width <= 0.98 * width:
            break
        leg.remove()
        ncol -= 1
    height = leg.get_window_extent(renderer).height / (fig.get_size_inches()[1] * fig.dpi)
    fig.tight_layout(rect=(0.0, min(height + 0.01, 0.5), 1.0, 1.0))


def _overlapping(fig: Any, texts: Sequence[Any]) -> bool:
    """Whether any two of ``texts`` (drawn) overlap."""
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in texts if t.get_text()]
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def _wrap(text: str, width: int) -> str:
    """``text`` wrapped to lines of at most ``width`` characters (each line of it on its own)."""
    import textwrap

    return "\n".join(textwrap.fill(line, max(int(width), 10), break_on_hyphens=False) for line in text.split("\n"))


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
    """The feasible region of a sweep over two of its dimensions, or a region map's exact one.

    For a sweep: feasible points are drawn green, infeasible ones grey-red, undecided
    (search limit) and undefined points hatched; the boundary is the 0.5 contour of the
    verdict. On each side of the feasible region the most common ``reason`` among the
    infeasible points on that side is written along that edge (what bounds the region
    there).

    For a :class:`~pmfc.planning.regions.ReachableSet` of two muscles
    (``pmfc.regions(...).reachable([m0, m1])``): the exact reachable set, the union of
    its regions' polygons (segments and points where a region's image has no area),
    in ratios to the nominal forces (in N where a nominal force is zero); its boundary
    (:meth:`~pmfc.planning.regions.ReachableSet.boundary`) is drawn as it is, no grid,
    each piece labelled with what bounds it there (an actuator at a limit, a muscle
    that reaches zero or saturates).

    Parameters
    ----------
    result : xarray.Dataset or ReachableSet
        A :func:`pmfc.sweep` result, or the reachable set of two muscles.
    x, y : str, optional
        The dimensions along the horizontal and vertical axes (e.g. ``"gamma_BIClong"``,
        ``"q_r_elbow_flex"``, drawn in degrees); by default the last two sweep
        dimensions. For a reachable set, its two muscles' names (by default in its order).
    ax : matplotlib Axes, optional
        Where to draw; a new figure by default.
    select : mapping, optional
        Index positions (``{"load": 0}``) for the sweep's other dimensions; those of
        length 1 need none (not for a reachable set).
    annotate : bool
        Write the bounding reasons along the edges.

    Returns
    -------
    matplotlib Axes
        With ``ax.pmfc_reasons``, the mapping side -> reason that was written (for a
        reachable set: label -> its boundary pieces, each a ``(2, 2)`` array of ends in
        the axes' units).

    Raises
    ------
    ValueError
        For a dimension the result does not have, or other dimensions left with more
        than one value.
    """
    from .planning.regions import ReachableSet, RegionMap

    if isinstance(result, RegionMap):
        raise PmfcTypeError("feasibility_map draws a sweep's Dataset or a two-muscle ReachableSet; for a region "
                            "map pass its reachable set, map.reachable([muscle_x, muscle_y])")
    if ax is not None and not callable(getattr(ax, "add_patch", None)):
        raise PmfcTypeError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    if isinstance(result, ReachableSet):
        if select is not None:
            raise PmfcValueError("select is for a sweep's other dimensions; a reachable set has none")
        return _reachable_map(result, x, y, ax, annotate)
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ds, x, y = _map_plane(result, x, y, select)
    status = ds["status"].transpose(y, x).values.astype(str)
    reason = ds["reason"].transpose(y, x).values.astype(str)
    xl, xf = _axis_label(x)
    yl, yf = _axis_label(y)
    xv = (ds[x].values if x in ds.coords else np.arange(ds.sizes[x])) * xf
    yv = (ds[y].values if y in ds.coords else np.arange(ds.sizes[y])) * yf
    own = ax is None
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 5.2))
    colours = {"infeasible": "#e8b4b4", "odd": "#d9d9d9", "feasible": "#8fd18f"}
    code = np.where(status == "feasible", 1.0, np.where(status == "infeasible", 0.0, 0.5))
    ax.pcolormesh(xv, yv, code, cmap=ListedColormap([colours["infeasible"], colours["odd"], colours["feasible"]]),
                  vmin=0, vmax=1, shading="nearest")
    odd = (status == "undecided") | (status == "undefined")
    if odd.any():
        ax.contourf(xv, yv, odd.astype(float), levels=[0.5, 1.5], colors="none", hatches=["xx"])
    feas = status == "feasible"
    boundary = bool(feas.any() and (~feas).any() and min(code.shape) >= 2)
    if boundary:
        ax.contour(xv, yv, feas.astype(float), levels=[0.5], colors="k", linewidths=1.5)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    handles: list[Any] = [Patch(color=colours["feasible"], label="feasible"),
                          Patch(color=colours["infeasible"], label="infeasible")]
    if odd.any():
        handles.append(Patch(facecolor=colours["odd"], edgecolor="0.3", hatch="xx", lw=0,
                             label="undecided / undefined"))
    if boundary:
        handles.append(Line2D([], [], color="k", lw=1.5, label="boundary"))
    n_odd = int(odd.sum())
    counts = (f"feasible: {int(feas.sum())} of {feas.size} points"
              + (f", {n_odd} undecided or undefined" if n_odd else ""))
    head, task = _map_title(ds, (x, y))
    lines = [head + (": " if head else "") + counts] + ([task] if task else [])
    for _ in range(2):  # the title wrapped to the axes as laid out, then laid out again with it
        _fit_title(ax, lines, fontsize=9)
        _legend_below(ax, handles, own, fontsize=8)
    written = (_write_side_reasons(ax, status, reason, xv, yv) if annotate and (status == "infeasible").any()
               else {})
    ax.pmfc_reasons = written
    return ax


def _reachable_map(reach: Any, x: str | None, y: str | None, ax: Any, annotate: bool) -> Any:
    """:func:`feasibility_map` of a two-muscle reachable set: its exact polygons and labelled boundary."""
    plt = _pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.patches import Polygon as PolygonPatch

    names = list(reach.muscles)
    if len(names) != 2:
        raise PmfcValueError(f"feasibility_map draws the reachable set of two muscles; this one has {len(names)} "
                             f"({', '.join(names)})")
    if x is None:
        x = names[1] if y == names[0] else names[0]
    if y is None:
        y = names[1] if x == names[0] else names[0]
    if sorted([x, y]) != sorted(names):
        raise PmfcValueError(f"x and y must be the reachable set's muscles {names}, got x={x!r}, y={y!r}")
    order = [names.index(x), names.index(y)]
    f0 = np.asarray(reach.map.nominal.forces)[reach.index][order]
    use_ratio = bool(np.all(f0 > 1e-6 * reach.map.model.fmax[reach.index][order]))  # as contains() takes ratios
    key = "ratios" if use_ratio else "forces"
    unit = " / nominal" if use_ratio else " force [N]"
    own = ax is None
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 5.2))
    green = "#8fd18f"
    areal = 0
    for poly in reach.polygons:
        V = poly[key][:, order]
        if len(V) >= 3:
            ax.add_patch(PolygonPatch(V, closed=True, facecolor=green, edgecolor=green, lw=0.5))
            areal += 1
        elif len(V) == 2:
            ax.plot(V[:, 0], V[:, 1], color="#2e8b2e", lw=2.0, solid_capstyle="round")
        else:
            ax.plot(V[:, 0], V[:, 1], "o", color="#2e8b2e", ms=4)
    pieces = reach.boundary() if areal else []
    labelled: dict[str, list[np.ndarray]] = {}
    for piece in pieces:
        E = piece[key][:, order]
        ax.plot(E[:, 0], E[:, 1], color="k", lw=1.5)
        labelled.setdefault(piece["label"], []).append(E)
    ax.autoscale_view()
    ax.margins(0.25 if annotate and labelled else 0.08)
    if annotate and labelled:
        # Each label once, at the middle of its longest piece, just outside the set: the
        # pieces run counter-clockwise, so (dy, -dx) points out (both axes scale positively;
        # swapped axes mirror the plane and turn it inward).
        flip = -1.0 if order == [1, 0] else 1.0
        span = np.ptp(np.vstack([E for es in labelled.values() for E in es]), axis=0)
        span = np.where(span > 0, span, 1.0)
        lengths = {lab: max(float(np.linalg.norm((E[1] - E[0]) / span)) for E in es) for lab, es in labelled.items()}
        for lab in sorted(lengths, key=lambda lab_: -lengths[lab_])[:8]:
            E = max(labelled[lab], key=lambda E_: float(np.linalg.norm((E_[1] - E_[0]) / span)))
            d = (E[1] - E[0]) / span
            n = flip * np.array([d[1], -d[0]]) / max(float(np.linalg.norm(d)), 1e-300)
            ha = "left" if n[0] > 0.4 else "right" if n[0] < -0.4 else "center"
            va = "bottom" if n[1] > 0.4 else "top" if n[1] < -0.4 else "center"
            ax.annotate(_wrap(lab, 28), E.mean(axis=0), xytext=(5 * n[0], 5 * n[1]), textcoords="offset points",
                        fontsize=6.5, ha=ha, va=va, color="0.15", annotation_clip=False)
    ax.set_xlabel(x + unit)
    ax.set_ylabel(y + unit)
    handles: list[Any] = [Patch(color=green, label="reachable (exact)")]
    if pieces:
        handles.append(Line2D([], [], color="k", lw=1.5, label="boundary"))
    n_reg = len(reach.map)
    lines = [f"reachable {x} x {y}: {n_reg} region{'s' if n_reg != 1 else ''} (exact, no grid)"]
    for _ in range(2):
        _fit_title(ax, lines, fontsize=9)
        _legend_below(ax, handles, own, fontsize=8)
    ax.pmfc_reasons = labelled
    return ax


def _device_label(text: str) -> str:
    """A device's short name from a sweep's ``device`` attribute (the device's ``repr``)."""
    import re

    named = re.match(r"<pmfc\.Device '([^']+)'", text)
    if named:
        return named.group(1)
    ideal = re.match(r"IdealDevice\(joints=(.*)\)$", text)
    if ideal:
        joints = ideal.group(1)
        return "ideal device" + (" (all joints)" if joints == "all" else " on " + joints.strip("[]").replace("'", ""))
    linear = re.match(r"LinearDevice\((\d+) actuators", text)
    if linear:
        return f"linear device ({linear.group(1)} actuators)"
    return text if len(text) <= 40 else text[:37] + "..."


def _map_title(ds: Any, plane: tuple[str, str]) -> tuple[str, str]:
    """The map's title from the sweep's attributes and coordinates: (model + device, the fixed task).

    The fixed task: the posture [deg] of the coordinates not swept, the hand load [N] (or
    the task torque [N·m]) and the targets held at one value.
    """
    attrs = getattr(ds, "attrs", {}) or {}
    head = " + ".join(str(v) for v in (attrs.get("model"), _device_label(str(attrs["device"]))
                                       if "device" in attrs else None) if v)
    parts: list[str] = []
    coords = ds.coords
    swept_q = {d[2:] for d in plane if d.startswith("q_")}
    posture: dict[str, float] = {}
    if "q" in coords and coords["q"].dims == ("joint",):
        joints = [str(j) for j in coords["joint"].values]
        posture = dict(zip(joints, np.degrees(np.asarray(coords["q"].values, dtype=float)), strict=True))
    for name in coords:
        name = str(name)
        if name.startswith("q_") and coords[name].ndim == 0:
            posture[name[2:]] = float(np.degrees(float(coords[name].values)))
    posture = {c: v for c, v in posture.items() if c not in swept_q}
    if posture:
        parts.append("posture " + ", ".join(f"{c} {v:.4g}°" for c, v in posture.items()))
    if "load" in coords and coords["load"].ndim == 0:
        parts.append(f"load {float(coords['load'].values):.4g} N")
    elif "load" not in coords and "tau_task" in ds and ds["tau_task"].dims == ("joint",):
        parts.append("task torque (" + ", ".join(f"{float(v):.3g}" for v in ds["tau_task"].values) + ") N·m")
    fixed: list[str] = []
    for name in coords:
        name = str(name)
        if name in plane or coords[name].ndim != 0:
            continue
        v = float(coords[name].values)
        if name.startswith("gamma_"):
            fixed.append(f"{name[6:]} ×{v:.4g}")
        elif name.startswith("force_"):
            fixed.append(f"{name[6:]} {v:.4g} N")
        elif name.startswith("activation_"):
            fixed.append(f"{name[11:]} activation {v:.4g}")
    if fixed:
        parts.append("fixed " + ", ".join(fixed))
    return head, "; ".join(parts)


def _map_plane(result: Any, x: str | None, y: str | None, select: Any) -> tuple[Any, str, str]:
    """The sweep result reduced to the plane ``(x, y)`` (``select`` applied, the others squeezed), and ``x, y``."""
    import xarray

    if not isinstance(result, xarray.Dataset) or "feasible" not in result or "status" not in result:
        raise PmfcTypeError(f"feasibility_map draws a pmfc.sweep result (an xarray.Dataset with 'feasible' and "
                            f"'status') or a two-muscle ReachableSet, got {type(result).__name__}")
    ds: Any = result
    inner = {"muscle", "joint", "actuator"}
    dims = [d for d in ds["feasible"].dims if d not in inner]
    if select:
        ds = ds.isel(dict(select))
        dims = [d for d in ds["feasible"].dims if d not in inner]
    if x is None or y is None:
        rest = [d for d in dims if d not in (x, y)]
        if x is None and y is None:
            if len(dims) < 2:
                raise PmfcValueError(f"feasibility_map needs two sweep dimensions, the result has {dims}")
            y, x = dims[-2], dims[-1]
        elif x is None:
            x = rest[-1] if rest else None
        else:
            y = rest[-1] if rest else None
    if x is None or y is None or x not in dims or y not in dims:
        bad = x if x not in dims else y
        raise PmfcValueError(f"the result has no dimension {bad!r}; its sweep dimensions are {dims}")
    extra = [d for d in dims if d not in (x, y) and ds.sizes[d] > 1]
    if extra:
        raise PmfcValueError(f"dimensions {extra} have several values: pick one with select={{name: index}}")
    ds = ds.squeeze([d for d in dims if d not in (x, y)], drop=True) if len(dims) > 2 else ds
    return ds, x, y


def _write_side_reasons(ax: Any, status: np.ndarray, reason: np.ndarray, xv: np.ndarray | None = None,
                        yv: np.ndarray | None = None) -> dict[str, str]:
    """Write, on each side of the feasible region, the most common reason of the infeasible points there.

    A point's side is where it lies from the feasible points' centre (the map's centre
    when none is feasible), by the larger of its offsets. Each reason is written inside
    the axes along its edge, next to that side's infeasible points (the cells' centres
    ``xv``, ``yv`` in data units; the edge's middle without them), wrapped and if need be
    made smaller to fit 70 % of the edge, clear of the ticks and of the other reasons; a
    reason of several sides is written once, on the side with most of its points. Lay
    the figure out before: the fit is to the axes' size then. Returns side -> reason
    (every side's, also those written once for several).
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
    if xv is not None and yv is not None and len(xv) == status.shape[1] and len(yv) == status.shape[0]:
        data = np.column_stack([np.asarray(xv, dtype=float)[ix], np.asarray(yv, dtype=float)[iy]])
        frac = ax.transAxes.inverted().transform(ax.transData.transform(data)) if len(data) else data
    else:
        frac = np.column_stack([(ix + 0.5) / max(status.shape[1], 1), (iy + 0.5) / max(status.shape[0], 1)])
    written: dict[str, str] = {}
    where: dict[str, tuple[str, float, int]] = {}  # reason: (side, centre along the edge, points)
    for sname in ("left", "right", "bottom", "top"):
        on = (side == sname) & (reason[iy, ix] != "")
        rs = [str(r) for r in reason[iy, ix][on]]
        if not rs:
            continue
        common = max(set(rs), key=rs.count)
        written[sname] = common
        mine = on & (reason[iy, ix] == common)
        centre = float(np.mean(frac[mine, 1 if sname in ("left", "right") else 0]))
        if common not in where or int(mine.sum()) > where[common][2]:
            where[common] = (sname, centre, int(mine.sum()))
    placed: list[Any] = []
    for common, (sname, centre, _) in where.items():
        placed.append(_fit_text(ax, sname, common, centre, placed))
    return written


#: Where a side's reason goes: the edge's position in axes fractions, rotation, alignment.
_SIDES = {"left": (0.02, 90, "left", "center"), "right": (0.98, 90, "right", "center"),
          "bottom": (0.02, 0, "center", "bottom"), "top": (0.98, 0, "center", "top")}


def _fit_text(ax: Any, sname: str, text: str, centre: float = 0.5, avoid: Sequence[Any] = (),
              share: float = 0.7) -> Any:
    """``text`` along the ``sname`` edge inside ``ax``, about ``centre`` [axes fraction] along it.

    Wrapped into balanced lines, then smaller, until it fits ``share`` of the edge (and a
    quarter of the axes across); moved along the edge, where it can, off the texts in
    ``avoid``; kept 2 % inside the axes.
    """
    import textwrap

    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    edge, rot, ha, va = _SIDES[sname]
    along_px = box.height if rot else box.width
    along = along_px * share  # [px]
    across = (box.width if rot else box.height) * 0.25
    style = {"transform": ax.transAxes, "rotation": rot, "ha": "center" if rot == 0 else ha,
             "va": va if rot == 0 else "center", "zorder": 5, "clip_on": False,
             "bbox": {"boxstyle": "round,pad=0.25", "fc": "white", "alpha": 0.75, "lw": 0}}
    artist: Any = None

    def draw(wrapped: str, size: float, at: float) -> Any:
        nonlocal artist
        if artist is not None:
            artist.remove()
        xy = (edge, at) if rot else (at, edge)
        artist = ax.text(*xy, wrapped, fontsize=size, **style)
        artist.set_in_layout(False)
        return artist.get_window_extent(renderer)

    wrapped, size = text, 7.0
    for size in (7.0, 6.5, 6.0, 5.5, 5.0):
        chars = max(int(along / (0.55 * size * fig.dpi / 72.0)), 8)
        while True:
            wrapped = textwrap.fill(text, chars, break_on_hyphens=False)
            lines = wrapped.count("\n") + 1
            even = textwrap.fill(text, max(-(-len(text) // lines) + 2, 8), break_on_hyphens=False)
            if even.count("\n") + 1 == lines:  # lines of about the same length
                wrapped = even
            ext = draw(wrapped, size, 0.5)
            length, depth = (ext.height, ext.width) if rot else (ext.width, ext.height)
            if length <= along or chars <= 8:
                break
            chars = max(int(chars * 0.9), 8)
        if length <= along and depth <= across:
            break
    half = 0.5 * length / along_px + 0.02  # [axes fraction], with the 2 % margin
    lo, hi = min(half, 0.5), max(1.0 - half, 0.5)
    tries = [float(np.clip(centre, lo, hi))] + [c for c in (0.5, lo, hi) if abs(c - centre) > 1e-3]
    boxes = [a.get_window_extent(renderer) for a in avoid]
    for at in tries:
        ext = draw(wrapped, size, at)
        if not any(ext.overlaps(b) for b in boxes):
            break
    else:
        draw(wrapped, size, tries[0])
    return artist


def _axes_grid(plt: Any, axes: Any, n: int, width: float = 7.5, height: float = 2.1) -> list[Any]:
    """``n`` stacked axes sharing the time axis, or the ``axes`` given (checked for length)."""
    if axes is None:
        _, grid = plt.subplots(n, 1, figsize=(width, height * n + 0.6), sharex=True, squeeze=False)
        return list(grid[:, 0])
    axes = list(np.ravel(np.asarray(axes, dtype=object)))
    if len(axes) < n:
        raise PmfcValueError(f"this plot needs {n} axes, got {len(axes)}")
    return axes[:n]


def _mark_modes(axes: Sequence[Any], switch_times: Sequence[float], modes: Sequence[str]) -> None:
    """A vertical line at every mode switch, labelled with the mode that starts there (top axes)."""
    for k, (ts, mode) in enumerate(zip(switch_times, modes, strict=True)):
        for ax in axes:
            if k > 0:
                ax.axvline(ts, color="0.35", ls="--", lw=0.9)
        axes[0].text(ts, 1.02, f" {mode}", transform=axes[0].get_xaxis_transform(), ha="left", va="bottom",
                     fontsize=8, color="0.2")


def joint_tracking(result: Any, *, axes: Any = None, title: str | None = None) -> Any:
    """Tracking, error and torque per joint (Ali & Tokhi's Figs. 10-19 in one figure).

    A grid of three rows (angle [deg], simulated solid against desired dashed; error
    ``q_d - q`` [deg]; motor torque [N·m], the controller's own output dotted) and one
    column per joint.

    Parameters
    ----------
    result : JointSimulationResult or AliTokhiResult
        A :func:`pmfc.simulation.simulate_joints` run or a :func:`pmfc.experiments.alitokhi` result.
    axes : array of matplotlib Axes, shape (3, J), optional
        Where to draw; a new figure by default.
    title : str, optional
        Figure title; for an AliTokhiResult the controller's name by default.

    Returns
    -------
    ndarray of matplotlib Axes, shape (3, J)
    """
    plt = _pyplot()
    from .experiments import AliTokhiResult
    from .simulation import JointSimulationResult

    name = None
    if isinstance(result, AliTokhiResult):
        name, result = result.controller, result.simulation
    if not isinstance(result, JointSimulationResult):
        raise PmfcTypeError(f"result must be a JointSimulationResult or an AliTokhiResult, got {type(result).__name__}")
    J = len(result.coordinates)
    if axes is None:
        fig, grid = plt.subplots(3, J, figsize=(2.9 * J + 0.6, 6.6), sharex=True, squeeze=False)
    else:
        grid = np.asarray(axes, dtype=object)
        if grid.shape != (3, J):
            raise PmfcValueError(f"axes must be a (3, {J}) grid, got shape {grid.shape}")
        fig = grid[0, 0].figure
    t = np.asarray(result.t)
    for j, c in enumerate(result.coordinates):
        a0, a1, a2 = grid[:, j]
        a0.plot(t, np.degrees(result.q[:, j]), color="C0", label="actual")
        a0.plot(t, np.degrees(result.q_desired[:, j]), color="C1", ls="--", lw=1.0, label="desired")
        a1.plot(t, np.degrees(result.error[:, j]), color="C3")
        a2.plot(t, result.torque[:, j], color="C2", label="motor")
        a2.plot(t, result.controller_torque[:, j], color="C4", ls=":", lw=1.2, label="controller")
        a0.set_title(f"J{j + 1} {c}", fontsize=9)
        a2.set_xlabel("time [s]")
    grid[0, 0].set_ylabel("angle [deg]")
    grid[1, 0].set_ylabel("error [deg]")
    grid[2, 0].set_ylabel("torque [N·m]")
    grid[0, 0].legend(frameon=False, fontsize=8)
    grid[2, 0].legend(frameon=False, fontsize=8)
    if title is None and name is not None:
        title = {"pid": "PID (Table III)", "fuzzy": "fuzzy PD (Table II)"}.get(name, name)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return grid


def simulation(result: Any, *, axes: Any = None) -> Any:
    """A simulated exercise over time (the views of Ödemiş & Baysal 2018, Figs. 9–12).

    Panels, top to bottom: the joint angles [deg], simulated (solid) against the exercise
    (dashed); the tracking errors ``q_d - q`` [deg]; the motor torques [N·m] (samples
    clipped to the motors' torque limits marked ``x``);
    and, when the result carries muscle forces (any non-zero), the arm's muscle forces
    [N]. Every mode switch is a vertical line labelled with the mode that starts there.
    With a spring-damper coupling (the orthosis' angles differ from the arm's) the
    orthosis' angles and errors are drawn dotted beside the arm's.

    Parameters
    ----------
    result : SimulationResult or ExperimentResult
        A :func:`pmfc.simulation.simulate` result (or ``Check.simulation``), or a
        :func:`pmfc.experiments.odemis2018` result (its ``simulation``).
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
    from .experiments import ExperimentResult

    if isinstance(result, ExperimentResult):
        result = result.simulation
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
        q_o = getattr(result, "q_orthosis", None)
        if q_o is not None and not np.array_equal(np.asarray(q_o)[:, j], result.q[:, col]):
            axs[0].plot(t, np.degrees(q_o[:, j]), color=colour, ls=":", lw=1.2, label=f"{c} orthosis")
            axs[1].plot(t, np.degrees(result.orthosis_error[:, j]), color=colour, ls=":", lw=1.2,
                        label=f"{c} orthosis")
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
        bounds = getattr(check, "torque_bounds", None)
        lo, hi = ((-float(check.torque_limits[j]), float(check.torque_limits[j])) if bounds is None
                  else (float(bounds[j, 0]), float(bounds[j, 1])))
        label = f"{c} limit ±{hi:g} N·m" if lo == -hi else f"{c} bounds [{lo:g}, {hi:g}] N·m"
        for k, b in enumerate(x for x in (hi, lo) if np.isfinite(x)):
            axs[1].axhline(b, color=colour, ls=":", lw=1.0, label=label if k == 0 else None)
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
