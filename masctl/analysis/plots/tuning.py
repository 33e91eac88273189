"""The figure of `masctl tune`: the path of each λ (with arrows in the direction of the
iterations), the hard results, the start point and, when given, a sweep's front, in the
triggers / MAE plane."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from masctl.analysis.pareto import pareto_front
from masctl.analysis.plots.canvas import save, subplots


def plot_tuning(
    path: str | Path | None,
    paths: Mapping[float, tuple[Sequence[float], Sequence[float]]],
    results: Mapping[float, tuple[float, float]],
    start: tuple[float, float],
    *,
    front: tuple[Sequence[float], Sequence[float]] | None = None,
    agents: str = "1",
    title: str = "",
) -> Any:
    """``paths``: λ -> (triggers, MAE) of the iterates; ``results``: λ -> (triggers, MAE) of
    the hard re-simulation; ``start``: the hard start point; ``front``: (triggers, MAE) of a
    sweep's front points. Each λ has one colour and a legend entry; arrows along its path show
    the direction of the iterations. Returns the saved path, or the Figure with ``path=None``."""
    fig, ax = subplots(figsize=(6.4, 4.8), dpi=150)
    if front is not None and len(front[0]):
        xs, ys = (np.asarray(a, np.float64) for a in front)
        ax.scatter(xs, ys, s=8, color="0.7", label="sweep points (front.csv)")
        nd = pareto_front(xs, ys)
        ax.step(xs[nd], ys[nd], where="post", color="0.4", label="sweep front")
    colors = matplotlib.colormaps["viridis"](np.linspace(0, 0.9, max(len(paths), 1)))
    for i, lam in enumerate(paths):
        px, py = (np.asarray(a, np.float64) for a in paths[lam])
        ax.plot(px, py, "-", lw=1.2, color=colors[i], alpha=0.8, label=f"λ = {lam:g}: path")
        _arrows(ax, px, py, colors[i])
        if lam in results:
            ax.plot(
                *results[lam],
                "o",
                color=colors[i],
                mec="k",
                mew=0.5,
                ms=7,
                label=f"λ = {lam:g}: tuned (hard)",
            )
    ax.plot(*start, "k*", ms=12, label="start (hard)")
    if len(results) > 1:
        rx, ry = (np.asarray(v, np.float64) for v in zip(*results.values()))
        ok = np.isfinite(rx) & np.isfinite(ry)
        nd = pareto_front(rx[ok], ry[ok])
        ax.step(rx[ok][nd], ry[ok][nd], where="post", color="C3", lw=1.5, label="front over λ")
    ax.set_xlabel(f"triggers (control updates) of agent {agents}, mean over seeds", fontsize=9)
    sub = agents if agents.isdigit() else "i"
    ax.set_ylabel(f"MAE of agent {agents}: time mean of $|\\tau_{{{sub},1}}|$", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=3, frameon=False)
    rows = -(-len(handles) // 3)
    fig.tight_layout(rect=(0, min(0.04 * rows + 0.005, 0.4), 1, 1))
    return save(fig, path, dpi=None)


def _arrows(ax, x: np.ndarray, y: np.ndarray, color, count: int = 3) -> None:
    """Arrow heads at ``count`` places along a path, pointing the way it was walked."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2:
        return
    for k in np.linspace(0, len(x) - 1, count + 2)[1:-1].astype(int):
        k = min(max(int(k), 1), len(x) - 1)
        ax.annotate(
            "",
            xy=(x[k], y[k]),
            xytext=(x[k - 1], y[k - 1]),
            arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.0, "mutation_scale": 12},
        )
