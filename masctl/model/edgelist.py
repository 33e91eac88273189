"""Topology modes as the scenario file writes them: 1-based ``[from, to, weight]`` edges and
``[agent, l_i]`` leader edges (docs/scenarios.md), beside `TopologyMode`'s 0-based ``(to, from,
weight)``.

`mode_from_edges` runs the scenario file's own checks (agent range, self loops, duplicates,
finite nonzero weights), so a mode built here is refused exactly where the same edges in a file
would be, with the same message; `file_edges` is its inverse. `edges_csv_text` writes the
``edges_csv`` format (header ``from,to,weight``, weights with ``repr``: the same bits back).
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from masctl.model.topology import TopologyMode

EdgeRows = list[list[Any]]


def _plain(value: Any) -> Any:
    """A row as the file reader sees it: a list, NumPy scalars as Python numbers."""
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    return value


def _agent_numbers(rows: Iterable[Any], columns: int) -> list[int]:
    found = []
    for row in rows:
        if isinstance(row, list):
            for v in row[:columns]:
                if isinstance(v, int) and not isinstance(v, bool):
                    found.append(v)
    return found


def mode_from_edges(
    start: float,
    edges: Sequence[Sequence[Any]],
    leader_edges: Sequence[Sequence[Any]],
    agents: int | None = None,
    source: str = "TopologyMode.from_edges",
) -> TopologyMode:
    """A mode from the file's convention: ``edges = [[from, to, weight], ...]`` (agent ``to``
    receives from agent ``from``, 1-based) and ``leader_edges = [[agent, l_i], ...]``;
    ``agents``: M (default: the largest agent number named). Raises `ScenarioFileError`
    naming the entry (``edges[2]: agent 9 does not exist; allowed: 1..3``)."""
    from masctl.model.scenario_file import ScenarioFileError, _Reader

    for key, rows in (("edges", edges), ("leader_edges", leader_edges)):
        if isinstance(rows, str | bytes) or not isinstance(rows, Sequence | np.ndarray):
            raise ScenarioFileError(f"{source}: {key}: {rows!r}; allowed: a list of rows")
    edge_rows, leader_rows = _plain(list(edges)), _plain(list(leader_edges))
    reader = _Reader(source, Path("."), "")
    if agents is None:
        named = _agent_numbers(edge_rows, 2) + _agent_numbers(leader_rows, 1)
        agents = max(named, default=0)
    reader.M = reader.integer("agents", agents, 1)
    if reader.M > len(edge_rows) + len(leader_rows):  # before [0.0] * M: M may be huge
        reader.fail(
            "agents",
            f"{reader.M} agents but {len(edge_rows) + len(leader_rows)} edges and leader edges: "
            f"some agents receive nothing and cannot be reached from the leader (Assumption 1)",
        )
    reader.n = 2
    if not isinstance(start, numbers.Real) or isinstance(start, bool):
        raise ScenarioFileError(f"{source}: start: {start!r}; allowed: a finite number (s)")
    start = reader.number("start", float(start))
    mode = reader.mode("mode", {"edges": edge_rows, "leader_edges": leader_rows}, start)
    return mode


def file_edges(mode: TopologyMode) -> tuple[EdgeRows, EdgeRows]:
    """``(edges, leader_edges)`` of ``mode`` in the file's convention (1-based ``[from, to,
    weight]`` and ``[agent, l_i]``): `mode_from_edges` of them is ``mode`` again."""
    edges = [[j + 1, i + 1, w] for i, j, w in mode.edges]
    leader = [[i + 1, w] for i, w in enumerate(mode.leader_weights) if w != 0]
    return edges, leader


def edges_csv_text(mode: TopologyMode) -> str:
    """The ``edges_csv`` file of ``mode``'s agent-to-agent edges (its leader edges stay in the
    scenario file's ``leader_edges``): header ``from,to,weight``, one row per edge."""
    edges, _ = file_edges(mode)
    return "from,to,weight\n" + "".join(f"{j},{i},{w!r}\n" for j, i, w in edges)
