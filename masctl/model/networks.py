"""Generators of the signed networks people study (docs/scenarios.md), host side, pure NumPy.

Each generator returns one `masctl.model.topology.TopologyMode` (agents 0-based inside, 1-based in
messages): a ring, a chain, a star, a random signed tree, a random signed digraph; `with_camps`
re-signs any of them as a structurally balanced graph with given camps. Every generated mode
satisfies Assumption 1 (the leader reaches every agent) by construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from masctl.base.config import listed, shown_value
from masctl.base.registry import Registry
from masctl.model.topology import TopologyError, TopologyMode, agent_count, off_tree_edges

#: The most random edges `digraph` adds (``extra_edges``): about 7 s of rejection sampling.
MAX_EXTRA_EDGES = 1_000_000


def _count(n_agents: object) -> int:
    return agent_count(n_agents, "agents", TopologyError)


def chain(n_agents: int, weight: float = 1.0, start: float = 0.0) -> TopologyMode:
    """Leader -> 1 -> 2 -> ... -> M, every weight ``weight`` (M layers)."""
    m = _count(n_agents)
    edges = tuple((i, i - 1, weight) for i in range(1, m))
    return TopologyMode(start, edges, (weight,) + (0.0,) * (m - 1))


def ring(n_agents: int, weight: float = 1.0, start: float = 0.0) -> TopologyMode:
    """A directed ring 1 -> 2 -> ... -> M -> 1, the leader feeding agent 1."""
    m = _count(n_agents)
    closing = ((0, m - 1, weight),) if m > 2 else ()
    return TopologyMode(start, chain(m, weight).edges + closing, (weight,) + (0.0,) * (m - 1))


def star(n_agents: int, weight: float = 1.0, start: float = 0.0) -> TopologyMode:
    """The leader feeds agent 1, agent 1 feeds every other agent (2 layers)."""
    m = _count(n_agents)
    edges = tuple((i, 0, weight) for i in range(1, m))
    return TopologyMode(start, edges, (weight,) + (0.0,) * (m - 1))


def _random_weights(rng: np.random.Generator, size: int, mixed: bool) -> np.ndarray:
    """Random signs times magnitudes ``{1, 2, 3}`` (``mixed``) or 1. The magnitudes are drawn in
    both cases, so that a seed gives the same signs either way."""
    magnitudes = rng.choice([1.0, 2.0, 3.0], size=size)
    signs = rng.choice([-1.0, 1.0], size=size)
    return (magnitudes if mixed else 1.0) * signs


def tree(n_agents: int, seed: int, start: float = 0.0, mixed: bool = False) -> TopologyMode:
    """A random signed spanning tree rooted at the leader: each agent, in a random order,
    attaches to the leader or to an earlier agent; weights ``±1`` (``mixed``: ``±{1, 2, 3}``,
    whose products down the tree make target gains κ_i far from ±1)."""
    return digraph(n_agents, seed, 0, start, mixed)


def digraph(
    n_agents: int, seed: int, extra_edges: int, start: float = 0.0, mixed: bool = False
) -> TopologyMode:
    """`tree` plus ``extra_edges`` random agent-to-agent edges (weights as `tree`'s); extra
    edges never remove a path, so Assumption 1 holds. Deterministic per ``seed``; the signs of a
    seed are the same with and without ``mixed``."""
    m = _count(n_agents)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise TopologyError(f"seed = {shown_value(seed)}: allowed: an integer >= 0")
    rng = np.random.default_rng(seed)
    order = rng.permutation(m)
    tree_w = _random_weights(rng, m, mixed)
    attach = rng.integers(0, np.arange(1, m + 1))  # 0 = leader, r > 0 = agent order[r - 1]
    lw = np.zeros(m)
    edges: dict[tuple[int, int], float] = {}
    for k, i in enumerate(order):
        if attach[k] == 0:
            lw[i] = tree_w[k]
        else:
            edges[(int(i), int(order[attach[k] - 1]))] = float(tree_w[k])
    free = min(m * (m - 1) - len(edges), MAX_EXTRA_EDGES)
    if (
        isinstance(extra_edges, bool)
        or not isinstance(extra_edges, int | np.integer)
        or not 0 <= extra_edges <= free
    ):
        raise TopologyError(f"extra_edges = {extra_edges!r}: allowed: an integer 0 .. {free:,}")
    weights = _random_weights(rng, int(extra_edges), mixed)
    added = 0
    while added < extra_edges:  # rejection sampling: the free pairs are never listed (M² of them)
        i, j = (int(x) for x in rng.integers(0, m, size=2))
        if i != j and (i, j) not in edges:
            edges[(i, j)] = float(weights[added])
            added += 1
    return TopologyMode(start, tuple((i, j, w) for (i, j), w in edges.items()), tuple(lw))


def camp_signs(camps: Sequence[Sequence[int]], n_agents: int) -> np.ndarray:
    """+1 for the agents of the first camp, -1 for the second's (1-based agent numbers in,
    every agent in exactly one camp)."""
    if len(camps) != 2 or not all(isinstance(camp, list | tuple) for camp in camps):
        raise TopologyError(f"camps: {shown_value(camps)}; allowed: two lists of agents")
    signs = np.zeros(n_agents, dtype=np.int64)
    for sign, camp in zip((1, -1), camps):
        for agent in camp:
            if isinstance(agent, bool) or not isinstance(agent, int) or not 1 <= agent <= n_agents:
                raise TopologyError(f"camps: agent {agent!r}; allowed: 1..{n_agents}")
            if signs[agent - 1]:
                raise TopologyError(f"camps: agent {agent} is in both camps or listed twice")
            signs[agent - 1] = sign
    missing = np.flatnonzero(signs == 0)
    if missing.size:
        shown = listed(int(i) + 1 for i in missing)
        raise TopologyError(f"camps: agents {shown} are in no camp; every agent needs one")
    return signs


def with_camps(mode: TopologyMode, signs: np.ndarray) -> TopologyMode:
    """``mode`` re-signed as a structurally balanced graph: an edge keeps its magnitude, positive
    inside a camp and negative across (``a_ij = |a_ij| s_i s_j``), a leader weight is
    ``|l_i| s_i``; the hierarchy's groups are then exactly the camps."""
    edges = tuple((i, j, abs(w) * float(signs[i] * signs[j])) for i, j, w in mode.edges)
    lw = tuple(abs(w) * float(signs[i]) for i, w in enumerate(mode.leader_weights))
    return TopologyMode(mode.start, edges, lw)


