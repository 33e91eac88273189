"""``masctl pareto DIR --out front.html``: the front as one self-contained, offline HTML page
(plotly, the optional extra ``masctl[html]``; docs/sweeps.md, "An interactive front").

The page draws every aggregated point (coloured by ``--color-by``), the front (one per group
of ``--by``), and on hover a point's id, its swept parameters, x and y, its number of seeds and
its run ids. plotly.js is embedded, so the file opens without a network. The rows of front.csv
are embedded too, as JSON in ``<script id="masctl-front">`` (`FrontPage.front_rows`), so a
reader can take the numbers out of the page. An existing file is replaced only when this
command wrote it (its ``<meta name="generator">`` is `GENERATOR`) or with ``--force``.
"""

from __future__ import annotations

import html as html_text
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masctl.analysis.plots.front import LEGEND_VALUES
from masctl.base.atomic import atomic_write

GENERATOR = "masctl pareto"
_META = f'<meta name="generator" content="{GENERATOR}">'
#: Run ids listed per point on hover, at most.
LISTED_RUNS = 12


def _plotly() -> Any:
    try:
        import plotly.graph_objects as go
    except ImportError:
        return None
    return go


def claim_page(path: Path, force: bool) -> Path:
    """Check, before any work, that the page may be written to ``path``: plotly is there, the
    folder exists, and `masctl.files.outputs.claim_file` allows the file (one this command wrote,
    its ``<meta name="generator">``, is replaced). Raises `OutputError`."""
    from masctl.files.outputs import OutputError, claim_file

    if _plotly() is None:
        raise OutputError(f"--out {path}: the HTML front needs plotly: pip install 'masctl[html]'")
    if not path.is_dir() and not path.parent.is_dir():
        raise OutputError(f"--out {path}: the folder {path.parent} does not exist")
    reason = f"was not written by {GENERATOR}"
    allowed = "allowed: a file name ending in .html"
    return claim_file(path, _written_here, GENERATOR, force, reason=reason, allowed=allowed)


