"""Figures of recorded run signals (PNG): outputs, errors, observer, control, inter-event times.

Two layers:

* building blocks that take plain arrays (time first, as `masctl.simulate` records them) and a
  `Scenario` (for the event markers: fault onsets and topology switches), each writing one PNG
  and returning its path as a `masctl.analysis.plots.drawn.SavedFigure`, which carries the arrays
  drawn on every axes; `masctl.experiments.reproduce` composes them into the paper's Figures 1-18;
* `run_figures(result, out_dir)`, the standard figures of one `RunResult`, recorded with
  `RUN_SIGNALS` (used by ``masctl simulate --plot DIR``).

Every figure has a title, axis labels with units and a legend; the actuator-fault onset, the
sensor-fault onset and the topology switches of the scenario are drawn as vertical lines. The
start-up transient of w, v and D̂ (|w(0)| in the hundreds, docs/model.md §3) would flatten everything
else, so those axes are scaled to the signal after `STARTUP` seconds and the clipped peak is
written on the axes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from masctl.analysis.plots.canvas import AGENT_COLORS, agent_color, corner_note, save, subplots
from masctl.analysis.plots.drawn import SavedFigure
from masctl.analysis.plots.groups import GROUPED_ABOVE

#: Signals `run_figures` needs; pass as ``record=`` to `masctl.simulate`.
RUN_SIGNALS = ("y", "target", "y_d", "tau1", "w", "v", "triggered")

#: Seconds of start-up transient left out of the automatic y-range of w, v and D̂.
STARTUP = 1.0

EVENT_STYLES: dict[str, dict[str, Any]] = {
    "actuator": dict(color="tab:red", linestyle=":", linewidth=1.3),
    "sensor": dict(color="tab:purple", linestyle="-.", linewidth=1.3),
    "switch": dict(color="0.35", linestyle="--", linewidth=1.3),
}


# ---------------------------------------------------------------------------------------------
# event markers and axis helpers


def scenario_events(scenario) -> list[tuple[float, str, str]]:
    """``(time, kind, label)`` of the fault onsets and topology switches of a scenario."""
    events = []
    faults = scenario.faults
    for t in sorted({float(t) for t in faults.actuator_onset if math.isfinite(t)}):
        agents = [i + 1 for i, s in enumerate(faults.actuator_onset) if s == t]
        who = "all agents" if len(agents) == scenario.n_agents else _agent_list(agents)
        events.append((t, "actuator", f"actuator fault ({who}), t = {t:g} s"))
    for t in sorted({float(t) for t in faults.sensor_onset if math.isfinite(t)}):
        agents = [i + 1 for i, s in enumerate(faults.sensor_onset) if s == t]
        who = "all agents" if len(agents) == scenario.n_agents else _agent_list(agents)
        events.append((t, "sensor", f"sensor fault ({who}), t = {t:g} s"))
    for mode in scenario.topology[1:]:
        events.append((float(mode.start), "switch", f"topology switch, t = {mode.start:g} s"))
    return events


def _agent_list(agents: Sequence[int]) -> str:
    return ("agent " if len(agents) == 1 else "agents ") + ", ".join(map(str, agents))


def mark_events(ax, scenario, t_end: float | None = None, labels: bool = True) -> None:
    """Vertical lines at the scenario's fault onsets and topology switches (within the axis)."""
    for t, kind, label in scenario_events(scenario):
        if t_end is not None and t > t_end:
            continue
        ax.axvline(t, label=label if labels else None, zorder=1, **EVENT_STYLES[kind])


def _robust_ylim(ax, arrays, time, pad: float = 0.12, quantile: float = 0.0) -> float | None:
    """Scale the y-axis to the data after `STARTUP` (between the ``quantile`` and
    ``100 - quantile`` percentiles); returns the clipped peak |value| (or None)."""
    time = np.asarray(time)
    late = time >= min(STARTUP, time[-1] * 0.2 if time.size else 0.0)
    values = [np.asarray(a)[late] for a in arrays]
    values = [v[np.isfinite(v)] for v in values if v.size]
    values = [v for v in values if v.size]
    if not values:
        return None
    lo = min(float(np.percentile(v, quantile)) for v in values)
    hi = max(float(np.percentile(v, 100.0 - quantile)) for v in values)
    span = hi - lo or max(abs(hi), 1e-3)
    lo, hi = lo - pad * span, hi + pad * span
    ax.set_ylim(lo, hi)
    everything = np.concatenate([np.ravel(a) for a in arrays])
    everything = everything[np.isfinite(everything)]
    peak = float(np.max(np.abs(everything))) if everything.size else 0.0
    return peak if peak > max(abs(lo), abs(hi)) * 1.05 else None