def with_magnitude(mode: TopologyMode, weight: float) -> TopologyMode:
    """``mode`` with every edge and leader weight of magnitude ``weight``, signs kept (so that
    every target gain κ_i = ±weight^layer; with 1, every agent tracks ±y_d)."""
    edges = tuple((i, j, math.copysign(weight, w)) for i, j, w in mode.edges)
    lw = tuple(math.copysign(weight, w) if w else 0.0 for w in mode.leader_weights)
    return TopologyMode(mode.start, edges, lw)


def balance(mode: TopologyMode) -> np.ndarray | None:
    """The camp signs (+1 / -1 per agent) under which every edge of ``mode`` is positive inside
    a camp and negative across, the leader counted as a node of the +1 camp (a leader weight
    ``l_i`` is an edge from it); None when the signed graph is not structurally balanced. An
    agent not linked to the leader through any edge starts its own component at +1."""
    m = mode.n_agents
    links: list[list[tuple[int, float]]] = [[] for _ in range(m + 1)]  # node m: the leader
    edges = list(mode.edges) + [(i, m, w) for i, w in enumerate(mode.leader_weights) if w != 0]
    for i, j, w in edges:
        links[i].append((j, w))
        links[j].append((i, w))
    signs = np.zeros(m + 1, dtype=np.int64)
    for root in [m, *range(m)]:
        if signs[root]:
            continue
        signs[root] = 1
        stack = [root]
        while stack:
            i = stack.pop()
            for j, w in links[i]:
                want = signs[i] * (1 if w > 0 else -1)
                if not signs[j]:
                    signs[j] = want
                    stack.append(j)
                elif signs[j] != want:
                    return None
    return signs[:m]


def random_signed_topology(n_agents: int, seed: int, extra_edges: int = 0) -> TopologyMode:
    """Random reachable signed mode starting at t = 0, deterministic per ``seed`` (`digraph`)."""
    return digraph(n_agents, seed, extra_edges)


def summary(modes: Sequence[TopologyMode]) -> list[dict]:
    """Per mode, what the hierarchical algorithm makes of it (1-based agents, JSON-friendly):
    start, edge count, layers, parent / gain a_i / group sign s_i / target κ_i per agent
    (parent 0 = the leader), the camps X1 and X2, and whether the signed graph is
    structurally balanced."""
    out = []
    for mode in modes:
        h = mode.hierarchy()
        x1, x2 = h.groups
        unused = off_tree_edges(mode)
        magnitudes = np.abs(h.targets)
        out.append(
            {
                "start": mode.start,
                "edges": len(mode.edges),
                "leader_edges": int(np.count_nonzero(mode.leader_weights)),
                "layers": int(h.layers.max()),
                "agents_per_layer": np.bincount(h.layers)[1:].tolist(),
                "layer": h.layers.tolist(),
                "parent": [int(p) + 1 for p in h.parents],  # LEADER = -1 -> 0
                "gain": h.gains.tolist(),
                "sign": h.signs.tolist(),
                "target": h.targets.tolist(),
                "X1": [i + 1 for i in x1],
                "X2": [i + 1 for i in x2],
                "structurally_balanced": balance(mode) is not None,
                "target_range": [float(magnitudes.min()), float(magnitudes.max())],
                # [from, to, weight], 1-based, as a scenario file's edges
                "unused_edges": [[j + 1, i + 1, w] for i, j, w in unused],
            }
        )
    return out


#: The generators that draw at random, from a ``seed`` (the others take none).
RANDOM_KINDS = ("tree", "digraph")

#: The generators by kind (the ``generate`` key of a scenario file's mode).
KINDS: Registry = Registry(
    "generate", [(f.__name__, f) for f in (ring, chain, star, tree, digraph)]
)
