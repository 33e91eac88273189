"""The figure of `masctl search`: hypervolume against runs spent (one curve per search or
sweep) and, when given, the searched points and their front in the objective plane."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.ticker import MaxNLocator

from masctl.analysis.plots.canvas import corner_note, save, subplots
from masctl.analysis.plots.front import _x_label, _y_label


def fitted(values: Sequence[float], margin: float = 0.08) -> tuple[float, float]:
    """Axis limits around the finite ``values`` (the front, the base design, the bulk of the
    points) with ``margin`` of their span on each side, not from 0: a front whose MAE spans a
    few percent fills the panel instead of lying flat on a 0-based axis."""
    finite = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if not finite.size:
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    pad = margin * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-12)
    return lo - pad, hi + pad


def _bulk(values: np.ndarray, quantile: float = 90.0) -> list[float]:
    """The lowest and the ``quantile``-th percentile of the finite ``values``: the bulk of the
    searched points stays in view, a few far ones (a diverging corner) do not flatten it."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return [float(finite.min()), float(np.percentile(finite, quantile))] if finite.size else []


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
) -> Any:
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
    spent = [r for runs, _ in curves.values() for r in runs if r > 0]
    if spent and max(spent) >= 16 * min(spent):  # a wide range: powers of two
        ax.set_xscale("log", base=2)
    else:  # a few generations: plain whole numbers, more than two ticks
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins=6))
    ax.set_xlabel("runs spent (hard-trigger runs of the horizon, all seeds)")
    ax.set_ylabel("hypervolume of the front so far")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=8)
    if points is not None:
        px, py, generation = points
        ax = axes[1]
        generation = np.asarray(generation, dtype=np.int64)
        first, last = int(generation.min()), int(generation.max())
        count = last - first + 1  # one colour per generation, whole-number ticks
        cmap = matplotlib.colormaps["viridis"].resampled(count)
        norm = matplotlib.colors.BoundaryNorm(np.arange(first - 0.5, last + 1.5), count)
        shown = ax.scatter(px, py, c=generation, s=6, cmap=cmap, norm=norm, alpha=0.6, linewidths=0)
        bar = fig.colorbar(shown, ax=ax, label="generation")
        bar.locator = MaxNLocator(integer=True, nbins=min(count, 10))
        bar.update_ticks()
        if front is not None and len(front):
            ax.plot(px[front], py[front], "-", color="C3", lw=1.5, label="front")
        if base is not None:
            ax.plot(*base, "k*", ms=12, label="base design (point 0)")
        if reference is not None:
            rx, ry = reference
            ax.plot(rx, ry, "kx", ms=8, label="reference point")
            shown_front = front if front is not None and len(front) else np.arange(0)
            kept = [base] if base is not None else []
            xlim = fitted([*px[shown_front], *(k[0] for k in kept), *_bulk(px)])
            ylim = fitted([*py[shown_front], *(k[1] for k in kept), *_bulk(py)])
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            if not (xlim[0] <= rx <= xlim[1] and ylim[0] <= ry <= ylim[1]):
                corner_note(ax, f"reference point ({rx:.4g}, {ry:.4g}) beyond the view")
        ax.set_xlabel(_x_label(agent, horizon))
        ax.set_ylabel(_y_label(y, agent))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=120)
