"""``masctl pareto``: the communication-accuracy front of a sweep's results directory.

The seeds of a point are aggregated (mean over the runs that did not diverge, or the worst case
over all seeds), and the non-dominated points minimising both the update count (x) and the
tracking error (y) form the front (`masctl.analysis.pareto`). The paper's FT / RT / ST settings are
labelled when the sweep contains them. With ``by`` (``masctl pareto --by trigger``) the points
are grouped, by trigger mechanism or any swept column, into one front per group, each with its
hypervolume against one reference point common to all groups (docs/sweeps.md, "Pareto fronts").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from masctl import mechanisms
from masctl.analysis.pareto import default_reference, hypervolume, pareto_front
from masctl.base.config import ConfigError
from masctl.files.results import (
    FrontTable,
    check_numbers,
    front_view,
    load_results,
    metric_column,
    n_agents_of,
    read_front,
    swept_columns,
)
from masctl.files.results import write_front as _write_front_table
from masctl.files.store import names
from masctl.files.store.folder import check_table
from masctl.model import paper
from masctl.model.metrics import ACCURACY, COMMUNICATION
from masctl.model.scenario import PAPER_HORIZON
from masctl.params import ParameterError
from masctl.plugins import folder_hint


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
    columns = {name: table[name][first][keep] for name in swept_columns(table)}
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


def pooled(table: dict[str, np.ndarray], across: Sequence[str]) -> dict[str, np.ndarray]:
    """``table`` with the runs of every value of the ``across`` columns pooled: those columns
    go, and each run's ``point`` becomes the first point of its setting of the remaining swept
    columns (so that `aggregate` takes the mean, or the worst case, over seeds and the pooled
    values). A name that is not a swept column is a `ValueError` listing them."""
    swept = swept_columns(table)
    for name in across:
        if name not in swept:
            raise ValueError(
                f"--across {name}: not a swept column of this sweep (swept: "
                f"{', '.join(swept) or 'none'})"
            )
    kept = [name for name in swept if name not in across]
    if kept:
        keys = np.array([[str(v) for v in table[name]] for name in kept]).T
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    else:
        first, inverse = np.zeros(1, np.int64), np.zeros(len(table["point"]), np.int64)
    out = {name: col for name, col in table.items() if name not in across}
    out["point"] = np.asarray(table["point"])[first][inverse.reshape(-1)]
    return out


def mixed_columns(table: dict[str, np.ndarray]) -> tuple[str, ...]:
    """The swept columns that take several values within one point: a search file's
    ``[structure]`` runs every point on every structure, so a point has no one value of them
    and its runs are pooled over them (as ``--across`` does). A sweep's structure points are
    points of their own: none of its columns is mixed."""
    point = np.asarray(table["point"])
    out = []
    for name in swept_columns(table):
        pairs = {(p, str(v)) for p, v in zip(point.tolist(), np.asarray(table[name]).tolist())}
        if len(pairs) > len(set(point.tolist())):
            out.append(name)
    return tuple(out)


def across_columns(
    across: str | Sequence[str], by: str | None, color_by: str | None
) -> tuple[str, ...]:
    """``across`` as a tuple of distinct names (one name alone may be a string); a column
    pooled and also grouped (``by``) or coloured by (``color_by``) is a `ValueError`: a pooled
    column has no value per point."""
    names = (across,) if isinstance(across, str) else tuple(across)
    names = tuple(dict.fromkeys(names))
    for flag, name in (("--by", by), ("--color-by", color_by)):
        if name is not None and name in names:
            raise ValueError(
                f"{flag} {name} and --across {name}: a pooled column has no value per point; "
                f"choose one"
            )
    return names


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


def group_labels(points: Points, by: str, spec=None, flag: str = "--by") -> np.ndarray:
    """The group of every point for ``--by``: the value of the swept column ``by``; for
    ``trigger`` without a trigger axis, the trigger each point ran
    (`masctl.mechanisms.trigger_label` of its ``mechanism`` and the parameters trigger names
    pin, from the sweep file)."""
    if by in points.columns:
        return np.asarray([_short(v) for v in points.columns[by]], dtype=object)
    if by == "trigger" and spec is not None:
        batched = spec.design(points.point).batched
        names = ("mechanism", *mechanisms.fixed_parameters())
        cols = {n: _first_agent(batched, spec.base_params, n, len(points.point)) for n in names}
        return np.asarray(
            [
                mechanisms.trigger_label(code, {n: cols[n][i] for n in names[1:]})
                for i, code in enumerate(cols["mechanism"])
            ],
            dtype=object,
        )
    allowed = ", ".join(points.columns) or "none"
    raise ValueError(
        f"{flag} {by}: not a swept column of this sweep (swept: {allowed})"
        + (f"; {flag} trigger also works from DIR/sweep.toml" if by == "trigger" else "")
    )


def _first_agent(batched, base, name: str, n_points: int) -> np.ndarray:
    """Agent 1's value of a parameter for each point: swept ``(P,)`` / ``(P, M)`` or fixed."""
    if name in batched:
        value = np.asarray(batched[name], np.float64)
        return value if value.ndim == 1 else value[:, 0]
    return np.full(n_points, np.asarray(base[name], np.float64).reshape(-1)[0])


