"""The outputs of a finished search for people: ``search.png`` and the printed summary."""

from __future__ import annotations

import numpy as np

from masctl.analysis.fronts import aggregate
from masctl.analysis.pareto import pareto_front
from masctl.experiments.search.spec import SearchSpec
from masctl.experiments.search.store import SUMMARY_COLUMNS, SearchStore


def plot_search_dir(
    spec: SearchSpec, store: SearchStore, table: dict, summary: list[dict], reference
) -> None:
    """``DIR/search.png``: hypervolume against runs spent, and the points with their front."""
    from masctl.analysis.plots.search import plot_search

    points = aggregate(table, spec.agent, spec.x, spec.y)
    front = pareto_front(points.x, points.y)
    base = None
    if len(points.point) and points.point[0] == 0:
        base = (float(points.x[0]), float(points.y[0]))
    runs = [row["runs"] for row in summary]
    hv = [row["hypervolume"] for row in summary]
    plot_search(
        store.figure,
        {f"{spec.method} (batch {spec.batch})": (runs, hv)},
        points=(points.x, points.y, points.columns["generation"]),
        front=front,
        base=base,
        reference=reference,
        agent=spec.agent,
        x=spec.x,
        y=spec.y,
        horizon=spec.sweep.scenario.horizon,
        title=f"masctl search {spec.source}: method {spec.method}, seed {spec.seed}",
    )


#: A front point is "at a bound" of an axis within this share of the axis (unit coordinates).
AT_BOUND = 0.01


def front_at_bounds(spec: SearchSpec, table: dict, reference) -> dict[str, dict[str, float]]:
    """Per axis, the share of the front's points inside the reference box that sit at its
    lower and at its upper bound: a front pinned to a bound is limited by the box, not by the
    search (widen that bound to move it)."""
    points = aggregate(table, spec.agent, spec.x, spec.y)
    front = pareto_front(points.x, points.y)
    front = front[(points.x[front] < reference[0]) & (points.y[front] < reference[1])]
    out = {}
    for axis in spec.axes:
        unit = axis.unit(points.columns[axis.key][front])
        low = float(np.mean(unit <= AT_BOUND)) if len(front) else 0.0
        high = float(np.mean(unit >= 1.0 - AT_BOUND)) if len(front) else 0.0
        out[axis.key] = {"low": low, "high": high}
    return out


def format_bounds(
    shares: dict[str, dict[str, float]], spec: SearchSpec, least: float = 0.25
) -> str:
    """The axes with at least ``least`` of the front at a bound, as one line ('' if none)."""
    by_key = {a.key: a for a in spec.axes}
    parts = [
        f"{key} = {getattr(by_key[key], side):g} ({side}) for {share:.0%}"
        for key, sides in shares.items()
        for side, share in sides.items()
        if share >= least
    ]
    if not parts:
        return ""
    return "front at the box's bounds: " + ", ".join(parts) + " of its points (widen to move it)"


def format_summary(summary: list[dict]) -> str:
    """``search.csv`` as an aligned text table."""
    head = list(SUMMARY_COLUMNS)
    rows = [[str(r[k]) if k != "hypervolume" else f"{r[k]:.6g}" for k in head] for r in summary]
    widths = [max(len(h), *(len(row[j]) for row in rows)) for j, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


__all__ = ["plot_search_dir", "front_at_bounds", "format_bounds", "format_summary"]
