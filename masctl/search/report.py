"""The outputs of a finished search for people: ``search.png`` and the printed summary."""

from __future__ import annotations

from masctl.fronts import aggregate
from masctl.pareto import pareto_front
from masctl.search.spec import SearchSpec
from masctl.search.store import SearchStore


def plot_search_dir(
    spec: SearchSpec, store: SearchStore, table: dict, summary: list[dict], reference
) -> None:
    """``DIR/search.png``: hypervolume against runs spent, and the points with their front."""
    from masctl.plots.search import plot_search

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


def format_summary(summary: list[dict]) -> str:
    """``search.csv`` as an aligned text table."""
    head = ["generation", "runs", "points", "diverged", "front", "hypervolume"]
    rows = [[str(r[k]) if k != "hypervolume" else f"{r[k]:.6g}" for k in head] for r in summary]
    widths = [max(len(h), *(len(row[j]) for row in rows)) for j, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


__all__ = ["plot_search_dir", "format_summary"]