# --- report ---------------------------------------------------------------------------------------


@dataclass
class GroupFront:
    """One group's front (``--by``): the group's value, its points and its front (indices into
    the report's points, the front sorted by x) and its hypervolume against the common
    reference point."""

    name: str
    members: np.ndarray
    front: np.ndarray
    hypervolume: float


@dataclass
class ParetoReport:
    """The outcome of `run_pareto`: aggregated points, the front (indices into them), the
    reference point and the hypervolume, the files written, and with ``by`` the column and one
    `GroupFront` per group."""

    points: Points
    front: np.ndarray
    reference: tuple[float, float]
    hypervolume: float
    front_csv: Path
    figure: Path | None
    notes: list[str]
    by: str | None = None
    groups: list[GroupFront] = field(default_factory=list)


def group_fronts(points: Points, labels: np.ndarray, reference) -> list[GroupFront]:
    """One front per distinct label (trigger names in `masctl.mechanisms.triggers` order, other
    values in order of appearance), each hypervolume against the same ``reference``."""
    order = list(dict.fromkeys(labels.tolist()))
    known = [name for name in mechanisms.triggers() if name in order]
    order = known + [name for name in order if name not in known]
    groups = []
    for name in order:
        members = np.flatnonzero(labels == name)
        front = members[pareto_front(points.x[members], points.y[members])]
        hv = hypervolume(points.x[front], points.y[front], reference)
        groups.append(GroupFront(str(name), members, front, hv))
    return groups


