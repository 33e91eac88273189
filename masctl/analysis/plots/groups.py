"""``masctl simulate --plot`` for large networks: agents grouped, one page per figure.

Beyond `GROUPED_ABOVE` agents one panel or one line per agent cannot be read, so each figure
draws the groups X1 (s_i = +1, tracks y_d) and X2 (s_i = -1, tracks -y_d) of the mode in force
at each instant: the median over the group's agents and the band between the `QUANTILES`, and
names the `WORST` agents (largest MAE, most updates) with their own thin lines or marks. A
figure's size does not grow with M. Long runs are drawn at no more than `MAX_POINTS` instants
(every k-th sample; the bands are order statistics over agents, not over time).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from masctl.analysis.plots.canvas import save, subplots
from masctl.analysis.plots.drawn import SavedFigure
from masctl.model.topology import mode_index, switching_tables

#: Up to this many agents the run figures draw every agent; beyond it,
#: `masctl.analysis.plots.groups`.
GROUPED_ABOVE = 12
#: The band of each group: these percentiles over its agents at each instant.
QUANTILES = (10.0, 90.0)
#: Agents named in each grouped figure (largest MAE, most updates).
WORST = 3
#: Instants drawn at most per curve.
MAX_POINTS = 3000
GROUPS = ((1, "X1 (tracks $y_d$)", "tab:blue"), (-1, "X2 (tracks $-y_d$)", "tab:orange"))
WORST_COLORS = ("tab:red", "tab:purple", "tab:brown")


def agent_signs(scenario, time) -> np.ndarray:
    """``(steps, M)`` s_i of the topology mode in force at each instant."""
    tables = switching_tables(scenario.topology)
    return tables.signs[mode_index(tables.starts, np.asarray(time))]


def group_band(values, members) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median and `QUANTILES` over the agents where ``members`` (both ``(steps, M)``) at each
    instant; NaN where the group is empty or every member's value is non-finite."""
    masked = np.where(members & np.isfinite(values), values, np.nan)
    out = np.full((3, masked.shape[0]), np.nan)
    rows = ~np.all(np.isnan(masked), axis=1)
    if rows.any():
        out[:, rows] = np.nanpercentile(masked[rows], (50.0, *QUANTILES), axis=1)
    return out[0], out[1], out[2]


def worst_agents(scores, count: int = WORST) -> list[int]:
    """The 0-based agents of the ``count`` largest finite ``scores`` (ties: lower index)."""
    scores = np.asarray(scores, dtype=float)
    order = np.lexsort((np.arange(scores.size), -np.nan_to_num(scores, nan=-np.inf)))
    return [int(i) for i in order[:count] if np.isfinite(scores[i])]


