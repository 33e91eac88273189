"""Results as pandas DataFrames: `load_results` for sweep, search and tune folders, and the
frames of `masctl.engine.runner.RunResult` and `masctl.engine.runner.BatchResult` (docs/sweeps.md,
"Results in pandas").

pandas is an optional dependency (``pip install "masctl[frames]"``); every function here says
how to install it when it is missing. The wide frame of a sweep or search folder is
``DIR/results.csv`` as written: ``run, point, seed``, the swept columns (and ``generation`` for
a search), ``{metric}_{agent}`` per agent, ``diverged``. The tidy (``long=True``) frame has one
row per run and agent: the run's columns, ``agent`` (from 1), then one column per metric of
`masctl.model.metrics.METRIC_NAMES` (``mae``, ``mae_true``, ``triggers``, ...).
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.atomic import ENCODING
from masctl.base.config import listed, shown_value
from masctl.files.results import TableError, check_numbers, current_name
from masctl.files.store import names
from masctl.files.store.folder import check_table

INSTALL = 'pip install "masctl[frames]"  (or: pip install pandas)'


def pandas():
    """The pandas module, or ImportError saying how to install it."""
    try:
        import pandas as pd
    except ImportError as err:
        raise ImportError(f"masctl's DataFrames need pandas: {INSTALL}") from err
    return pd


def _metric_names() -> tuple[str, ...]:
    from masctl.model.metrics import METRIC_NAMES

    return METRIC_NAMES


def load_results(path: str | os.PathLike, long: bool = False) -> Any:
    """The results of a masctl output folder as a pandas DataFrame.

    * a sweep or search folder (``DIR/results.csv``): one row per run, as the file has it;
      with ``long``, one row per run and agent (columns ``agent``, ``mae``, ``triggers``, ...);
    * a tune folder (``DIR/history.csv``): one row per step and λ, as the file has it (its
      ``mae`` and ``triggers`` are already over the tuning agents); with ``long``, the same
      rows with ``agent`` naming that agent set (from ``DIR/tuned.json``).

    ``path`` may also be the CSV file itself. Columns of earlier versions are renamed to
    today's (``updates`` -> ``triggers``). A run's ``results.csv`` is read only if it is the
    table its run merged (`masctl.files.store.folder.check_table`: the sha256 its manifest records,
    or without one, the table its verified parts merge to); otherwise the `StoreError` says how to
    write it again."""
    pd = pandas()
    if not isinstance(path, str | os.PathLike):
        raise TableError(
            f"load_results: path = {shown_value(path)}: allowed: a folder or a CSV file's path"
        )
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    file = path
    if path.is_dir():
        found = (path / n for n in (names.RESULTS, names.HISTORY) if (path / n).exists())
        file = next(found, path)
    if file.name == names.RESULTS and (file.exists() or file.is_symlink()):
        note = check_table(folder)  # refuses a folder or a device in its place too
        if note:
            warnings.warn(note.removeprefix("note: "), stacklevel=2)
    if not file.is_file():
        raise TableError(
            f"{path}: no {names.RESULTS} (a sweep or search folder) or {names.HISTORY} (a tune "
            f"folder)"
        )
    try:
        frame = pd.read_csv(file, comment="#", keep_default_na=True, encoding=ENCODING)
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        reason = " ".join(str(err).split())[:200]  # pandas' text may span lines
        raise TableError(f"{file}: not a table masctl can read ({reason})") from None
    frame = frame.rename(columns={c: current_name(c) for c in frame.columns})
    if file.name == names.HISTORY:
        return _tune_long(frame, folder) if long else frame
    check_numbers(file, {c: frame[c].to_numpy() for c in frame.columns})
    return wide_to_long(frame, file) if long else frame


def wide_to_long(frame: Any, source: str | os.PathLike = "the frame") -> Any:
    """A wide results frame (``{metric}_{agent}`` columns) as one row per run and agent: the
    run's columns, ``agent``, the metrics, ``diverged``; rows run-major, agents in order. A
    frame without every metric of every agent is refused, naming ``source``."""
    pd = pandas()
    metrics = _metric_names()
    agents = sorted(int(h[1]) for c in frame.columns if (h := re.fullmatch(r"mae_(\d+)", c)))
    per_agent = {f"{m}_{i}" for m in metrics for i in agents}
    missing = sorted(per_agent - set(frame.columns))
    if missing or not agents:
        raise TableError(
            f"{source}: not a results table: {'no mae_1' if not agents else 'no column '}"
            f"{listed(missing)} (a results table has a column {{metric}}_{{agent}} for every "
            f"metric {', '.join(metrics)} and agent)"
        )
    ids = [c for c in frame.columns if c not in per_agent and c != "diverged"]
    parts = []
    for i in agents:
        part = frame[ids].copy()
        part["agent"] = i
        for m in metrics:
            part[m] = frame[f"{m}_{i}"].to_numpy()
        if "diverged" in frame:
            part["diverged"] = frame["diverged"].to_numpy()
        parts.append(part)
    out = pd.concat(parts, ignore_index=False)
    out["_row"] = out.index
    out = out.sort_values(["_row", "agent"], kind="stable").drop(columns="_row")
    return out.reset_index(drop=True)


def _tune_long(frame: Any, folder: Path) -> Any:
    import json

    agents = "?"
    doc = folder / names.TUNED
    if doc.exists():
        record = json.loads(doc.read_text(encoding=ENCODING))
        agents = ",".join(str(a) for a in record.get("agents", [])) or "?"
    out = frame.copy()
    out.insert(2, "agent", agents)
    return out


def batch_frame(result: Any) -> Any:
    """`masctl.engine.runner.BatchResult.to_dataframe`: one row per run and agent, columns ``run``,
    ``agent`` (from 1), the metrics, ``diverged``."""
    pd = pandas()
    metrics = {k: np.asarray(v) for k, v in result.metrics.items()}
    B, M = metrics["mae"].shape
    data: dict[str, Any] = {
        "run": np.repeat(np.arange(B), M),
        "agent": np.tile(np.arange(1, M + 1), B),
    }
    for name in _metric_names():
        data[name] = metrics[name].reshape(-1)
    data["diverged"] = np.repeat(metrics["diverged"].astype(bool), M)
    return pd.DataFrame(data)


def trajectory_frame(result: Any) -> Any:
    """`masctl.engine.runner.RunResult.to_dataframe`: the recorded signals indexed by time ``t``
    [s], one column per signal and agent (``y_1``), per state as well for state vectors (``z_2_1``:
    state 2 of agent 1)."""
    pd = pandas()
    if not result.trajectory:
        raise ValueError(
            "this run recorded no signals: simulate(..., record=('y', 'tau1', ...)); the "
            "recordable ones are masctl.RECORDABLE; the metrics are in .agents()"
        )
    columns: dict[str, np.ndarray] = {}
    for name, values in result.trajectory.items():
        values = np.asarray(values)
        if values.ndim == 2:  # (steps, M)
            for i in range(values.shape[1]):
                columns[f"{name}_{i + 1}"] = values[:, i]
        else:  # (steps, n, M): state k of agent i
            for k in range(values.shape[1]):
                for i in range(values.shape[2]):
                    columns[f"{name}_{k + 1}_{i + 1}"] = values[:, k, i]
    index = pd.Index(np.asarray(result.time), name="t")
    return pd.DataFrame(columns, index=index)


__all__ = ["load_results", "wide_to_long", "batch_frame", "trajectory_frame", "pandas", "INSTALL"]
