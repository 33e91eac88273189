"""``masctl pareto``: the communication-accuracy front of a sweep's results directory.

The seeds of a point are aggregated (mean over the runs that did not diverge, or the worst case
over all seeds), and the non-dominated points minimising both the update count (x) and the
tracking error (y) form the front (`masctl.pareto`). The paper's FT / RT / ST settings are
labelled when the sweep contains them (docs/sweeps.md, "Pareto fronts").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from masctl import paper
from masctl.metrics import ACCURACY, COMMUNICATION
from masctl.pareto import default_reference, hypervolume, pareto_front
from masctl.results import FrontTable, load_results, metric_column, metric_columns, n_agents_of
from masctl.results import write_front as _write_front_table


@dataclass
class Points:
    """Aggregated points: ``x``, ``y`` per point id ``point``, with their swept ``columns``."""

    point: np.ndarray
    x: np.ndarray
    y: np.ndarray
    runs: np.ndarray
    columns: dict[str, np.ndarray]
    dropped_runs: int = 0
    dropped_points: int = 0
    n_agents: int = 0
    labels: dict[str, int] = field(default_factory=dict)


def _agent_values(table: dict, metric: str, agent, n_agents: int) -> np.ndarray:
    cols = np.stack([table[metric_column(metric, i)] for i in range(1, n_agents + 1)], axis=1)
    if agent == "all":
        return cols.sum(axis=1) if metric == "triggers" else cols.mean(axis=1)
    return cols[:, int(agent) - 1]


def aggregate(
    table: dict[str, np.ndarray],
    agent: int | str = 1,
    x: str = "triggers",
    y: str = "mae",
    worst_case: bool = False,
) -> Points:
    """Per-point x and y over seeds: the mean of the runs that did not diverge (or, with
    ``worst_case``, the maximum over seeds, and any diverged run drops its point).

    ``agent`` is 1-based or ``"all"`` (x: updates summed over the agents, y: MAE averaged).
    """
    if x not in COMMUNICATION or y not in ACCURACY:
        raise ValueError(f"x must be one of {COMMUNICATION}, y one of {ACCURACY}")
    n_agents = n_agents_of(table)
    if agent != "all" and not 1 <= int(agent) <= n_agents:
        raise ValueError(f"agent {agent}: allowed 1..{n_agents} or 'all'")
    xs = _agent_values(table, x, agent, n_agents)
    ys = _agent_values(table, y, agent, n_agents)
    bad = (table["diverged"] > 0) | ~np.isfinite(xs) | ~np.isfinite(ys)
    point = table["point"].astype(np.int64)
    ids, inverse = np.unique(point, return_inverse=True)
    n_bad = np.bincount(inverse, weights=bad, minlength=len(ids))
    n_all = np.bincount(inverse, minlength=len(ids))
    good = ~bad
    n_good = np.bincount(inverse[good], minlength=len(ids))
    if worst_case:
        keep = n_bad == 0
        ax = np.full(len(ids), -np.inf)
        ay = np.full(len(ids), -np.inf)
        np.maximum.at(ax, inverse[good], xs[good])
        np.maximum.at(ay, inverse[good], ys[good])
    else:
        keep = n_good > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            ax = np.bincount(inverse[good], weights=xs[good], minlength=len(ids)) / n_good
            ay = np.bincount(inverse[good], weights=ys[good], minlength=len(ids)) / n_good
    first = np.zeros(len(ids), dtype=np.int64)
    first[inverse[::-1]] = np.arange(len(point))[::-1]  # first row of each point
    skip = {"run", "point", "seed", "diverged", *metric_columns(n_agents)}
    columns = {name: col[first][keep] for name, col in table.items() if name not in skip}
    return Points(
        ids[keep],
        ax[keep],
        ay[keep],
        (n_good if not worst_case else n_all)[keep],
        columns,
        int(bad.sum()),
        int((~keep).sum()),
        n_agents,
    )


def paper_labels(spec, points: np.ndarray, columns: dict | None = None) -> dict[str, int]:
    """Point ids of the paper's FT / RT / ST settings among ``points`` (paper preset, every
    parameter at its paper value, observer on, H = 0 / inf / 0.6); absent ones are omitted.
    A search's points come from its results: ``columns`` holds their swept values."""
    scenario = spec.scenario
    if scenario.name != "paper":
        return {}
    defaults = scenario.default_params()
    if spec.search is None:
        design = spec.design(points)
    else:
        assert columns is not None, "a search's labels need its swept columns"
        design = spec.design_values(np.stack([columns[a.key] for a in spec.random_axes], 1))
    params = {
        name: np.broadcast_to(np.asarray(value, np.float64), (len(points),) + np.shape(value))
        for name, value in spec.base_params.items()
    }
    params.update(design.batched)
    M = scenario.n_agents
    match = np.ones(len(points), dtype=bool)
    for name, value in params.items():
        if name == "H":
            continue
        value = np.broadcast_to(value.reshape(len(points), -1), (len(points), M))
        match &= np.all(value == np.broadcast_to(defaults[name], (M,)), axis=1)
    H = np.broadcast_to(params["H"].reshape(len(points), -1), (len(points), M))
    labels = {}
    for mech, level in paper.MECHANISM_H.items():
        hit = np.flatnonzero(match & np.all(H == level, axis=1))
        if len(hit):
            labels[mech] = int(points[hit[0]])
    return labels