def run_pareto(
    out_dir: str | Path,
    agent: int | str = 1,
    x: str = "triggers",
    y: str = "mae",
    worst_case: bool = False,
    out: str | Path | None = None,
    ref: tuple[float, float] | None = None,
    plot: bool = True,
    by: str | None = None,
    color_by: str | None = None,
    force: bool = False,
    across: str | Sequence[str] = (),
) -> ParetoReport:
    """Aggregate ``DIR/results.csv``, write ``DIR/front.csv`` and the figure (default
    ``DIR/front.png``; with ``out``, the figure there and the table beside it, ``out`` with the
    suffix ``.csv``, so that ``DIR`` is only read), and return the front with its hypervolume
    against ``ref`` (default: `default_reference` of all points).

    ``by`` (e.g. ``"trigger"``) groups the points by a swept column (`group_labels`): one front
    per group, each hypervolume against the same reference point; ``front.csv`` then holds every
    group's front with the ``by`` column naming the group, and the figure draws every front.
    ``color_by`` colours the figure's points by a swept column (as ``by`` names them).

    ``across`` (e.g. ``["network"]``) pools the runs of the values of those swept columns
    (`pooled`): a point is then a setting of the other columns, its x and y the mean (or with
    ``worst_case`` the worst) over seeds and those values, the robust view of a study across
    networks, fault placements or onsets.

    Before any work, the table and the figure are claimed (`output_files`): an existing file
    that is not a front table or figure of masctl pareto is replaced only with ``force``."""
    from masctl.experiments.sweep.parse import load_sweep

    out_dir = Path(out_dir)
    if ref is not None and not all(math.isfinite(r) and r >= 0 for r in ref):
        raise ValueError(
            f"reference point (--ref) {tuple(ref)}: allowed: two finite numbers >= 0 "
            "(triggers, error)"
        )
    across = across_columns(across, by, color_by if plot else None)
    front_csv, figure_file = output_files(out_dir, out, plot, force)
    unverified = check_table(out_dir)
    table = load_results(out_dir / names.RESULTS)
    check_numbers(out_dir / names.RESULTS, table)
    mixed = tuple(name for name in mixed_columns(table) if name not in across)
    for flag, name in (("--by", by), ("--color-by", color_by if plot else None)):
        if name is not None and name in mixed:
            raise ValueError(
                f"{flag} {name}: every point of this search ran on every {name} of its "
                f"[structure], so a point has no one value of it; allowed: a column that is "
                f"not in [structure] (its runs are pooled over {name})"
            )
    across = across + mixed  # a search across structures: a point's runs pooled over them
    if across:
        table = pooled(table, across)
    points = aggregate(table, agent, x, y, worst_case)
    notes = [f"pooled over {', '.join(mixed)}: every point ran on each"] if mixed else []
    notes += [
        f"{points.dropped_runs} diverged run(s) dropped"
        + (f" ({points.dropped_points} point(s) lost)" if points.dropped_points else "")
    ] + ([unverified] if unverified else [])
    if not len(points.x):
        raise ValueError(
            f"{out_dir}: no point left after dropping diverged runs ({points.dropped_runs} of "
            f"{len(table['run'])} runs diverged): there is no front"
        )
    spec = None
    if (out_dir / names.RUN_FILE).exists():
        try:
            spec = load_sweep(out_dir / names.RUN_FILE)
        except (ConfigError, ParameterError) as err:
            hint = folder_hint(out_dir)
            raise type(err)(f"{err}{hint}") from None
        points.labels = paper_labels(spec, points.point, points.columns)
    front = pareto_front(points.x, points.y)
    reference = tuple(ref) if ref is not None else default_reference(points.x, points.y)
    hv = hypervolume(points.x[front], points.y[front], reference)
    groups: list[GroupFront] = []
    written = front
    if by is not None:
        labels = group_labels(points, by, spec)
        points.columns.setdefault(by, labels)  # front.csv names each row's group
        groups = group_fronts(points, labels, reference)
        written = np.concatenate([group.front for group in groups])
    colors = None  # checked before anything is written
    if plot and color_by is not None:
        colors = (color_by, group_labels(points, color_by, spec, "--color-by"))
    view = front_view(agent, worst_case, tuple(across))
    _write_front(front_csv, points, written, x, y, view)
    if plot and out is not None and Path(out).suffix.lower() == ".html":  # masctl[html]
        from masctl.analysis.plots.html import front_page, write_front_html

        xy = (reference[0], reference[1])
        report = ParetoReport(points, front, xy, hv, front_csv, None, notes, by, groups)
        page = front_page(report, table, x, y, agent, worst_case, colors)
        report.figure = write_front_html(Path(out), page)
        return report
    figure = None
    if plot:
        from masctl.analysis import plots

        horizon = spec.scenario.horizon if spec is not None else None
        show_paper = agent in (1, "1") and y == "mae" and horizon == PAPER_HORIZON
        if not show_paper:
            notes.append(
                "paper's Table 2 values not drawn (they are agent 1's MAE over "
                f"T = {PAPER_HORIZON:g} s)"
            )
        elif by is not None:  # far from every simulated point, they would flatten the fronts
            show_paper = False
            notes.append("paper's Table 2 values not drawn with --by (see the plain front)")
        figure = plots.plot_front(
            points,
            front,
            figure_file,
            agent=agent,
            x=x,
            y=y,
            horizon=horizon,
            paper=reported_points() if show_paper else None,
            worst_case=worst_case,
            groups=[(g.name, g.members, g.front) for g in groups] or None,
            by=by,
            color_by=colors,
        )
    reference_xy = (reference[0], reference[1])
    return ParetoReport(points, front, reference_xy, hv, front_csv, figure, notes, by, groups)


