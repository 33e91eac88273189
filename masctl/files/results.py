"""The CSV tables masctl writes and reads, in one place: sweep results, fronts, tuning histories
and reproduction tables. Every file is written atomically (a reader sees the old file or the
whole new one).

Per-agent metric columns are ``{metric}_{agent}`` with agents numbered from 1, in the order of
`masctl.model.metrics.METRIC_NAMES`; a results table is ``run, point, seed``, the swept columns,
those metric columns and ``diverged`` (docs/sweeps.md, "Results").
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.atomic import ENCODING, atomic_write
from masctl.base.config import ConfigError
from masctl.base.config import shown_value as shown
from masctl.model.metrics import ACCURACY, COMMUNICATION, METRIC_NAMES


class TableError(ConfigError):
    """A results, front or history table that masctl cannot read as one (exit status 2)."""


def check_numbers(path: Path, table: Mapping[str, Any]) -> None:
    """Refuse a results table whose ids, metrics or divergence flags are not all numbers,
    naming the first bad cell (line and column); ``table`` maps each column to its cells."""
    numeric = {"run", "point", "seed", "diverged"}
    for name, column in table.items():
        column = np.asarray(column)
        if column.dtype != object:
            continue
        if name not in numeric and name.rpartition("_")[0] not in METRIC_NAMES:
            continue
        for i, cell in enumerate(column):
            try:
                float(cell)
            except (TypeError, ValueError):
                raise TableError(
                    f"{path}: line {i + 2}, column {name}: {shown(cell)} is not a number: the "
                    f"table is damaged; write it again from its parts (masctl sweep --merge DIR, "
                    f"or masctl search FILE --out DIR --resume)"
                ) from None


def csv_text(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A header and rows of strings as CSV text (``\\n`` line ends)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(head)
    writer.writerows(rows)
    return buf.getvalue()


def write_csv(path: str | os.PathLike, head: Sequence[str], rows: Sequence[Sequence[str]]) -> Path:
    """`csv_text`, written atomically; returns the path."""
    atomic_write(path, csv_text(head, rows))
    return Path(path)


def cell(value: Any, digits: int | None = None) -> str:
    """One CSV cell: ``None`` is empty, a bool ``yes`` / ``no``, a float in full precision
    (``repr``) or with ``digits`` significant digits, anything else ``str``."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return "nan"
        return f"{float(value):.{digits}g}" if digits else repr(float(value))
    return str(value)


def write_records(
    path: str | os.PathLike, records: Sequence[Mapping[str, Any]], digits: int | None = None
) -> Path:
    """Rows of dicts with the same keys as CSV (`cell` for each value); an empty list writes an
    empty file."""
    if not records:
        atomic_write(path, "")
        return Path(path)
    head = list(records[0])
    return write_csv(path, head, [[cell(r[k], digits) for k in head] for r in records])


def read_csv(path: str | os.PathLike, comments: bool = False) -> tuple[list[str], list[list[str]]]:
    """Header and rows (strings) of a CSV file; with ``comments``, lines starting with ``#``
    are skipped. `TableError` naming an empty file."""
    with open(path, newline="", encoding=ENCODING) as f:
        lines = (line for line in f if not line.startswith("#")) if comments else f
        reader = csv.reader(lines)
        head = next(reader, None)
        if head is None:
            raise TableError(f"{path}: empty file (no header line)")
        return head, list(reader)


# --- sweep results ------------------------------------------------------------------------------

#: Column names of earlier versions, read as today's: the update count was ``updates`` in
#: tables for people (``triggers`` everywhere now).
OLD_NAMES = {"updates": "triggers"}


def current_name(column: str) -> str:
    """``column`` under today's name (`OLD_NAMES`, also per agent: ``updates_2`` ->
    ``triggers_2``)."""
    base, sep, agent = column.rpartition("_")
    if sep and agent.isdigit() and base in OLD_NAMES:
        return f"{OLD_NAMES[base]}_{agent}"
    return OLD_NAMES.get(column, column)


def metric_column(metric: str, agent: int) -> str:
    """Column of one agent's metric (agents from 1), e.g. ``triggers_1``."""
    return f"{metric}_{agent}"


def metric_columns(n_agents: int) -> list[str]:
    """Every per-agent metric column, metric-major."""
    return [metric_column(m, i) for m in METRIC_NAMES for i in range(1, n_agents + 1)]


def results_header(swept: Sequence[str], n_agents: int) -> list[str]:
    """Columns of a results table: ids, swept columns, per-agent metrics, diverged."""
    return ["run", "point", "seed", *swept, *metric_columns(n_agents), "diverged"]


def result_rows(
    run: np.ndarray,
    point: np.ndarray,
    seed: np.ndarray,
    swept: Sequence[str],
    columns: Mapping[str, np.ndarray],
    metrics: Mapping[str, np.ndarray],
    n_agents: int,
) -> list[list[str]]:
    """Rows of `results_header`: swept values in full precision, metrics with 9 significant
    digits (exact for float32), ``diverged`` as 0 / 1."""
    rows = []
    for r in range(len(run)):
        row = [str(int(run[r])), str(int(point[r])), str(int(seed[r]))]
        row += [_swept_text(columns[name][r]) for name in swept]
        for m in METRIC_NAMES:
            row += [f"{float(metrics[m][r, i]):.9g}" for i in range(n_agents)]
        row.append("1" if bool(metrics["diverged"][r]) else "0")
        rows.append(row)
    return rows


