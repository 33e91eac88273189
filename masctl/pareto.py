"""Communication–accuracy Pareto fronts of a sweep's results (``masctl pareto``).

Replicates (seeds) of a point are aggregated (mean, or worst case), diverged runs are dropped,
and the non-dominated points minimising both control updates (x) and tracking error (y) form
the front. Its hypervolume (area dominated by the front inside a reference box) compares two
sweeps by one number, provided both use the same reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The paper's Table 2 (follower 1, T = 30 s): updates and MAE of each trigger mechanism.
PAPER_TABLE2 = {"FT": (1295, 0.012613), "RT": (2339, 0.012056), "ST": (1407, 0.011986)}
PAPER_HORIZON = 30.0
#: The default reference point is this factor times the worst value on each axis.
REFERENCE_MARGIN = 1.1
Y_METRICS = ("mae", "mae_true")
X_METRICS = ("triggers",)


def pareto_front(x, y) -> np.ndarray:
    """Indices of the non-dominated points minimising both ``x`` and ``y``, sorted by ``x``.

    A point is dominated when another is no worse in both coordinates and strictly better in
    one; identical points do not dominate each other (all copies stay). O(n log n).
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(
            f"pareto_front: x and y must be 1-D of equal length, got {x.shape}, {y.shape}"
        )
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("pareto_front: NaN coordinates (drop diverged runs first)")
    order = np.lexsort((y, x))
    keep, best = [], math.inf  # best: the smallest y among points strictly before the group
    i = 0
    while i < len(order):
        j = i
        while j < len(order) and x[order[j]] == x[order[i]] and y[order[j]] == y[order[i]]:
            j += 1
        if y[order[i]] < best:
            keep.extend(order[i:j].tolist())
        best = min(best, y[order[i]])
        i = j
    return np.asarray(keep, dtype=np.int64)