# --- report ---------------------------------------------------------------------------------------


@dataclass
class ParetoReport:
    """The outcome of `run_pareto`: aggregated points, the front (indices into them), the
    reference point and the hypervolume, and the files written."""

    points: Points
    front: np.ndarray
    reference: tuple[float, float]
    hypervolume: float
    front_csv: Path
    figure: Path | None
    notes: list[str]


def run_pareto(
    out_dir: str | Path,
    agent: int | str = 1,
    x: str = "triggers",
    y: str = "mae",
    worst_case: bool = False,
    out: str | Path | None = None,
    ref: tuple[float, float] | None = None,
    plot: bool = True,
) -> ParetoReport:
    """Aggregate ``DIR/results.csv``, write ``DIR/front.csv`` and the figure (default
    ``DIR/front.png``), and return the front with its hypervolume against ``ref`` (default:
    `default_reference`)."""
    from masctl import plots
    from masctl.sweep.spec import load_sweep

    out_dir = Path(out_dir)
    table = load_results(out_dir / "results.csv")
    points = aggregate(table, agent, x, y, worst_case)
    notes = [
        f"{points.dropped_runs} diverged run(s) dropped"
        + (f" ({points.dropped_points} point(s) lost)" if points.dropped_points else "")
    ]
    spec = None
    if (out_dir / "sweep.toml").exists():
        spec = load_sweep(out_dir / "sweep.toml")
        points.labels = paper_labels(spec, points.point, points.columns)
    if not len(points.x):
        raise ValueError(f"{out_dir}: no point left after dropping diverged runs")
    front = pareto_front(points.x, points.y)
    reference = tuple(ref) if ref is not None else default_reference(points.x, points.y)
    hv = hypervolume(points.x[front], points.y[front], reference)
    front_csv = out_dir / "front.csv"
    _write_front(front_csv, points, front, x, y)
    figure = None
    if plot:
        horizon = spec.scenario.horizon if spec is not None else None
        show_paper = agent in (1, "1") and y == "mae" and horizon == paper.HORIZON
        if not show_paper:
            notes.append(
                "paper's Table 2 values not drawn (they are agent 1's MAE over "
                f"T = {paper.HORIZON:g} s)"
            )
        figure = Path(out) if out else out_dir / "front.png"
        plots.plot_front(
            points,
            front,
            figure,
            agent=agent,
            x=x,
            y=y,
            horizon=horizon,
            paper=reported_points() if show_paper else None,
            worst_case=worst_case,
        )
    return ParetoReport(points, front, (reference[0], reference[1]), hv, front_csv, figure, notes)


def _write_front(path: Path, points: Points, front: np.ndarray, x: str, y: str) -> None:
    table = FrontTable(
        points.point[front],
        {name: col[front] for name, col in points.columns.items()},
        x,
        points.x[front],
        y,
        points.y[front],
        points.runs[front],
    )
    _write_front_table(path, table)


def reported_points() -> dict[str, tuple[float, float]]:
    """(updates, MAE) of follower 1 the paper reports for FT, RT and ST (its Table 2)."""
    return {
        name: (float(row["triggers"]), float(row["mae"]))  # type: ignore[arg-type]
        for name, row in paper.TABLE2.items()
        if name in paper.MECHANISM_H
    }


def format_front(report: ParetoReport, x: str = "triggers", y: str = "mae") -> str:
    """The front as a text table plus its hypervolume line."""
    p = report.points
    names = list(p.columns)
    head = ["point", *names, x, y, "runs"]
    rows = [
        [
            str(int(p.point[i])),
            *(_short(p.columns[n][i]) for n in names),
            f"{p.x[i]:.6g}",
            f"{p.y[i]:.6g}",
            str(int(p.runs[i])),
        ]
        for i in report.front
    ]
    widths = [
        max(len(h), *(len(r[j]) for r in rows)) if rows else len(h) for j, h in enumerate(head)
    ]
    lines = [
        "  ".join(h.rjust(w) for h, w in zip(head, widths)),
        "  ".join("-" * w for w in widths),
    ]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    rx, ry = report.reference
    lines.append(
        f"{len(report.front)} of {len(p.x)} points on the front; hypervolume "
        f"{report.hypervolume:.6g} against the reference point ({x}, {y}) = "
        f"({rx:.6g}, {ry:.6g})"
    )
    return "\n".join(lines)


def _short(value) -> str:
    if isinstance(value, str):
        return value
    return f"{float(value):.4g}"


__all__ = [
    "Points",
    "aggregate",
    "paper_labels",
    "ParetoReport",
    "run_pareto",
    "format_front",
    "reported_points",
]
