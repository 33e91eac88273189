"""What every signal figure draws besides its curves: the scenario's events (fault onsets and
topology switches) as marks and legend entries, the y-range that leaves out the start-up
transient, the title and legend layout, and the update instants of a recorded trigger."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from masctl.analysis.plots.canvas import corner_note

#: Seconds of start-up transient left out of the automatic y-range of w, v and D̂.
STARTUP = 1.0

EVENT_STYLES: dict[str, dict[str, Any]] = {
    "actuator": dict(color="tab:red", linestyle=":", linewidth=1.3),
    "sensor": dict(color="tab:purple", linestyle="-.", linewidth=1.3),
    "switch": dict(color="0.35", linestyle="--", linewidth=1.3),
}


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


def robust_ylim(ax, arrays, time, pad: float = 0.12, quantile: float = 0.0) -> float | None:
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


def note_clip(ax, peak: float | None) -> None:
    if peak is not None:
        corner_note(ax, f"y-range clipped (peak |value| = {peak:.3g})")


def legend_outside(fig, scenario, t_end: float, extra: Sequence = ()) -> None:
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


def title_layout(fig, title: str, legend_rows: int = 1) -> None:
    fig.suptitle(title, fontsize=12, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.95 - 0.025 * (legend_rows - 1)))


def trigger_times(triggered, dt: float, every: int = 1) -> np.ndarray:
    """Update instants [s] from a recorded boolean ``triggered`` (steps,) (needs every = 1 for
    exact instants). The initial transmission at t = 0 is always an update (docs/model.md §5)."""
    steps = np.flatnonzero(np.asarray(triggered)) * every
    return np.unique(np.concatenate([[0.0], steps * dt]))


def inter_event_times(triggered, dt: float, every: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(instants, gaps)``: each update after the first and the time since the previous one."""
    times = trigger_times(triggered, dt, every)
    return times[1:], np.diff(times)