def _note_clip(ax, peak: float | None) -> None:
    if peak is not None:
        corner_note(ax, f"y-range clipped (peak |value| = {peak:.3g})")


def _finish(fig, path: Path | str) -> SavedFigure:
    return save(fig, path)


#: Height (in) of the panels of a one-panel-per-agent figure together, at most: up to
#: `GROUPED_ABOVE` agents the panels shrink to fit one page instead of growing with M.
PANELS_HEIGHT = 10.0


def _grid(n: int, width: float = 12.0, height: float = 2.6, sharex: bool = True):
    height = min(height, PANELS_HEIGHT / n)
    fig, axes = subplots(n, 1, figsize=(width, 1.2 + height * n), sharex=sharex, squeeze=False)
    return fig, axes[:, 0]


def _legend_outside(fig, scenario, t_end: float, extra: Sequence = ()) -> None:
    """A figure legend below the title: ``extra`` handles, then the event markers."""
    from matplotlib.lines import Line2D

    handles = list(extra)
    for t, kind, label in scenario_events(scenario):
        if t <= t_end:
            handles.append(Line2D([], [], label=label, **EVENT_STYLES[kind]))
    if handles:
        fig.legend(
            handles=handles,
            loc="upper center",
            ncol=min(4, len(handles)),
            fontsize=8,
            bbox_to_anchor=(0.5, 0.965),
            frameon=False,
        )


def _title_layout(fig, title: str, legend_rows: int = 1) -> None:
    fig.suptitle(title, fontsize=12, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.95 - 0.025 * (legend_rows - 1)))


# ---------------------------------------------------------------------------------------------
# building blocks


#: Line style and width of follower i's output (by index): followers whose outputs coincide
#: (both tracking y_d, or both -y_d) stay distinguishable, the wider solid line beneath.
FOLLOWER_STYLES = (("-", 2.4), ((0, (5, 2)), 1.5), ("-", 2.4), ((0, (5, 2)), 1.5))


