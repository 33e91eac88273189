"""The communication-accuracy figure of `masctl pareto` (`masctl.fronts`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from masctl.plots.canvas import save, subplots

#: Colours of the groups of ``masctl pareto --by trigger`` (the paper's settings keep theirs).
GROUP_COLORS = {
    "FT": "C1",
    "RT": "C2",
    "ST": "C3",
    "periodic": "C0",
    "dynamic": "C4",
    "continuous": "C5",
}

#: The title stamped into every front figure: `masctl pareto` overwrites only such files.
FRONT_TITLE = "masctl pareto front"


def _y_label(y: str, agent) -> str:
    i = "i" if agent == "all" else str(agent)
    err = rf"$|\tau_{{{i},1}}|$" if y == "mae" else rf"$|\iota_{{{i},1}} - \kappa_{{{i}}} y_d|$"
    who = "mean over agents" if agent == "all" else f"agent {agent}"
    name = "MAE" if y == "mae" else "true MAE"
    return f"{name} = time mean of {err}, {who} (units of y)"


def plot_front(
    points: Any,
    front: np.ndarray,
    path: str | Path,
    *,
    agent=1,
    x: str = "triggers",
    y: str = "mae",
    horizon: float | None = None,
    paper: dict | None = None,
    worst_case: bool = False,
    groups: list | None = None,
) -> Path:
    """All points (faint), the front (line and markers), the paper's settings as simulated
    (labelled) and, if given, the paper's reported values (hollow markers); PNG.

    ``groups`` (``masctl pareto --by``): ``(name, members, front)`` per group, index arrays
    into ``points``; each group's points and front are drawn in its own colour instead of
    the single front."""
    who = "all agents (sum)" if agent == "all" else f"agent {agent}"
    over = f" over T = {horizon:g} s" if horizon else ""
    fig, ax = subplots(figsize=(9, 5), dpi=120)
    if groups:
        for k, (name, members, group_front) in enumerate(groups):
            color = GROUP_COLORS.get(name, f"C{(k + 6) % 10}")
            ax.scatter(
                points.x[members], points.y[members], s=10, color=color, alpha=0.3, linewidths=0
            )
            ax.plot(
                points.x[group_front],
                points.y[group_front],
                "-o",
                color=color,
                ms=4,
                lw=1.5,
                label=f"{name} ({len(members)} point{'s' if len(members) > 1 else ''}): front",
            )
    else:
        ax.scatter(
            points.x, points.y, s=8, color="0.6", alpha=0.35, label="sweep points", linewidths=0
        )
        ax.plot(
            points.x[front], points.y[front], "-o", color="C0", ms=4, lw=1.5, label="Pareto front"
        )
    colors = {"FT": "C1", "RT": "C2", "ST": "C3"}
    # FT, RT and ST often sit close together: one label direction each, so labels never stack.
    offsets = {"FT": (-30, 8), "RT": (8, 8), "ST": (8, -14)}
    for mech, pid in points.labels.items():
        i = int(np.flatnonzero(points.point == pid)[0])
        ax.plot(
            points.x[i],
            points.y[i],
            "s",
            color=colors[mech],
            ms=8,
            label=f"{mech}, paper gains (simulated)",
        )
        ax.annotate(
            mech, (points.x[i], points.y[i]), xytext=offsets[mech], textcoords="offset points"
        )
    for mech, (px, py) in (paper or {}).items():
        ax.plot(
            px,
            py,
            "o",
            mfc="none",
            mec=colors[mech],
            ms=10,
            mew=1.5,
            label=f"{mech}, reported in paper",
        )
        ax.annotate(
            f"{mech} (paper)",
            (px, py),
            xytext=offsets[mech],
            textcoords="offset points",
            fontsize=8,
        )
    ax.set_xlabel(f"control updates of {who}{over} (count)")
    ax.set_ylabel(_y_label(y, agent))
    stat = "worst case" if worst_case else "mean"
    ax.set_title(f"communication vs accuracy ({stat} over seeds)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return save(fig, path, dpi=None, title=FRONT_TITLE)