def _written_here(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return _META in f.read(4096)
    except OSError:
        return False


def run_ids(table: dict[str, np.ndarray]) -> dict[int, tuple[list[int], list[int]]]:
    """Point id -> (run ids that did not diverge, run ids that diverged), from results.csv."""
    out: dict[int, tuple[list[int], list[int]]] = {}
    for run, point, diverged in zip(table["run"], table["point"], table["diverged"]):
        good, bad = out.setdefault(int(point), ([], []))
        (bad if float(diverged) > 0 else good).append(int(run))
    return out


def _runs_text(ids: tuple[list[int], list[int]]) -> str:
    from masctl.base.config import listed

    good, bad = ids
    text = f"runs {listed(good, LISTED_RUNS)}" if good else "no run kept"
    return text + (f"; diverged: {listed(bad, LISTED_RUNS)}" if bad else "")


def _cell(value: Any) -> Any:
    """A swept value for JSON: a finite float, ``"inf"``-like text, or the text itself."""
    if isinstance(value, str):
        return value
    number = float(value)
    return number if math.isfinite(number) else str(number)


@dataclass
class FrontPage:
    """What the page holds: the plotly figure and the embedded front rows (front.csv's rows:
    point, swept columns, x, y, runs; plus each row's run ids)."""

    figure: Any
    front_rows: list[dict[str, Any]]


def front_page(report, table, x: str, y: str, agent, worst_case: bool, color_by=None):
    """The `FrontPage` of a `masctl.analysis.fronts.ParetoReport` and its results table."""
    go = _plotly()
    points, ids = report.points, run_ids(table)
    names = list(points.columns)

    def hover(i: int) -> str:
        swept = "<br>".join(
            f"{html_text.escape(n)} = {html_text.escape(str(_cell(points.columns[n][i])))}"
            for n in names
        )
        return (
            f"point {int(points.point[i])}<br>{swept}{'<br>' if swept else ''}"
            f"{x} = {points.x[i]:.6g}<br>{y} = {points.y[i]:.6g}<br>"
            f"seeds: {int(points.runs[i])} ({_runs_text(ids.get(int(points.point[i]), ([], [])))})"
        )

    texts = [hover(i) for i in range(len(points.x))]
    fig = go.Figure()
    template = "%{text}<extra></extra>"
    if color_by is None:
        fig.add_trace(_points(go, points, np.arange(len(points.x)), texts, "points", "#9a9a9a"))
    else:
        column, labels = color_by
        values = list(dict.fromkeys(labels.tolist()))
        numeric = _numbers(values)
        if numeric is not None and len(values) > LEGEND_VALUES:
            shown = np.array([numeric[values.index(v)] for v in labels.tolist()])
            trace = _points(go, points, np.arange(len(points.x)), texts, "points", None)
            trace.marker.update(color=shown, colorscale="Viridis", showscale=True)
            trace.marker.colorbar = {"title": {"text": column}}
            fig.add_trace(trace)
        else:
            for value in values:
                chosen = np.flatnonzero(labels == value)
                fig.add_trace(_points(go, points, chosen, texts, f"{column} = {value}", None))
    fronts = [(f"front: {report.by} = {g.name}", g.front) for g in report.groups]
    for label, rows in fronts or [("front", report.front)]:
        fig.add_trace(
            go.Scatter(
                x=points.x[rows].tolist(),
                y=points.y[rows].tolist(),
                mode="lines+markers",
                name=label,
                text=[texts[i] for i in rows],
                hovertemplate=template,
                line={"width": 2},
                marker={"size": 8},
            )
        )
    rx, ry = report.reference
    view = f"agent {agent}, {'worst case' if worst_case else 'mean'} over seeds"
    fig.update_layout(
        title={
            "text": f"Communication-accuracy front ({view}); hypervolume "
            f"{report.hypervolume:.6g} against ({rx:.6g}, {ry:.6g})"
        },
        xaxis_title=f"{x} (control updates{', summed over the agents' if agent == 'all' else ''})",
        yaxis_title=f"{y}{' (mean over the agents)' if agent == 'all' else ''}",
        hovermode="closest",
        template="plotly_white",
    )
    written = np.concatenate([g.front for g in report.groups]) if report.groups else report.front
    rows = [
        {
            "point": int(points.point[i]),
            **{n: _cell(points.columns[n][i]) for n in names},
            x: float(points.x[i]),
            y: float(points.y[i]),
            "runs": int(points.runs[i]),
            "run_ids": ids.get(int(points.point[i]), ([], []))[0],
        }
        for i in written
    ]
    return FrontPage(fig, rows)


def _points(go, points, chosen, texts, name: str, color: str | None):
    return go.Scatter(
        x=points.x[chosen].tolist(),
        y=points.y[chosen].tolist(),
        mode="markers",
        name=name,
        text=[texts[i] for i in chosen],
        hovertemplate="%{text}<extra></extra>",
        marker={"size": 6, "opacity": 0.7, **({"color": color} if color else {})},
    )


def _numbers(values: list[Any]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        return None


def write_front_html(path: Path, page: FrontPage) -> Path:
    """Write ``page`` as one self-contained HTML file (atomically)."""
    text = page.figure.to_html(include_plotlyjs=True, full_html=True)
    data = json.dumps(page.front_rows, allow_nan=False).replace("</", "<\\/")
    text = text.replace("<head>", f"<head>\n    {_META}\n    <title>masctl front</title>", 1)
    embedded = f'<script type="application/json" id="masctl-front">{data}</script>\n'
    text = text.replace("</body>", embedded + "</body>", 1)
    atomic_write(path, text)
    return path


def embedded_rows(path: Path) -> list[dict[str, Any]]:
    """The front rows embedded in a page `write_front_html` wrote."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.index('<script type="application/json" id="masctl-front">')
    body = text[text.index(">", start) + 1 : text.index("</script>", start)]
    return json.loads(body.replace("<\\/", "</"))