def plot_outputs(
    time, y, target, scenario, path, title: str | None = None, y_d=None, y_measured=None
) -> Path:
    """Fig. 4: every follower's output ι_{i,1} against ±y_d; with ``y_measured``, also the
    measured output of every agent whose sensor fails (what its controller tracks)."""
    time, y, target = np.asarray(time), np.asarray(y), np.asarray(target)
    fig, ax = subplots(figsize=(12, 5.8))
    if y_d is not None:
        y_d = np.asarray(y_d)
        ax.plot(time, y_d, color="black", linewidth=1.6, label="leader $y_d$")
        ax.plot(time, -y_d, color="black", linewidth=1.6, linestyle="--", label="$-y_d$")
    for i in range(y.shape[1]):  # followers on the same side of ±y_d overlap: own dashes
        style, width = FOLLOWER_STYLES[i % len(FOLLOWER_STYLES)]
        ax.plot(
            time,
            y[:, i],
            color=agent_color(i),
            linewidth=width,
            linestyle=style,
            label=f"follower {i + 1}: $y_{{{i + 1}}} = \\iota_{{{i + 1},1}}$",
        )
    arrays = [y, target]
    if y_measured is not None:
        y_measured = np.asarray(y_measured)
        for i, onset in enumerate(scenario.faults.sensor_onset):
            if math.isfinite(onset) and onset <= time[-1]:
                ax.plot(
                    time,
                    y_measured[:, i],
                    color=agent_color(i),
                    linewidth=0.9,
                    linestyle=(0, (2, 1.5)),
                    alpha=0.8,
                    label=f"follower {i + 1}: measured $y^f_{{{i + 1}}}$ (faulty sensor)",
                )
                arrays.append(y_measured[:, i])
    mark_events(ax, scenario, time[-1], labels=False)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("output [-]")
    ax.set_xlim(time[0], time[-1])
    _robust_ylim(ax, arrays, time, pad=0.08)
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    n_events = sum(1 for t, _, _ in scenario_events(scenario) if t <= time[-1])
    rows = -(-(len(handles) + n_events) // 4)
    _legend_outside(fig, scenario, time[-1], extra=handles)
    _title_layout(fig, title or "Outputs of all followers against $\\pm y_d$", legend_rows=rows)
    return _finish(fig, path)


def plot_tracking_errors(time, tau1, scenario, path, title: str | None = None) -> Path:
    """Fig. 5: τ_{i,1} = π_{i,1} - ρ_{i,0} of every follower, one panel each."""
    time, tau1 = np.asarray(time), np.asarray(tau1)
    M = tau1.shape[1]
    fig, axes = _grid(M, height=2.0)
    for i, ax in enumerate(axes):
        ax.plot(
            time,
            tau1[:, i],
            color=agent_color(i),
            linewidth=0.9,
            label=f"$\\tau_{{{i + 1},1}}$ (follower {i + 1})",
        )
        ax.axhline(0.0, color="black", linewidth=0.6)
        mark_events(ax, scenario, time[-1], labels=False)
        ax.set_ylabel(f"$\\tau_{{{i + 1},1}}$ [-]")
        _note_clip(ax, _robust_ylim(ax, [tau1[:, i]], time))
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(time[0], time[-1])
    _legend_outside(fig, scenario, time[-1])
    _title_layout(fig, title or "Tracking errors $\\tau_{i,1}$ (measured output minus reference)")
    return _finish(fig, path)


def plot_observer(time, D_hat, D_true, scenario, path, title: str | None = None) -> Path:
    """Fig. 6: observer estimate D̂_{i,k} against the true lumped disturbance D_{i,k}.

    ``D_hat``, ``D_true``: ``(steps, n, M)``.
    """
    time, D_hat, D_true = np.asarray(time), np.asarray(D_hat), np.asarray(D_true)
    _, n, M = D_hat.shape
    fig, axes = subplots(M, n, figsize=(13, 1.4 + 2.1 * M), sharex=True, squeeze=False)
    for i in range(M):
        for k in range(n):
            ax = axes[i, k]
            ax.plot(
                time,
                D_true[:, k, i],
                color="0.55",
                linewidth=0.6,
                label="true lumped disturbance $D_{i,k}$",
            )
            ax.plot(
                time,
                D_hat[:, k, i],
                color=agent_color(i),
                linewidth=1.0,
                label="observer estimate $\\hat D_{i,k}$",
            )
            mark_events(ax, scenario, time[-1], labels=False)
            ax.set_ylabel(f"$D_{{{i + 1},{k + 1}}}$ [-]")
            _note_clip(ax, _robust_ylim(ax, [D_hat[:, k, i], D_true[:, k, i]], time, quantile=0.5))
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"state k = {k + 1}", fontsize=10)
            ax.text(0.01, 0.95, f"follower {i + 1}", transform=ax.transAxes, fontsize=8, va="top")
    for k in range(n):
        axes[-1, k].set_xlabel("time t [s]")
        axes[-1, k].set_xlim(time[0], time[-1])
    handles, _ = axes[0, 0].get_legend_handles_labels()
    _legend_outside(fig, scenario, time[-1], extra=handles)
    _title_layout(
        fig,
        title or "Disturbance observer: estimate $\\hat D$ vs true lumped disturbance $D$",
        legend_rows=2,
    )
    return _finish(fig, path)


def _draw_w_and_v(
    ax,
    time,
    w,
    v,
    scenario,
    agent: int,
    w_label: str,
    v_label: str,
    w_width: float = 0.9,
    v_alpha: float = 0.75,
):
    """The continuous law w (agent colour, on top) and the event-held v (grey steps, wider and
    beneath, so that it never hides w) on one axis."""
    ax.step(
        time,
        v,
        where="post",
        color="0.3",
        linewidth=1.6,
        alpha=0.45 * v_alpha,
        label=v_label,
        zorder=2,
    )
    ax.plot(time, w, color=agent_color(agent), linewidth=w_width, label=w_label, zorder=3)
    mark_events(ax, scenario, time[-1], labels=False)
    ax.grid(alpha=0.3)


def plot_control(time, w, v, scenario, path, agent: int, title: str | None = None) -> Path:
    """Figs. 7-10: continuous control law w_i and the event-held input v_i of one agent.

    ``w``, ``v``: ``(steps,)`` of agent ``agent`` (0-based). Top: full range (the start-up and
    fault transients); bottom: the same with the y-range cut to the 0.5-99.5 percentiles.
    """
    time, w, v = np.asarray(time), np.asarray(w), np.asarray(v)
    fig, axes = subplots(
        2, 1, figsize=(12, 7.2), sharex=True, gridspec_kw={"height_ratios": [1, 1.6]}
    )
    for r, ax in enumerate(axes):
        _draw_w_and_v(
            ax,
            time,
            w,
            v,
            scenario,
            agent,
            f"continuous law $w_{{{agent + 1}}}$",
            f"held input $v_{{{agent + 1}}}$ (event-triggered)",
        )
        ax.set_ylabel("control input [-]")
        if r == 0:
            ax.set_title("full range", fontsize=9)
        else:
            ax.set_title("detail (0.5-99.5 percentile range)", fontsize=9)
            _note_clip(ax, _robust_ylim(ax, [w, v], time, pad=0.1, quantile=0.5))
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(time[0], time[-1])
    handles, _ = axes[0].get_legend_handles_labels()
    _legend_outside(fig, scenario, time[-1], extra=handles)
    _title_layout(
        fig,
        title or f"Follower {agent + 1}: $w_{{{agent + 1}}}$ and $v_{{{agent + 1}}}$",
        legend_rows=2,
    )
    return _finish(fig, path)


