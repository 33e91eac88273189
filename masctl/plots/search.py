"""The figure of `masctl search`: hypervolume against runs spent (one curve per search or
sweep) and, when given, the searched points and their front in the objective plane."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np

from masctl.plots.canvas import save, subplots
from masctl.plots.front import _y_label


def plot_search(
    path: str | Path,
    curves: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    *,
    points: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    front: np.ndarray | None = None,
    base: tuple[float, float] | None = None,
    reference: tuple[float, float] | None = None,
    levels: Mapping[str, float] | None = None,
    agent=1,
    x: str = "triggers",
    y: str = "mae",
    horizon: float | None = None,
    title: str = "",
) -> Path:
    """``curves``: label -> (runs spent, hypervolume). ``points``: (x, y, generation) of every
    aggregated point, ``front`` the indices of its front, ``base`` the base design's (x, y),
    ``reference`` the hypervolume reference point; with ``points`` a second panel shows them.
    ``levels``: label -> hypervolume, drawn as dashed horizontal lines."""
    fig, axes = subplots(1, 2 if points is not None else 1, figsize=(12 if points else 6, 4.5))
    ax = axes[0] if points is not None else axes
    for label, (runs, hv) in curves.items():
        ax.plot(runs, hv, "-o", ms=3, lw=1.5, label=label)
    for i, (label, level) in enumerate((levels or {}).items()):
        ax.axhline(level, ls="--", lw=1, color=f"{0.2 + 0.3 * i:.1f}", label=label)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("runs spent (hard-trigger runs of the horizon, all seeds)")
    ax.set_ylabel("hypervolume of the front so far")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if points is not None:
        px, py, generation = points
        ax = axes[1]
        cmap = matplotlib.colormaps["viridis"]
        shown = ax.scatter(px, py, c=generation, s=6, cmap=cmap, alpha=0.5, linewidths=0)
        fig.colorbar(shown, ax=ax, label="generation")
        if front is not None and len(front):
            ax.plot(px[front], py[front], "-", color="C3", lw=1.5, label="front")
        if base is not None:
            ax.plot(*base, "k*", ms=12, label="base design (point 0)")
        if reference is not None:
            rx, ry = reference
            ax.plot(rx, ry, "kx", ms=8, label="reference point")
            ax.set_xlim(0, 1.25 * rx)
            ax.set_ylim(0, 1.25 * ry)
        who = "all agents (sum)" if agent == "all" else f"agent {agent}"
        over = f" over T = {horizon:g} s" if horizon else ""
        ax.set_xlabel(f"control updates of {who}{over} (count)")
        ax.set_ylabel(_y_label(y, agent))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=120)
