"""networkx both ways (the optional extra ``masctl[networkx]``; docs/scenarios.md, "networkx").

A mode is a `networkx.DiGraph` whose agents are the nodes ``1 .. M`` (the file's numbering) and
whose leader ``y_d`` is the node named ``"leader"``: an edge ``u -> v`` with the signed
attribute ``weight`` means agent ``v`` receives from ``u`` (a_vu), an edge ``"leader" -> v``
carries ``l_v``. `to_networkx` adds the hierarchy as node attributes (``layer``, ``group``
+1 for X1 / -1 for X2, ``target`` κ_i, ``parent``) and the mode's ``start`` as a graph
attribute; `from_networkx` reads ``weight`` only. Agents named other than ``1 .. M`` (text,
unicode) are numbered in the graph's node order, as `agent_nodes` lists them.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from masctl.base.config import listed
from masctl.model.topology import TopologyError, TopologyMode

LEADER_NODE = "leader"


def _networkx() -> Any:
    try:
        import networkx
    except ImportError:
        raise TopologyError(
            "networkx is not installed; install the extra: pip install 'masctl[networkx]'"
        ) from None
    return networkx


def to_networkx(mode: TopologyMode) -> Any:
    """The `networkx.DiGraph` of ``mode``: nodes ``"leader"``, ``1 .. M`` (in that order),
    edges ``from -> to`` with ``weight``; node attributes ``layer``, ``group``, ``target``,
    ``parent`` (0 for the leader); graph attribute ``start`` (s)."""
    nx = _networkx()
    if not isinstance(mode, TopologyMode):
        raise TopologyError(
            f"to_networkx: {type(mode).__name__}; allowed: a TopologyMode (scenario.topology[k])"
        )
    h = mode.hierarchy()
    graph = nx.DiGraph(start=mode.start)
    graph.add_node(LEADER_NODE, layer=0, group=1, target=1.0, parent=-1)
    for i in range(mode.n_agents):
        parent = int(h.parents[i])
        graph.add_node(
            i + 1,
            layer=int(h.layers[i]),
            group=int(h.signs[i]),
            target=float(h.targets[i]),
            parent=0 if parent < 0 else parent + 1,
        )
    for i, w in enumerate(mode.leader_weights):
        if w != 0:
            graph.add_edge(LEADER_NODE, i + 1, weight=w)
    for i, j, w in mode.edges:
        graph.add_edge(j + 1, i + 1, weight=w)
    return graph


def agent_nodes(graph: Any, leader: Any = LEADER_NODE) -> list[Any]:
    """The nodes of ``graph`` in agent order (agent 1 first): the numbers ``1 .. M`` (or their
    text, as GraphML stores them) by value, any other names in the graph's node order."""
    nodes = [v for v in graph.nodes if v != leader]
    for key in (_number, _text_number):
        numbered = {key(v): v for v in nodes}
        if None not in numbered and set(numbered) == set(range(1, len(nodes) + 1)):
            return [numbered[k] for k in range(1, len(nodes) + 1)]
    return nodes


def _number(v: Any) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) else None


def _text_number(v: Any) -> int | None:
    return int(v) if isinstance(v, str) and v.isascii() and v.isdigit() else None


def from_networkx(
    graph: Any, start: float | None = None, leader: Any = LEADER_NODE
) -> TopologyMode:
    """The `TopologyMode` of a `networkx.DiGraph` (see the module docstring); ``start``:
    default the graph attribute ``start``, else 0. Raises `TopologyError` naming the node or
    edge: an undirected or multi graph, no leader node, an edge into the leader, a missing or
    non-finite or zero ``weight``, a self loop, an agent the leader does not reach."""
    nx = _networkx()
    if not isinstance(graph, nx.DiGraph) or graph.is_multigraph():
        kind = type(graph).__name__
        raise TopologyError(
            f"from_networkx: a {kind}; allowed: a networkx.DiGraph (edge u -> v: v receives u)"
        )
    if leader not in graph:
        raise TopologyError(
            f"from_networkx: no leader node {leader!r}; give the leader's edges as "
            f"{leader!r} -> agent with weight l_i (or name the node with leader=...)"
        )
    if graph.in_degree(leader):
        u = next(iter(graph.predecessors(leader)))
        raise TopologyError(f"from_networkx: edge {u!r} -> {leader!r}: the leader receives nothing")
    nodes = agent_nodes(graph, leader)
    if not nodes:
        raise TopologyError("from_networkx: no agent nodes besides the leader")
    number = {v: k + 1 for k, v in enumerate(nodes)}
    edges: list[tuple[int, int, float]] = []
    leader_edges: list[list[Any]] = []
    for u, v, data in graph.edges(data=True):
        w = _weight(u, v, data)
        if u == v:
            raise TopologyError(f"from_networkx: edge {u!r} -> {v!r}: a self loop is not allowed")
        if u == leader:
            leader_edges.append([number[v], w])
        else:
            edges.append((number[u], number[v], w))
    if start is None:
        start = graph.graph.get("start", 0.0)
    if isinstance(start, bool) or not isinstance(start, numbers.Real) or not math.isfinite(start):
        raise TopologyError(f"from_networkx: start = {start!r}; allowed: a finite number (s)")
    mode = TopologyMode(
        float(start),
        tuple((number_to - 1, number_from - 1, w) for number_from, number_to, w in edges),
        tuple(_leader_weights(leader_edges, len(nodes))),
    )
    try:
        mode.hierarchy()
    except TopologyError as err:
        unreached = _unreached(mode)
        names = listed((repr(nodes[i]) for i in unreached), 10)
        raise TopologyError(f"from_networkx: nodes {names}: {err}") from None
    return mode


def _weight(u: Any, v: Any, data: dict) -> float:
    w: Any = data.get("weight")
    ok = isinstance(w, numbers.Real) and not isinstance(w, bool)
    if not ok or not math.isfinite(w) or w == 0:
        raise TopologyError(
            f"from_networkx: edge {u!r} -> {v!r}: weight {w!r}; allowed: a finite nonzero "
            f"number (cooperative > 0, antagonistic < 0)"
        )
    return float(w)


def _leader_weights(leader_edges: list[list[Any]], m: int) -> list[float]:
    lw = [0.0] * m
    for agent, w in leader_edges:
        lw[agent - 1] = w
    return lw


def _unreached(mode: TopologyMode) -> list[int]:
    """0-based agents with no path from the leader (a BFS over the edges)."""
    children: dict[int, list[int]] = {}
    for i, j, _ in mode.edges:
        children.setdefault(j, []).append(i)
    seen = {i for i, w in enumerate(mode.leader_weights) if w != 0}
    frontier = list(seen)
    while frontier:
        frontier = [i for j in frontier for i in children.get(j, ()) if i not in seen]
        seen.update(frontier)
    return [i for i in range(mode.n_agents) if i not in seen]