def trigger_times(triggered, dt: float, every: int = 1) -> np.ndarray:
    """Update instants [s] from a recorded boolean ``triggered`` (steps,) (needs every = 1 for
    exact instants). The initial transmission at t = 0 is always an update (docs/model.md §5)."""
    steps = np.flatnonzero(np.asarray(triggered)) * every
    return np.unique(np.concatenate([[0.0], steps * dt]))


def inter_event_times(triggered, dt: float, every: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(instants, gaps)``: each update after the first and the time since the previous one."""
    times = trigger_times(triggered, dt, every)
    return times[1:], np.diff(times)


def plot_inter_event(
    triggered,
    dt: float,
    scenario,
    path,
    agent: int,
    title: str | None = None,
    updates: int | None = None,
    color: str | None = None,
) -> Path:
    """Figs. 11-16: inter-event times of one agent (stem at each update instant, height = gap
    since the previous update), as in the paper. ``triggered``: ``(steps,)`` bool, every = 1."""
    instants, gaps = inter_event_times(triggered, dt)
    count = updates if updates is not None else len(instants) + 1
    fig, ax = subplots(figsize=(12, 4.4))
    color = color or agent_color(agent)
    if instants.size:
        ax.vlines(
            instants,
            0.0,
            gaps,
            color=color,
            linewidth=0.8,
            label=f"inter-event time ({count} updates, min {gaps.min():.3f} s, "
            f"mean {gaps.mean():.3f} s)",
        )
        ax.plot(instants, gaps, "o", color=color, markersize=1.8)
        ax.set_ylim(0.0, float(gaps.max()) * 1.15)
    else:
        ax.text(0.5, 0.5, "fewer than two updates", transform=ax.transAxes, ha="center")
    t_end = scenario.horizon
    mark_events(ax, scenario, t_end)
    ax.set_xlim(0.0, t_end)
    ax.set_xlabel("update instant t [s]")
    ax.set_ylabel("inter-event time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title or f"Follower {agent + 1}: inter-event times of the control updates")
    fig.tight_layout()
    return _finish(fig, path)


def plot_compare(
    time,
    curves: Mapping[str, np.ndarray],
    scenario,
    path,
    title: str,
    ylabel: str,
    zoom: tuple[float, float] | None = None,
    difference: bool = False,
) -> Path:
    """Figs. 17-18: one signal under several designs (``{label: (steps,)}``). A lower panel
    shows either a zoom over ``zoom`` (s) or, with ``difference``, every curve minus the
    first one (for curves that lie on top of each other)."""
    time = np.asarray(time)
    rows = 2 if (zoom or difference) else 1
    fig, axes = subplots(rows, 1, figsize=(12, 1.6 + 3.1 * rows), squeeze=False)
    axes = axes[:, 0]
    styles = ("-", "--", "-.", ":")
    labels = list(curves)
    short = [label.split(" (")[0] for label in labels]
    ref = np.asarray(curves[labels[0]])
    for r, ax in enumerate(axes):
        lower_diff = r == 1 and difference
        for c, (label, y) in enumerate(curves.items()):
            if lower_diff and c == 0:
                continue
            y = np.asarray(y) - ref if lower_diff else np.asarray(y)
            name = f"{short[c]} minus {short[0]}" if lower_diff else label
            ax.plot(
                time,
                y,
                linewidth=1.0,
                linestyle=styles[c % len(styles)],
                color=AGENT_COLORS[c % len(AGENT_COLORS)],
                label=name,
            )
        ax.axhline(0.0, color="black", linewidth=0.6)
        mark_events(ax, scenario, time[-1], labels=(r == 0))
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        if r == 0 or lower_diff:
            ax.set_xlim(time[0], time[-1])
            ax.set_ylabel(ylabel if r == 0 else f"difference of {ylabel}")
            if lower_diff:
                ax.set_title(f"difference to {short[0]}", fontsize=9)
                diffs = [np.asarray(y) - ref for y in list(curves.values())[1:]]
                _note_clip(ax, _robust_ylim(ax, diffs, time, quantile=0.5))
            else:
                _note_clip(ax, _robust_ylim(ax, list(curves.values()), time))
        elif zoom is not None:
            lo, hi = zoom
            ax.set_ylabel(ylabel)
            ax.set_xlim(lo, hi)
            window = (time >= lo) & (time <= hi)
            ax.set_title(f"zoom: {lo:g} s to {hi:g} s", fontsize=9)
            _robust_ylim(
                ax, [np.asarray(y)[window] for y in curves.values()], time[window], pad=0.08
            )
        ax.legend(fontsize=8, loc="upper right")
    _title_layout(fig, title)
    return _finish(fig, path)


# ---------------------------------------------------------------------------------------------
# one run (masctl simulate --plot DIR)


def run_figures(result, out_dir) -> list[Path]:
    """Standard figures of one `RunResult` recorded with `RUN_SIGNALS`; returns the paths.
    Beyond `GROUPED_ABOVE` agents the same four files group the agents
    (`masctl.analysis.plots.groups`).

    ``outputs.png`` (outputs vs ±y_d), ``tracking_errors.png`` (τ_{i,1}), ``control.png``
    (w and v of every agent) and ``inter_event.png`` (inter-event times of every agent; exact
    only when the run was recorded with ``every = 1``).
    """
    missing = [name for name in RUN_SIGNALS if name not in result.trajectory]
    if missing:
        raise ValueError(
            f"run_figures: the run did not record {missing}; simulate with "
            f"record=masctl.analysis.plots.RUN_SIGNALS"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scn, tr, time = result.scenario, result.trajectory, np.asarray(result.time)
    every = int(round((time[1] - time[0]) / scn.dt)) if time.size > 1 else 1
    tag = f"seed {result.seed}, H = {float(np.max(result.parameters['H'])):g}"
    if scn.n_agents > GROUPED_ABOVE:
        from masctl.analysis.plots.groups import grouped_run_figures

        return grouped_run_figures(result, out, tag, every)
    paths = [
        plot_outputs(
            time,
            tr["y"],
            tr["target"],
            scn,
            out / "outputs.png",
            y_d=tr["y_d"][:, 0],
            title=f"Outputs of all followers against $\\pm y_d$ ({tag})",
        ),
        plot_tracking_errors(
            time,
            tr["tau1"],
            scn,
            out / "tracking_errors.png",
            title=f"Tracking errors $\\tau_{{i,1}}$ ({tag})",
        ),
    ]
    M = scn.n_agents
    fig, axes = _grid(M, height=2.1)
    for i, ax in enumerate(axes):
        _draw_w_and_v(
            ax,
            time,
            tr["w"][:, i],
            tr["v"][:, i],
            scn,
            i,
            f"$w_{{{i + 1}}}$ (continuous law)",
            f"$v_{{{i + 1}}}$ (held input)",
            w_width=0.8,
            v_alpha=0.8,
        )
        if M <= 6:
            ax.set_ylabel(f"follower {i + 1} [-]")
        else:  # a shorter label for the shorter panels
            ax.set_ylabel(f"follower {i + 1}", fontsize=7)
        _note_clip(ax, _robust_ylim(ax, [tr["w"][:, i], tr["v"][:, i]], time))
        ax.legend(fontsize=8, loc="upper right", ncol=2)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(time[0], time[-1])
    _legend_outside(fig, scn, time[-1])
    _title_layout(fig, f"Control law w and event-held input v ({tag})")
    paths.append(_finish(fig, out / "control.png"))

    fig, axes = _grid(M, height=1.9)
    for i, ax in enumerate(axes):
        instants, gaps = inter_event_times(tr["triggered"][:, i], scn.dt, every)
        count = float(result.metrics["triggers"][i])  # NaN when the run diverged
        if instants.size:
            ax.vlines(
                instants,
                0.0,
                gaps,
                color=agent_color(i),
                linewidth=0.8,
                label=f"follower {i + 1}: "
                + (f"{int(count)} updates" if np.isfinite(count) else "diverged"),
            )
            ax.set_ylim(0.0, float(gaps.max()) * 1.15)
        mark_events(ax, scn, time[-1], labels=False)
        ax.set_ylabel("gap [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("update instant t [s]")
    axes[-1].set_xlim(0.0, scn.horizon)
    _legend_outside(fig, scn, time[-1])
    _title_layout(fig, f"Inter-event times of the control updates ({tag})")
    paths.append(_finish(fig, out / "inter_event.png"))
    return paths
