"""Figures of studies across structures (docs/studies.md): a metric per value of a swept column
(the faulty agent, the network, the onset), and fronts with their spread over networks.

`plot_per_value` draws two panels over the values of one column: the tracking error (every
agent's MAE averaged, and the worst agent's) and the control updates (summed over the agents),
each the mean over seeds with the seeds' range as whiskers. `plot_spread` draws, per group
(e.g. per trigger), every network's front faintly and the front of the mean over networks
(`masctl pareto --across network`) boldly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from masctl.analysis.pareto import pareto_front
from masctl.analysis.plots.canvas import save, subplots


def _agents(table: Mapping[str, np.ndarray], prefix: str) -> np.ndarray:
    """``(runs, M)``: the columns ``prefix_1 .. prefix_M``."""
    names = sorted(
        (k for k in table if k.startswith(prefix + "_") and k[len(prefix) + 1 :].isdigit()),
        key=lambda k: int(k[len(prefix) + 1 :]),
    )
    return np.stack([np.asarray(table[k], np.float64) for k in names], axis=1)


def _label(value) -> str:
    """A column value as a tick label: whole numbers without their ``.0`` (agent 3, network
    12)."""
    if isinstance(value, float | np.floating) and float(value).is_integer():
        return str(int(value))
    return str(value)


def per_value(table: Mapping[str, np.ndarray], column: str) -> dict[str, np.ndarray]:
    """Per value of ``column`` (in order of first appearance): ``mae`` (the agents' MAE
    averaged), ``worst`` (the largest agent MAE) and ``updates`` (summed over the agents), each
    ``mean``, ``low`` and ``high`` over the runs of that value that did not diverge."""
    keys = np.asarray([_label(v) for v in table[column]])
    values = list(dict.fromkeys(keys.tolist()))
    ok = np.asarray(table["diverged"], np.float64) == 0
    mae, updates = _agents(table, "mae"), _agents(table, "triggers")
    series = {"mae": mae.mean(axis=1), "worst": mae.max(axis=1), "updates": updates.sum(axis=1)}
    out: dict[str, np.ndarray] = {"value": np.asarray(values, dtype=object)}
    for name, run_values in series.items():
        stats = np.full((3, len(values)), np.nan)
        for j, value in enumerate(values):
            mine = run_values[(keys == value) & ok]
            if mine.size:
                stats[:, j] = mine.mean(), mine.min(), mine.max()
        out[f"{name}_mean"], out[f"{name}_low"], out[f"{name}_high"] = stats
    return out


def plot_per_value(
    table: Mapping[str, np.ndarray], column: str, path: Path | str, title: str, label: str
):
    """Two panels over the values of ``column`` (x labelled ``label``): the MAE (mean over the
    agents, and the worst agent) and the updates (summed over the agents), mean over seeds with
    the seeds' range as whiskers. Returns the saved figure."""
    stats = per_value(table, column)
    x = np.arange(len(stats["value"]))
    fig, (top, bottom) = subplots(2, 1, figsize=(7.0, 5.2), dpi=150, sharex=True)
    for name, color, marker, text in (
        ("mae", "C0", "o", "MAE, mean over the agents"),
        ("worst", "C3", "s", "MAE of the worst agent"),
    ):
        mean, ok = stats[f"{name}_mean"], np.isfinite(stats[f"{name}_mean"])
        err = [(mean - stats[f"{name}_low"])[ok], (stats[f"{name}_high"] - mean)[ok]]
        top.errorbar(
            x[ok],
            mean[ok],
            yerr=err,
            color=color,
            marker=marker,
            ms=4,
            lw=1.2,
            capsize=2,
            label=text,
        )
    top.set_ylabel("tracking error (MAE)")
    top.grid(alpha=0.3)
    top.legend(fontsize=8, loc="best")
    mean, ok = stats["updates_mean"], np.isfinite(stats["updates_mean"])
    err = [(mean - stats["updates_low"])[ok], (stats["updates_high"] - mean)[ok]]
    bottom.bar(x[ok], mean[ok], yerr=err, color="C2", alpha=0.8, capsize=2)
    bottom.set_ylabel("control updates (all agents)")
    lo, hi = np.nanmin(stats["updates_low"]), np.nanmax(stats["updates_high"])
    pad = max((hi - lo) * 0.5, 1.0)
    bottom.set_ylim(max(0.0, lo - pad), hi + pad)
    bottom.grid(alpha=0.3, axis="y")
    bottom.set_xticks(x, [str(v) for v in stats["value"]], fontsize=8)
    bottom.set_xlabel(label)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(
        fig,
        path,
        data={
            "x": [str(v) for v in stats["value"]],
            **{k: v for k, v in stats.items() if k != "value"},
        },
    )


def plot_spread(
    networks: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    means: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    path: Path | str,
    title: str,
    xlabel: str = "control updates of agent 1",
    ylabel: str = "MAE of agent 1",
):
    """Per group (e.g. a trigger): every network's front, faint (``networks``: ``(label,
    network, x, y)``, one entry per network and gain point), and each gain point's mean over
    the networks with the networks' range of y as a whisker, the front of the means bold
    (``means``: ``(label, x, y, y_low, y_high)``), in the group's colour. Returns the saved
    figure."""
    fig, ax = subplots(figsize=(6.4, 4.4), dpi=150)
    data: dict = {}
    for k, (label, network, x, y) in enumerate(networks):
        for net in np.unique(network):
            mine = network == net
            front = pareto_front(x[mine], y[mine])
            ax.plot(x[mine][front], y[mine][front], color=f"C{k}", alpha=0.15, lw=0.7)
        ax.plot([], [], color=f"C{k}", alpha=0.4, lw=0.7, label=f"{label}: each network's front")
        data[f"{label} networks"] = len(np.unique(network))
    for k, (label, x, y, low, high) in enumerate(means):
        front = pareto_front(x, y)
        ax.errorbar(
            x,
            y,
            yerr=[y - low, high - y],
            fmt="none",
            ecolor=f"C{k}",
            alpha=0.5,
            lw=0.8,
            capsize=2,
        )
        ax.plot(
            x[front],
            y[front],
            color=f"C{k}",
            lw=2.2,
            marker="o",
            ms=4,
            label=f"{label}: mean over networks (whiskers: their range), its front",
        )
        data[f"{label} mean x"], data[f"{label} mean y"] = x, y
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return save(fig, path, data=data)