def _swept_text(value: Any) -> str:
    return value if isinstance(value, str) else repr(float(value))


def load_results(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A results table (``DIR/results.csv``, or the file itself) as columns: numbers as float
    arrays, text columns (``trigger``) as object arrays."""
    from masctl.files.store.names import RESULTS

    path = Path(path)
    path = path / RESULTS if path.is_dir() else path
    head, rows = read_csv(path)
    bad = next((i for i, row in enumerate(rows) if len(row) != len(head)), None)
    if bad is not None:
        raise TableError(
            f"{path}: line {bad + 2} has {len(rows[bad])} cells, the header {len(head)}: the "
            f"table is damaged (merge the sweep again: masctl sweep --merge DIR)"
        )
    return table_from_rows([current_name(c) for c in head], rows)


def table_from_rows(head: Sequence[str], rows: Sequence[Sequence[str]]) -> dict[str, np.ndarray]:
    """Rows of strings as `load_results` reads them: numbers as float arrays, text columns as
    object arrays (each cell converts on its own, so tables of consecutive rows concatenate)."""
    table = {}
    for j, name in enumerate(head):
        col = [row[j] for row in rows]
        try:
            table[name] = np.asarray(col, dtype=np.float64)
        except ValueError:
            table[name] = np.asarray(col, dtype=object)
    return table


def swept_columns(table: Mapping[str, Any]) -> list[str]:
    """The columns of a results table besides the run's ids, its metrics and ``diverged``: what
    was swept (and a search's ``generation``), in table order."""
    skip = {"run", "point", "seed", "diverged", *metric_columns(n_agents_of(table))}
    return [name for name in table if name not in skip]


def n_agents_of(table: Mapping[str, Any]) -> int:
    """How many agents a results table has (its ``mae_i`` columns)."""
    return sum(1 for i in range(1, len(table) + 1) if metric_column("mae", i) in table)


# --- fronts -------------------------------------------------------------------------------------

#: The agent view of a default ``front.csv`` (no comment line) and the comment of any other.
DEFAULT_VIEW = "agent = 1, mean over seeds"
VIEW_PREFIX = "# view: "


@dataclass
class FrontTable:
    """The rows of a ``front.csv``: point ids, swept columns, the two objectives and how many
    runs each point aggregates."""

    point: np.ndarray
    columns: dict[str, np.ndarray]
    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    runs: np.ndarray
    view: str = DEFAULT_VIEW


def write_front(path: str | os.PathLike, front: FrontTable) -> Path:
    """``front.csv``: ``point``, the swept columns, x, y (9 significant digits), ``runs``; a
    view other than the default (agent 1, mean over seeds) is named on a first comment line,
    ``# view: agent = all, mean over seeds`` (`front_view`), so the file says what it holds."""
    names = list(front.columns)
    rows = []
    for i in range(len(front.point)):
        cells = [str(int(front.point[i]))]
        cells += [str(front.columns[n][i]) for n in names]
        cells += [f"{front.x[i]:.9g}", f"{front.y[i]:.9g}", str(int(front.runs[i]))]
        rows.append(cells)
    text = csv_text(["point", *names, front.x_name, front.y_name, "runs"], rows)
    if front.view != DEFAULT_VIEW:
        text = f"{VIEW_PREFIX}{front.view}\n{text}"
    atomic_write(path, text)
    return Path(path)


def front_view(agent: int | str = 1, worst_case: bool = False, across: tuple = ()) -> str:
    """What a front's x and y are taken over: ``agent = 1`` .. ``agent = M`` or ``agent = all``
    (triggers summed, MAE averaged over the agents), and the mean or the worst case over seeds
    (and over the values of the ``across`` columns)."""
    over = "seeds" + "".join(f" and {name}" for name in across)
    return f"agent = {agent}, " + (f"worst case over {over}" if worst_case else f"mean over {over}")


def read_front(path: str | os.PathLike) -> FrontTable:
    """A ``front.csv`` written by `write_front`; raises `TableError` naming the file when it is
    not one (no objective columns, or numbers that do not parse)."""
    view = DEFAULT_VIEW
    with open(path, newline="", encoding=ENCODING) as f:
        first = f.readline()
    if first.startswith(VIEW_PREFIX):
        view = first[len(VIEW_PREFIX) :].strip()
    head, rows = read_csv(path, comments=True)
    head = [current_name(c) for c in head]
    x_name = next((c for c in head if c in COMMUNICATION), None)
    y_name = next((c for c in head if c in ACCURACY), None)
    if head[:1] != ["point"] or head[-1:] != ["runs"] or x_name is None or y_name is None:
        raise TableError(
            f"{path}: not a front.csv of masctl pareto (columns {head}; expected point, the "
            f"swept columns, one of {COMMUNICATION}, one of {ACCURACY}, runs)"
        )
    cols = {name: [row[j] for row in rows] for j, name in enumerate(head)}
    try:
        numbers = {k: np.asarray(cols[k], np.float64) for k in ("point", x_name, y_name, "runs")}
    except ValueError as err:
        raise TableError(f"{path}: {err}") from None
    swept = {k: np.asarray(v, dtype=object) for k, v in cols.items() if k in head[1:-3]}
    return FrontTable(
        numbers["point"].astype(np.int64),
        swept,
        x_name,
        numbers[x_name],
        y_name,
        numbers[y_name],
        numbers["runs"].astype(np.int64),
        view,
    )