def hypervolume(x, y, ref) -> float:
    """Area dominated by the points ``(x, y)`` (minimisation) and bounded by ``ref = (rx, ry)``.

    Points outside the box ``x < rx, y < ry`` contribute nothing; the points need not be
    non-dominated. Larger is better.
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    rx, ry = map(float, ref)
    inside = (x < rx) & (y < ry)
    x, y = x[inside], y[inside]
    if not len(x):
        return 0.0
    idx = pareto_front(x, y)
    fx, fy = x[idx], y[idx]
    edges = np.append(fx[1:], rx)
    return float(np.sum((edges - fx) * (ry - fy)))


def default_reference(x, y) -> tuple[float, float]:
    """`REFERENCE_MARGIN` times the largest x and y of the (aggregated, non-diverged) points."""
    return (REFERENCE_MARGIN * float(np.max(x)), REFERENCE_MARGIN * float(np.max(y)))


# --- results -> points --------------------------------------------------------------------------


def load_results(out_dir: str | Path) -> dict[str, np.ndarray]:
    """``DIR/results.csv`` as columns: numbers as float arrays, text (``trigger``) as str."""
    from masctl.sweep.store import read_table

    head, rows = read_table(Path(out_dir) / "results.csv")
    table = {}
    for j, name in enumerate(head):
        col = [row[j] for row in rows]
        try:
            table[name] = np.asarray(col, dtype=np.float64)
        except ValueError:
            table[name] = np.asarray(col, dtype=object)
    return table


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
    cols = np.stack([table[f"{metric}_{i}"] for i in range(1, n_agents + 1)], axis=1)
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
    if x not in X_METRICS or y not in Y_METRICS:
        raise ValueError(f"x must be one of {X_METRICS}, y one of {Y_METRICS}")
    n_agents = sum(
        1 for name in table if name.startswith("mae_") and not name.startswith("mae_true")
    )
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
    skip = {"run", "point", "seed", "diverged"}
    metric_prefixes = ("mae_", "mae_true_", "triggers_", "min_inter_event_", "mean_inter_event_")
    columns = {
        name: col[first][keep]
        for name, col in table.items()
        if name not in skip and not name.startswith(metric_prefixes)
    }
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


def paper_labels(spec, points: np.ndarray) -> dict[str, int]:
    """Point ids of the paper's FT / RT / ST settings among ``points`` (paper preset, every
    parameter at its paper value, observer on, H = 0 / inf / 0.6); absent ones are omitted."""
    from masctl.params import trigger_H

    scenario = spec.scenario
    if scenario.name != "paper":
        return {}
    defaults = scenario.default_params()
    design = spec.design(points)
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
    for mech in ("FT", "RT", "ST"):
        hit = np.flatnonzero(match & np.all(H == trigger_H(mech), axis=1))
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
    from masctl.sweep.spec import load_sweep

    out_dir = Path(out_dir)
    table = load_results(out_dir)
    points = aggregate(table, agent, x, y, worst_case)
    notes = [
        f"{points.dropped_runs} diverged run(s) dropped"
        + (f" ({points.dropped_points} point(s) lost)" if points.dropped_points else "")
    ]
    spec = None
    if (out_dir / "sweep.toml").exists():
        spec = load_sweep(out_dir / "sweep.toml")
        points.labels = paper_labels(spec, points.point)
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
        show_paper = agent in (1, "1") and y == "mae" and horizon == PAPER_HORIZON
        if not show_paper:
            notes.append(
                "paper's Table 2 values not drawn (they are agent 1's MAE over "
                f"T = {PAPER_HORIZON:g} s)"
            )
        figure = Path(out) if out else out_dir / "front.png"
        plot_front(
            points,
            front,
            figure,
            agent=agent,
            x=x,
            y=y,
            horizon=horizon,
            paper=PAPER_TABLE2 if show_paper else None,
            worst_case=worst_case,
        )
    return ParetoReport(points, front, reference, hv, front_csv, figure, notes)


def _write_front(path: Path, points: Points, front: np.ndarray, x: str, y: str) -> None:
    from masctl.sweep.store import atomic_write, csv_text

    names = list(points.columns)
    head = ["point", *names, x, y, "runs"]
    rows = []
    for i in front:
        cells = [str(int(points.point[i]))]
        cells += [str(points.columns[n][i]) for n in names]
        cells += [f"{points.x[i]:.9g}", f"{points.y[i]:.9g}", str(int(points.runs[i]))]
        rows.append(cells)
    atomic_write(path, csv_text(head, rows))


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


def _y_label(y: str, agent) -> str:
    i = "i" if agent == "all" else str(agent)
    err = rf"$|\tau_{{{i},1}}|$" if y == "mae" else rf"$|\iota_{{{i},1}} - \kappa_{{{i}}} y_d|$"
    who = "mean over agents" if agent == "all" else f"agent {agent}"
    name = "MAE" if y == "mae" else "true MAE"
    return f"{name} = time mean of {err}, {who} (units of y)"


def plot_front(
    points: Points,
    front: np.ndarray,
    path: str | Path,
    *,
    agent=1,
    x: str = "triggers",
    y: str = "mae",
    horizon: float | None = None,
    paper: dict | None = None,
    worst_case: bool = False,
) -> Path:
    """All points (faint), the front (line and markers), the paper's settings as simulated
    (labelled) and, if given, the paper's reported values (hollow markers); PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    who = "all agents (sum)" if agent == "all" else f"agent {agent}"
    over = f" over T = {horizon:g} s" if horizon else ""
    fig, ax = plt.subplots(figsize=(9, 5), dpi=120)
    ax.scatter(points.x, points.y, s=8, color="0.6", alpha=0.35, label="sweep points", linewidths=0)
    ax.plot(points.x[front], points.y[front], "-o", color="C0", ms=4, lw=1.5, label="Pareto front")
    colors = {"FT": "C1", "RT": "C2", "ST": "C3"}
    # FT, RT and ST often sit close together: one label direction each, so labels never stack.
    offsets = {"FT": (-30, 8), "RT": (8, 8), "ST": (8, -14)}
    for mech, pid in points.labels.items():
        i = int(np.flatnonzero(points.point == pid)[0])
        ax.plot(
            points.x[i],
            points.y[i],
            "s",
            color=colors[mech],
            ms=8,
            label=f"{mech}, paper gains (simulated)",
        )
        ax.annotate(
            mech, (points.x[i], points.y[i]), xytext=offsets[mech], textcoords="offset points"
        )
    for mech, (px, py) in (paper or {}).items():
        ax.plot(
            px,
            py,
            "o",
            mfc="none",
            mec=colors[mech],
            ms=10,
            mew=1.5,
            label=f"{mech}, reported in paper",
        )
        ax.annotate(
            f"{mech} (paper)",
            (px, py),
            xytext=offsets[mech],
            textcoords="offset points",
            fontsize=8,
        )
    ax.set_xlabel(f"control updates of {who}{over} (count)")
    ax.set_ylabel(_y_label(y, agent))
    stat = "worst case" if worst_case else "mean"
    ax.set_title(f"communication vs accuracy ({stat} over seeds)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    plt.close(fig)
    return path
