"""The figure of `masctl tune`: the relaxed path of each lambda, the hard results, the start point
and, when given, a sweep's front, in the updates / MAE plane."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np

from masctl.pareto import pareto_front
from masctl.plots.canvas import save, subplots


def plot_tuning(
    path: str | Path,
    paths: Mapping[float, tuple[Sequence[float], Sequence[float]]],
    results: Mapping[float, tuple[float, float]],
    start: tuple[float, float],
    *,
    front: tuple[Sequence[float], Sequence[float]] | None = None,
    agents: str = "1",
    title: str = "",
) -> Path:
    """``paths``: lambda -> (updates, MAE) of the relaxed iterates; ``results``: lambda ->
    (updates, MAE) of the hard re-simulation; ``start``: the hard start point; ``front``:
    (updates, MAE) of a sweep's front points."""
    fig, ax = subplots(figsize=(7, 5))
    if front is not None and len(front[0]):
        xs, ys = (np.asarray(a, np.float64) for a in front)
        ax.scatter(xs, ys, s=8, color="0.7", label="sweep points (front.csv)")
        nd = pareto_front(xs, ys)
        ax.step(xs[nd], ys[nd], where="post", color="0.4", label="sweep front")
    colors = matplotlib.colormaps["viridis"](np.linspace(0, 0.9, max(len(paths), 1)))
    for i, lam in enumerate(paths):
        ax.plot(*paths[lam], "-", lw=1, color=colors[i], alpha=0.6)
        if lam in results:
            ax.plot(*results[lam], "o", color=colors[i], label=f"tuned, lambda={lam:g} (hard)")
    ax.plot(*start, "k*", ms=12, label="start (hard)")
    if len(results) > 1:
        rx, ry = (np.asarray(v, np.float64) for v in zip(*results.values()))
        ok = np.isfinite(rx) & np.isfinite(ry)
        nd = pareto_front(rx[ok], ry[ok])
        ax.step(
            rx[ok][nd], ry[ok][nd], where="post", color="C3", lw=1.5, label="lambda-traced front"
        )
    ax.set_xlabel(f"updates (agent {agents}, mean over seeds)")
    ax.set_ylabel(f"MAE (agent {agents})")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path, dpi=120)