def output_files(
    out_dir: Path, out: str | Path | None, plot: bool, force: bool
) -> tuple[Path, Path | None]:
    """The front table and the figure `run_pareto` writes (``DIR/front.csv`` and
    ``DIR/front.png``, or ``out`` and ``out`` with ``.csv``), each claimed with
    `masctl.files.outputs.claim_file`: an existing one is replaced only if masctl pareto wrote it
    (a table `read_front` reads, a figure stamped `FRONT_TITLE`), or with ``force``."""
    from masctl.files.outputs import claim_file, figure_file, figure_of

    flag = "--out" if out else "DIR"
    table = Path(out).with_suffix(".csv") if out else out_dir / names.FRONT_TABLE
    figure = None
    if plot and out is not None and Path(out).suffix.lower() == ".html":  # masctl[html]
        from masctl.analysis.plots.html import claim_page

        figure = claim_page(Path(out), force)
    elif plot:
        from masctl.analysis.plots.front import FRONT_TITLE

        figure = figure_file(Path(out) if out else out_dir / names.FRONT_FIGURE, flag, (".html",))
        claim_file(figure, figure_of(FRONT_TITLE), "a front figure of masctl pareto", force, flag)
    claim_file(table, read_front, "a front table of masctl pareto", force, flag)
    return table, figure


def _write_front(path: Path, points: Points, front: np.ndarray, x: str, y: str, view: str) -> None:
    table = FrontTable(
        points.point[front],
        {name: col[front] for name, col in points.columns.items()},
        x,
        points.x[front],
        y,
        points.y[front],
        points.runs[front],
        view,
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
    """The front as a text table plus its hypervolume line; with ``by``, one table per group
    and a summary of the groups' hypervolumes against the common reference point."""
    p = report.points
    rx, ry = report.reference
    against = f"against the reference point ({x}, {y}) = ({rx:.6g}, {ry:.6g})"
    if not report.groups:
        return "\n".join(
            _table(p, report.front, x, y)
            + [
                f"{len(report.front)} of {len(p.x)} points on the front; hypervolume "
                f"{report.hypervolume:.6g} {against}"
            ]
        )
    lines = []
    for g in report.groups:
        lines += [f"{report.by} = {g.name}: {len(g.front)} of {len(g.members)} points on its front"]
        lines += _table(p, g.front, x, y) + [""]
    lines.append(f"hypervolume per {report.by}, {against} (common to all):")
    width = max(len(g.name) for g in report.groups)
    lines += [f"  {g.name.ljust(width)}  {g.hypervolume:.6g}" for g in report.groups]
    lines.append(f"  {'(all)'.ljust(width)}  {report.hypervolume:.6g}")
    return "\n".join(lines)


def _table(p: Points, rows_of: np.ndarray, x: str, y: str) -> list[str]:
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
        for i in rows_of
    ]
    widths = [
        max(len(h), *(len(r[j]) for r in rows)) if rows else len(h) for j, h in enumerate(head)
    ]
    lines = [
        "  ".join(h.rjust(w) for h, w in zip(head, widths)),
        "  ".join("-" * w for w in widths),
    ]
    return lines + ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]


def _short(value) -> str:
    if isinstance(value, str):
        return value
    return f"{float(value):.4g}"


__all__ = [
    "Points",
    "aggregate",
    "paper_labels",
    "group_labels",
    "group_fronts",
    "GroupFront",
    "ParetoReport",
    "run_pareto",
    "format_front",
    "reported_points",
]