def _stride(n: int) -> slice:
    return slice(None, None, max(1, -(-n // MAX_POINTS)))


def _draw_bands(ax, time, values, signs, what: str, step: bool = False) -> None:
    """Each group's median (a line) and band (filled) of ``values`` ``(steps, M)``."""
    for sign, name, color in GROUPS:
        median, lo, hi = group_band(values, signs == sign)
        if np.all(np.isnan(median)):
            continue
        where = "post" if step else None
        ax.fill_between(time, lo, hi, color=color, alpha=0.25, linewidth=0, step=where)
        kind = "steps-post" if step else "default"
        ax.plot(time, median, color=color, linewidth=1.6, drawstyle=kind, label=f"{name}: {what}")


def _band_label() -> str:
    lo, hi = QUANTILES
    return f"median, band {lo:g}-{hi:g} %"


def _finish(fig, path, scenario, t_end, title: str, extra: Sequence = ()) -> SavedFigure:
    from masctl.analysis.plots.signals import _legend_outside, _title_layout

    rows = -(-(len(extra) + 3) // 4)
    _legend_outside(fig, scenario, t_end, extra=extra)
    _title_layout(fig, title, legend_rows=rows)
    return save(fig, path)


def plot_outputs_grouped(time, y, y_d, scenario, path, worst: Sequence[int], title: str):
    """outputs.png: ±y_d, each group's outputs as median and band, the ``worst`` agents."""
    from masctl.analysis.plots.signals import _robust_ylim, mark_events

    k = _stride(len(time))
    time, y, y_d = np.asarray(time)[k], np.asarray(y)[k], np.asarray(y_d)[k]
    signs = agent_signs(scenario, time)
    fig, ax = subplots(figsize=(12, 6.2))
    ax.plot(time, y_d, color="black", linewidth=1.4, label="leader $y_d$")
    ax.plot(time, -y_d, color="black", linewidth=1.4, linestyle="--", label="$-y_d$")
    _draw_bands(ax, time, y, signs, f"output {_band_label()}")
    for c, i in enumerate(worst):
        ax.plot(time, y[:, i], color=WORST_COLORS[c], linewidth=0.9, label=f"follower {i + 1}")
    mark_events(ax, scenario, time[-1], labels=False)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("output $y_i$ [-]")
    ax.set_xlim(time[0], time[-1])
    _robust_ylim(ax, [y], time, pad=0.08)
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    return _finish(fig, path, scenario, time[-1], title, handles)


def plot_errors_grouped(time, tau1, mae, scenario, path, worst: Sequence[int], title: str):
    """tracking_errors.png: τ_{i,1} per group (median and band) with the ``worst`` agents, and
    each agent's MAE against its layer in the first mode (the cost of depth)."""
    from masctl.analysis.plots.signals import _note_clip, _robust_ylim, mark_events

    k = _stride(len(time))
    time, tau1 = np.asarray(time)[k], np.asarray(tau1)[k]
    signs = agent_signs(scenario, time)
    fig, (ax, depth) = subplots(
        2, 1, figsize=(12, 8.4), gridspec_kw={"height_ratios": [1.6, 1]}, squeeze=True
    )
    _draw_bands(ax, time, tau1, signs, f"$\\tau_{{i,1}}$ {_band_label()}")
    for c, i in enumerate(worst):
        ax.plot(
            time,
            tau1[:, i],
            color=WORST_COLORS[c],
            linewidth=0.9,
            label=f"follower {i + 1} (MAE {mae[i]:.3g})",
        )
    ax.axhline(0.0, color="black", linewidth=0.6)
    mark_events(ax, scenario, time[-1], labels=False)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tracking error $\\tau_{i,1}$ [-]")
    ax.set_xlim(time[0], time[-1])
    _note_clip(ax, _robust_ylim(ax, [tau1], time))
    ax.grid(alpha=0.3)
    tree = scenario.topology[0].hierarchy()
    layers, first = tree.layers, tree.signs
    for sign, name, color in GROUPS:
        chosen = first == sign
        depth.scatter(layers[chosen], np.asarray(mae)[chosen], s=14, color=color, label=name)
    for c, i in enumerate(worst):
        depth.annotate(
            f"{i + 1}",
            (layers[i], mae[i]),
            xytext=(4, 3),
            textcoords="offset points",
            fontsize=8,
            color=WORST_COLORS[c],
        )
    depth.set_xlabel("layer of the agent in mode 1 (hops from the leader)")
    depth.set_ylabel("MAE of the agent [-]")
    depth.grid(alpha=0.3)
    depth.legend(fontsize=8, loc="upper left")
    handles, _ = ax.get_legend_handles_labels()
    return _finish(fig, path, scenario, time[-1], title, handles)


def plot_control_grouped(time, w, v, scenario, path, title: str):
    """control.png: one panel per group, the median and band of w_i and the median of v_i."""
    from masctl.analysis.plots.signals import _note_clip, _robust_ylim, mark_events

    k = _stride(len(time))
    time, w, v = np.asarray(time)[k], np.asarray(w)[k], np.asarray(v)[k]
    signs = agent_signs(scenario, time)
    fig, axes = subplots(2, 1, figsize=(12, 7.6), sharex=True, squeeze=True)
    for ax, (sign, name, color) in zip(axes, GROUPS):
        members = signs == sign
        median, lo, hi = group_band(w, members)
        ax.fill_between(time, lo, hi, color=color, alpha=0.25, linewidth=0)
        ax.plot(time, median, color=color, linewidth=1.2, label=f"$w_i$ {_band_label()}")
        held, _, _ = group_band(v, members)
        ax.step(time, held, where="post", color="0.3", linewidth=1.2, label="$v_i$ median (held)")
        mark_events(ax, scenario, time[-1], labels=False)
        ax.set_ylabel(f"{name.split(' ')[0]} control [-]")
        ax.set_title(name, fontsize=9)
        _note_clip(ax, _robust_ylim(ax, [lo, hi, held], time))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=2)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(time[0], time[-1])
    return _finish(fig, path, scenario, time[-1], title)


def plot_inter_event_grouped(triggered, triggers, scenario, path, every: int, title: str):
    """inter_event.png: the updates of every agent (bars coloured by group, the most updating
    named) and, per group, the median and band of the inter-event gaps in time bins."""
    from masctl.analysis.plots.signals import inter_event_times, mark_events

    triggered = np.asarray(triggered)
    M = triggered.shape[1]
    signs = scenario.topology[0].hierarchy().signs
    fig, (bars, gaps_ax) = subplots(2, 1, figsize=(12, 7.6), squeeze=True)
    counts = np.asarray(triggers, dtype=float)
    recorded = ~np.isfinite(counts)  # a diverged run's metrics are NaN: count the recording
    for agent in np.flatnonzero(recorded):
        counts[agent] = inter_event_times(triggered[:, agent], scenario.dt, every)[0].size + 1
    colors = [GROUPS[0][2] if s > 0 else GROUPS[1][2] for s in signs]
    bars.bar(np.arange(1, M + 1), np.nan_to_num(counts), color=colors, width=0.8)
    top = worst_agents(counts)
    for i in top:
        bars.annotate(
            f"{i + 1}", (i + 1, counts[i]), xytext=(0, 2), textcoords="offset points",
            ha="center", fontsize=8,
        )  # fmt: skip
    source = "; counted in the recording (the run diverged)" if recorded.any() else ""
    bars.set_xlabel(f"agent (colour: group in mode 1){source}")
    bars.set_ylabel("updates [-]")
    bars.set_xlim(0.3, M + 0.7)
    if np.isfinite(counts).any() and np.nanmax(counts) > 0:
        bars.set_ylim(0.0, 1.1 * float(np.nanmax(counts)))  # room for the names on top
    bars.grid(alpha=0.3, axis="y")
    named = ", ".join(f"{i + 1} ({counts[i]:.0f})" for i in top)
    bars.set_title(
        f"updates per agent; most: {named}" if named else "updates per agent", fontsize=9
    )
    edges = np.linspace(0.0, scenario.horizon, 61)
    centers = 0.5 * (edges[1:] + edges[:-1])
    for sign, name, color in GROUPS:
        chosen = [i for i in range(M) if signs[i] == sign]
        instants, gaps = _pooled_gaps(triggered[:, chosen], scenario.dt, every, inter_event_times)
        if not gaps.size:
            continue
        which = np.clip(np.searchsorted(edges, instants, side="right") - 1, 0, len(centers) - 1)
        stats = np.full((3, len(centers)), np.nan)
        for b in np.unique(which):
            stats[:, b] = np.percentile(gaps[which == b], (50.0, *QUANTILES))
        gaps_ax.fill_between(centers, stats[1], stats[2], color=color, alpha=0.25, linewidth=0)
        gaps_ax.plot(centers, stats[0], "o-", ms=2.5, color=color, lw=1.2, label=f"{name}: gap")
    mark_events(gaps_ax, scenario, scenario.horizon, labels=False)
    gaps_ax.set_xlim(0.0, scenario.horizon)
    gaps_ax.set_ylim(bottom=0.0)
    gaps_ax.set_xlabel("update instant t [s]")
    gaps_ax.set_ylabel("inter-event time [s]")
    gaps_ax.set_title(f"inter-event times per group: {_band_label()} per time bin", fontsize=9)
    gaps_ax.grid(alpha=0.3)
    handles, _ = gaps_ax.get_legend_handles_labels()
    return _finish(fig, path, scenario, scenario.horizon, title, handles)


def _pooled_gaps(triggered, dt, every, inter_event_times) -> tuple[np.ndarray, np.ndarray]:
    pairs = [inter_event_times(triggered[:, c], dt, every) for c in range(triggered.shape[1])]
    if not pairs:
        return np.zeros(0), np.zeros(0)
    return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])


def grouped_run_figures(result, out: Path, tag: str, every: int) -> list[Path]:
    """The four figures of `masctl.analysis.plots.signals.run_figures`, grouped (see the module)."""
    scn, tr, time = result.scenario, result.trajectory, np.asarray(result.time)
    mae = np.asarray(result.metrics.get("mae", np.full(scn.n_agents, np.nan)), dtype=float)
    if not np.isfinite(mae).any():  # a diverged run: rank by the recorded error instead
        mae = np.nanmean(np.abs(np.asarray(tr["tau1"], dtype=float)), axis=0)
    worst = worst_agents(mae)
    triggers = np.asarray(result.metrics.get("triggers", np.full(scn.n_agents, np.nan)))
    groups = "agents grouped by X1 / X2"
    return [
        plot_outputs_grouped(
            time, tr["y"], tr["y_d"][:, 0], scn, out / "outputs.png", worst,
            f"Outputs against $\\pm y_d$, {groups}; largest MAE named ({tag})",
        ),
        plot_errors_grouped(
            time, tr["tau1"], mae, scn, out / "tracking_errors.png", worst,
            f"Tracking errors $\\tau_{{i,1}}$, {groups}; largest MAE named ({tag})",
        ),
        plot_control_grouped(
            time, tr["w"], tr["v"], scn, out / "control.png",
            f"Control law w and event-held input v, {groups} ({tag})",
        ),
        plot_inter_event_grouped(
            tr["triggered"], triggers, scn, out / "inter_event.png", every,
            f"Control updates, {groups} ({tag})",
        ),
    ]  # fmt: skip
