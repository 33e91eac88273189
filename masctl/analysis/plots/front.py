"""The communication-accuracy figure of `masctl pareto` (`masctl.analysis.fronts`).

Sized for a paper's column (6.4 x 4.4 in at 150 dpi, fonts of 8-9 pt). With groups (``--by``)
each group has its own colour, never the grey of the faint points, and a legend entry naming it
(``ST``, ``c1 = 8``). When the fronts of several groups sit in a band much narrower than the
whole figure (the periodic branch stretching the MAE axis), a zoom inset shows that band.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from masctl import mechanisms
from masctl.analysis.plots.canvas import save, subplots

#: Colours of other groups, in order: matplotlib's cycle without its grey (C7), which the faint
#: points use.
#: With more distinct numeric ``--color-by`` values than this, a colour scale, not a legend.
LEGEND_VALUES = 9
OTHER_COLORS = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9")

#: The title stamped into every front figure: `masctl pareto` overwrites only such files.
FRONT_TITLE = "masctl pareto front"

#: Where the label of each of the paper's settings sits relative to its marker (points); its
#: colour is its trigger's (`masctl.mechanisms`).
PAPER_OFFSETS = {"FT": (-42, -14), "RT": (12, 8), "ST": (-42, 8)}

#: Where the labels of the paper's reported values sit (points): right of their markers, which
#: lie at the far left of the figure.
PAPER_LABELS = {"FT": (10, 8), "RT": (12, -3), "ST": (8, -14)}

#: A zoom inset is drawn when the fronts of two or more groups lie in the lowest `ZOOM_BAND` of
#: the y range.
ZOOM_BAND = 0.15


def _y_label(y: str, agent) -> str:
    i = "i" if agent == "all" else str(agent)
    err = rf"$|\tau_{{{i},1}}|$" if y == "mae" else rf"$|\iota_{{{i},1}} - \kappa_{{{i}}} y_d|$"
    who = "mean over the agents" if agent == "all" else f"agent {agent}"
    name = "MAE" if y == "mae" else "true MAE"
    return f"{name} of {who}: time mean of {err}"


def _x_label(agent, horizon: float | None) -> str:
    who = "sum over the agents" if agent == "all" else f"agent {agent}"
    over = f" over T = {horizon:g} s" if horizon else ""
    return f"triggers (control updates) of {who}{over}"


def group_color(name: str, k: int) -> str:
    """The colour of the ``k``-th group ``name``: a trigger's own (its registry entry), else
    `OTHER_COLORS`."""
    return mechanisms.trigger_color(name) or OTHER_COLORS[k % len(OTHER_COLORS)]


def group_label(by: str | None, name: str, members: int) -> str:
    """``ST (16 points)`` for a trigger, ``c1 = 8 (3 points)`` for another column."""
    head = name if by in (None, "trigger") else f"{by} = {name}"
    return f"{head} ({members} point{'s' if members != 1 else ''})"


def plot_front(
    points: Any,
    front: np.ndarray,
    path: str | Path | None,
    *,
    agent=1,
    x: str = "triggers",
    y: str = "mae",
    horizon: float | None = None,
    paper: dict | None = None,
    worst_case: bool = False,
    groups: list | None = None,
    by: str | None = None,
    color_by: tuple[str, np.ndarray] | None = None,
) -> Any:
    """All points (faint), the front (line and markers), the paper's settings as simulated
    (labelled) and, if given, the paper's reported values (hollow markers).

    ``groups`` (``masctl pareto --by``): ``(name, members, front)`` per group, index arrays
    into ``points``; each group's points and front are drawn in its own colour instead of
    the single front. ``color_by``: (column, value of every point), the points coloured by it.
    Returns the saved path (`masctl.analysis.plots.canvas.save`), or the Figure with
    ``path=None``."""
    fig, ax = subplots(figsize=(6.4, 4.4), dpi=150)
    zoom = _zoom_box(points, front, groups)
    inset = ax.inset_axes((0.42, 0.40, 0.55, 0.55)) if zoom is not None else None
    for target in (ax, inset) if inset is not None else (ax,):
        _draw(target, points, front, groups, by, color_by, paper, fig if target is ax else None)
    labelled = inset if inset is not None else ax
    for mech, pid in points.labels.items():
        i = int(np.flatnonzero(points.point == pid)[0])
        color, offset = mechanisms.trigger_color(mech), PAPER_OFFSETS[mech]
        labelled.annotate(
            mech,
            (points.x[i], points.y[i]),
            xytext=offset,
            textcoords="offset points",
            fontsize=8,
            color=color,
            fontweight="bold",
            arrowprops={"arrowstyle": "-", "color": color, "lw": 0.8},
        )
    for mech, (px, py) in (paper or {}).items():
        color, offset = mechanisms.trigger_color(mech), PAPER_LABELS[mech]
        ax.annotate(
            f"{mech} (paper)",
            (px, py),
            xytext=offset,
            textcoords="offset points",
            fontsize=7,
            color=color,
            arrowprops={"arrowstyle": "-", "color": color, "lw": 0.6},
        )
    if inset is not None and zoom is not None:
        (x0, x1), (y0, y1) = zoom
        inset.set_xlim(x0, x1)
        inset.set_ylim(y0, y1)
        inset.tick_params(labelsize=6)
        inset.grid(True, alpha=0.3)
        inset.set_title("zoom", fontsize=7, pad=2)
        ax.indicate_inset_zoom(inset, edgecolor="0.4")
    ax.set_xlabel(_x_label(agent, horizon), fontsize=9)
    ax.set_ylabel(_y_label(y, agent), fontsize=9)
    ax.tick_params(labelsize=8)
    stat = "worst case" if worst_case else "mean"
    ax.set_title(f"triggers vs accuracy ({stat} over seeds)", fontsize=10)
    ax.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if handles:  # below the axes: never over a point
        ncol = 3 if len(handles) > 4 else 2
        fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=ncol, frameon=False)
        rows = -(-len(handles) // ncol)
        fig.tight_layout(rect=(0, min(0.042 * rows + 0.005, 0.4), 1, 1))
    else:
        fig.tight_layout()
    return save(fig, path, dpi=None, title=FRONT_TITLE)


def _draw(ax, points, front, groups, by, color_by, paper, fig) -> None:
    """The points, fronts and markers on one axes (the main one: ``fig`` given, legend labels;
    the inset: none)."""
    main = fig is not None

    def label(text: str) -> str | None:
        return text if main else None

    if color_by is not None:
        _color_points(ax, points, color_by, fig)
    if groups:
        for k, (name, members, group_front) in enumerate(groups):
            color = group_color(name, k)
            if color_by is None:
                ax.scatter(
                    points.x[members],
                    points.y[members],
                    s=10,
                    color=color,
                    alpha=0.3,
                    linewidths=0,
                )
            ax.plot(
                points.x[group_front],
                points.y[group_front],
                "-o",
                color=color,
                ms=3.5,
                lw=1.3,
                label=label(group_label(by, name, len(members))),
            )
    else:
        if color_by is None:
            ax.scatter(
                points.x,
                points.y,
                s=8,
                color="0.6",
                alpha=0.35,
                label=label("points"),
                linewidths=0,
            )
        ax.plot(
            points.x[front],
            points.y[front],
            "-o",
            color="k" if color_by is not None else "C0",
            ms=3.5,
            lw=1.3,
            label=label("Pareto front"),
            zorder=3,
        )
    for mech, pid in points.labels.items():
        i = int(np.flatnonzero(points.point == pid)[0])
        ax.plot(
            points.x[i],
            points.y[i],
            "s",
            color=mechanisms.trigger_color(mech),
            mec="k",
            mew=0.5,
            ms=6,
            label=label(f"{mech}, paper gains (simulated)"),
            zorder=4,
        )
    for mech, (px, py) in (paper or {}).items():
        ax.plot(
            px,
            py,
            "o",
            mfc="none",
            mec=mechanisms.trigger_color(mech),
            ms=8,
            mew=1.3,
            label=label(f"{mech}, reported in paper"),
        )


def _color_points(ax, points, color_by, fig) -> None:
    name, values = color_by
    values = np.asarray(values, dtype=object)
    try:
        numbers = values.astype(np.float64)
    except (TypeError, ValueError):
        numbers = None
    if numbers is not None and len(np.unique(numbers)) > LEGEND_VALUES:
        finite = numbers[np.isfinite(numbers)]
        positive = finite.size and finite.min() > 0 and finite.max() > 10 * finite.min()
        norm = matplotlib.colors.LogNorm() if positive else None
        shown = ax.scatter(
            points.x, points.y, c=numbers, s=12, cmap="viridis", norm=norm, linewidths=0
        )
        if fig is not None:
            fig.colorbar(shown, ax=ax, label=name, pad=0.01)
        return
    for k, value in enumerate(dict.fromkeys(values.tolist())):
        mine = values == value
        ax.scatter(
            points.x[mine],
            points.y[mine],
            s=12,
            color=OTHER_COLORS[k % len(OTHER_COLORS)],
            linewidths=0,
            label=f"{name} = {value}" if fig is not None else None,
        )


def _zoom_box(points, front, groups) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The x and y limits of the inset: the box of the group fronts (and paper settings) lying
    in the lowest `ZOOM_BAND` of the y range, with a margin; None when there is no such band
    (one group, no groups, or the band is most of the figure)."""
    if not groups or len(groups) < 2:
        return None
    y_all = points.y[np.isfinite(points.y)]
    lo, hi = float(y_all.min()), float(y_all.max())
    if not hi > lo:
        return None
    band = lo + ZOOM_BAND * (hi - lo)
    inside = [g for g in groups if len(g[2]) and np.all(points.y[g[2]] <= band)]
    if len(inside) < 2:
        return None
    idx = np.concatenate([g[2] for g in inside])
    labelled = [int(np.flatnonzero(points.point == pid)[0]) for pid in points.labels.values()]
    idx = np.concatenate([idx, np.asarray(labelled, dtype=np.int64)])
    xs, ys = points.x[idx], points.y[idx]
    (x0, x1), (y0, y1) = (xs.min(), xs.max()), (ys.min(), ys.max())
    if y1 - y0 > 0.5 * (hi - lo):
        return None
    dx = (x1 - x0) * 0.08 or max(abs(x0) * 0.05, 1.0)
    dy = (y1 - y0) * 0.12 or max(abs(y0) * 1e-3, 1e-12)
    return (float(x0 - dx), float(x1 + dx)), (float(y0 - dy), float(y1 + dy))
