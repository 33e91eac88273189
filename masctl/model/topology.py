"""Signed topologies and the hierarchical algorithm (docs/model.md §2), host side, pure NumPy.

A topology mode is a signed adjacency ``A = [a_ij]`` (agent ``i`` receives from agent ``j``) plus
leader weights ``l`` (agent ``i`` receives the leader ``y_d``). The hierarchical algorithm turns a
mode into a spanning tree: BFS layers, parents ``p(i)``, gains ``a_i``, group signs ``s_i`` and
target gains ``κ_i`` (agent ``i`` tracks ``κ_i y_d``). Agents are 0-based in code and 1-based in
error messages, as in the paper.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from masctl.base.config import listed, shown_value
from masctl.base.errors import MasctlError

LEADER = -1
"""Parent index of a layer-1 agent in :class:`Hierarchy` (its parent is the leader ``y_d``)."""


class TopologyError(MasctlError, ValueError):
    """A topology (mode) is malformed or violates Assumption 1 (leader reaches every agent)."""


#: The most agents a network may have: a 100,000-agent tree takes about a second on the host
#: (hierarchy and scenario checks); beyond, a typo such as ``agents = 10000000`` would take
#: minutes and gigabytes before any run.
MAX_AGENTS = 100_000


def agent_count(value: object, label: str, error: type[Exception]) -> int:
    """``value`` as a number of agents M, an integer 1 .. `MAX_AGENTS`, or ``error`` naming
    ``label`` and the value."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or not 1 <= value <= MAX_AGENTS
    ):
        raise error(f"{label} = {shown_value(value)}: allowed: an integer 1 .. {MAX_AGENTS:,}")
    return int(value)


#: The largest magnitude of a weight a_ij or l_i (and of every other number of a scenario,
#: `masctl.model.scenario.Scenario.validated`): float32 holds its square with room to spare, so a
#: run that diverges does so because of the dynamics, not because the input overflowed.
MAGNITUDE_LIMIT = 1e6


@dataclass(frozen=True, eq=False)
class Hierarchy:
    """Spanning tree of one mode; every array has shape (M,), agents 0-based.

    ``layers``: BFS layer number ``>= 1`` (leader = 0); ``parents``: ``p(i)`` or -1 for the leader;
    ``gains``: ``a_i = a_{i,p(i)}`` (``l_i`` in layer 1); ``signs``: ``s_i = sign(a_i) s_{p(i)}``;
    ``targets``: ``κ_i = a_i κ_{p(i)}``, ``κ_leader = 1``.
    """

    layers: np.ndarray
    parents: np.ndarray
    gains: np.ndarray
    signs: np.ndarray
    targets: np.ndarray

    @property
    def n_agents(self) -> int:
        return int(self.layers.shape[0])

    @property
    def groups(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """``(X1, X2)``: 0-based agents with ``s_i = +1`` (track ``y_d``) and ``s_i = -1``."""
        x1 = tuple(int(i) for i in np.flatnonzero(self.signs > 0))
        x2 = tuple(int(i) for i in np.flatnonzero(self.signs < 0))
        return x1, x2


def _frozen(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x


def _agents(indices: Iterable[int]) -> str:
    """'agent 3', 'agents 3, 4' or 'agents 1, 2, 3, 4, 5 and 95 more' (1-based, as in the
    paper; a few named, the rest counted)."""
    indices = list(indices)
    names = listed(int(i) + 1 for i in indices)
    return f"agent {names}" if len(indices) == 1 else f"agents {names}"


def weight_refusal(value: float) -> str | None:
    """Why ``value`` is not a weight a_ij or l_i (None when it is one): allowed are finite
    nonzero numbers of magnitude at most `MAGNITUDE_LIMIT`."""
    if math.isfinite(value) and value != 0 and abs(value) <= MAGNITUDE_LIMIT:
        return None
    return f"allowed: a finite nonzero number of magnitude <= {MAGNITUDE_LIMIT:g}"


def _validate(adjacency, leader_weights) -> tuple[np.ndarray, np.ndarray]:
    try:
        a = np.array(adjacency, dtype=float)
        lw = np.array(leader_weights, dtype=float)
    except (TypeError, ValueError) as err:
        raise TopologyError(f"adjacency and leader weights must be real arrays: {err}") from err
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise TopologyError(f"adjacency A must be a square M x M matrix, got shape {a.shape}")
    m = a.shape[0]
    if m < 1:
        raise TopologyError("a topology needs at least one agent (M >= 1)")
    if lw.shape != (m,):
        raise TopologyError(f"leader weights l must have shape ({m},) to match A, got {lw.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(lw))):
        raise TopologyError("adjacency A and leader weights l must be finite")
    if max(np.abs(a).max(initial=0.0), np.abs(lw).max(initial=0.0)) > MAGNITUDE_LIMIT:
        raise TopologyError(
            f"adjacency A and leader weights l: allowed magnitudes <= {MAGNITUDE_LIMIT:g}"
        )
    loops = np.flatnonzero(np.diag(a) != 0)
    if loops.size:
        raise TopologyError(f"self loops are not allowed: a_ii != 0 for {_agents(loops)}")
    return a, lw


def hierarchy(adjacency, leader_weights) -> Hierarchy:
    """Hierarchical algorithm (docs/model.md §2) on one mode ``(A, l)``; raises `TopologyError`.

    ``A[i, j] != 0``: agent ``i`` receives from agent ``j`` with signed weight ``a_ij``;
    ``l[i] != 0``: agent ``i`` receives the leader with weight ``l_i``. Parent ties go to the
    lowest index.
    """
    a, lw = _validate(adjacency, leader_weights)
    rows, cols = np.nonzero(a)
    return edge_hierarchy(rows, cols, a[rows, cols], lw)


def edge_hierarchy(receivers, senders, weights, leader_weights) -> Hierarchy:
    """`hierarchy` on a mode given as edges: agent ``receivers[e]`` receives from
    ``senders[e]`` with the nonzero weight ``weights[e]`` (0-based, no duplicates, no self
    loops; `TopologyMode` checks them). Its work grows with the edges, not with M²: a BFS
    over the senders' out-edges, layer by layer."""
    lw = np.asarray(leader_weights, dtype=float)
    m = lw.shape[0]
    if m < 1:
        raise TopologyError("a topology needs at least one agent (M >= 1)")
    order = np.argsort(np.asarray(senders, dtype=np.int64), kind="stable")
    rcv = np.asarray(receivers, dtype=np.int64)[order]
    snd = np.asarray(senders, dtype=np.int64)[order]
    w = np.asarray(weights, dtype=float)[order]
    first = np.searchsorted(snd, np.arange(m + 1))  # out-edges of j: first[j] .. first[j+1]-1
    layers = np.zeros(m, dtype=np.int64)  # 0 = not placed yet
    parents = np.full(m, LEADER, dtype=np.int64)
    gains = np.zeros(m, dtype=float)
    frontier = np.flatnonzero(lw != 0)
    layers[frontier] = 1
    gains[frontier] = lw[frontier]
    depth = 1
    while frontier.size:
        depth += 1
        out = np.concatenate([np.arange(first[j], first[j + 1]) for j in frontier])
        out = out[layers[rcv[out]] == 0]
        # per receiver the largest |a_ij|, ties to the lowest sender j (as argmax over sorted j)
        pick = out[np.lexsort((snd[out], -np.abs(w[out]), rcv[out]))]
        pick = pick[np.r_[True, rcv[pick][1:] != rcv[pick][:-1]]] if pick.size else pick
        new = rcv[pick]
        parents[new], gains[new] = snd[pick], w[pick]
        layers[new] = depth
        frontier = np.sort(new)
    unreachable = np.flatnonzero(layers == 0)
    if unreachable.size:
        raise TopologyError(
            f"{_agents(unreachable)} cannot be reached from the leader (Assumption 1): give "
            "each a path from the leader (a leader weight l_i != 0 or an edge a_ij != 0 from a "
            "reachable agent j)"
        )
    signs = np.zeros(m, dtype=np.int64)
    targets = np.zeros(m, dtype=float)
    for i in np.argsort(layers, kind="stable"):  # parents are settled before their children
        p = parents[i]
        s_p, k_p = (1, 1.0) if p == LEADER else (signs[p], targets[p])
        signs[i] = int(np.sign(gains[i])) * s_p
        targets[i] = gains[i] * k_p
    return Hierarchy(*(_frozen(x) for x in (layers, parents, gains, signs, targets)))


@dataclass(frozen=True)
class TopologyMode:
    """One mode ``(t_start, edges, l)`` of a switching topology; hashable (lives in a static
    Scenario).

    ``edges``: ``(i, j, a_ij)`` with ``a_ij != 0``, agent ``i`` receiving from agent ``j``
    (0-based), stored sorted by ``(i, j)``, so that a mode's size grows with its edges, not
    with M²; ``leader_weights``: ``l_i`` per agent. Entries are checked here (indices in range,
    no self loop, no duplicate, finite nonzero weights); reachability in :func:`hierarchy`.
    """

    start: float
    edges: tuple[tuple[int, int, float], ...]
    leader_weights: tuple[float, ...]

    def __post_init__(self) -> None:
        try:
            self._check()
        except TopologyError:
            raise
        except (TypeError, ValueError) as err:
            raise TopologyError(
                f"a mode of {type(self.edges).__name__} edges: {err}; allowed: a start time, "
                f"edges (i, j, a_ij) with integer agents and numeric weights, leader weights"
            ) from None

    def _check(self) -> None:
        start = float(self.start)
        if not math.isfinite(start):
            raise TopologyError(f"mode start time must be finite, got {self.start!r}")
        lw = tuple(float(v) for v in self.leader_weights)
        bad = [i for i, v in enumerate(lw) if v != 0 and weight_refusal(v)]
        if bad:
            raise TopologyError(
                f"leader weight l_{bad[0] + 1} = {lw[bad[0]]}: {weight_refusal(lw[bad[0]])} "
                f"(or 0: no leader edge)"
            )
        m = len(lw)
        if not 1 <= m <= MAX_AGENTS:
            raise TopologyError(f"{m:,} agents; allowed: 1 .. {MAX_AGENTS:,}")
        edges = []
        for edge in self.edges:
            if len(edge) != 3:
                raise TopologyError(f"an edge is (i, j, a_ij), got {shown_value(edge)}")
            i, j, w = int(edge[0]), int(edge[1]), float(edge[2])
            if i != edge[0] or j != edge[1] or not (0 <= i < m and 0 <= j < m):
                raise TopologyError(
                    f"edge {shown_value(edge)}: agent indices must be integers 0..{m - 1} (M = {m})"
                )
            if i == j:
                raise TopologyError(f"self loops are not allowed: a_ii != 0 for {_agents([i])}")
            if (refused := weight_refusal(w)) is not None:
                raise TopologyError(f"edge a_{i + 1},{j + 1} = {w}: {refused}")
            edges.append((i, j, w))
        edges.sort(key=lambda e: (e[0], e[1]))
        for (i, j, _), (i2, j2, _) in zip(edges, edges[1:]):
            if (i, j) == (i2, j2):
                raise TopologyError(
                    f"duplicate edge: agent {i + 1} receives from agent {j + 1} twice"
                )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "edges", tuple(edges))
        object.__setattr__(self, "leader_weights", lw)

    @classmethod
    def from_arrays(cls, start: float, adjacency, leader_weights) -> TopologyMode:
        """A mode from a dense ``A`` (M x M) and ``l`` (M,)."""
        a, lw = _validate(adjacency, leader_weights)
        rows, cols = np.nonzero(a)
        edges = zip(rows.tolist(), cols.tolist(), a[rows, cols].tolist())
        return cls(float(start), tuple(edges), tuple(lw.tolist()))

    @classmethod
    def from_edges(
        cls, start: float, edges, leader_edges, agents: int | None = None
    ) -> TopologyMode:
        """A mode in the scenario file's convention: 1-based ``[[from, to, weight], ...]`` and
        ``leader_edges = [[agent, l_i], ...]`` (`masctl.model.edgelist.mode_from_edges`)."""
        from masctl.model.edgelist import mode_from_edges

        return mode_from_edges(start, edges, leader_edges, agents)

    @property
    def n_agents(self) -> int:
        return len(self.leader_weights)

    @property
    def adjacency(self) -> tuple[tuple[float, ...], ...]:
        """The dense ``A`` as tuples (small networks: it holds M² numbers)."""
        return tuple(map(tuple, self.arrays()[0].tolist()))

    def edge_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(i, j, a_ij)`` of every edge as arrays (int, int, float)."""
        e = self.edges
        return (
            np.array([x[0] for x in e], dtype=np.int64),
            np.array([x[1] for x in e], dtype=np.int64),
            np.array([x[2] for x in e], dtype=float),
        )

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, l)`` as float arrays of shapes (M, M) and (M,)."""
        m = self.n_agents
        a = np.zeros((m, m))
        i, j, w = self.edge_arrays()
        a[i, j] = w
        return a, np.array(self.leader_weights, dtype=float)

    def hierarchy(self) -> Hierarchy:
        return _mode_hierarchy(self)


@functools.lru_cache(maxsize=256)
def _mode_hierarchy(mode: TopologyMode) -> Hierarchy:
    return edge_hierarchy(*mode.edge_arrays(), mode.leader_weights)


@dataclass(frozen=True, eq=False)
class SwitchingTables:
    """Per-mode hierarchies stacked for the compiled step; K modes, M agents.

    ``starts`` (K,) mode start times; ``parents`` (K, M) ``p(i)`` with the leader encoded as
    index ``M`` (so a gather from an (M+1,)-row signal array whose last row is ``y_d`` works);
    ``gains`` ``a_i``, ``signs`` ``s_i``, ``targets`` ``κ_i`` and ``layers``, all (K, M).
    """

    starts: np.ndarray
    parents: np.ndarray
    gains: np.ndarray
    signs: np.ndarray
    targets: np.ndarray
    layers: np.ndarray

    @property
    def n_modes(self) -> int:
        return int(self.starts.shape[0])

    @property
    def n_agents(self) -> int:
        return int(self.parents.shape[1])


def switching_tables(modes: Sequence[TopologyMode]) -> SwitchingTables:
    """Run :func:`hierarchy` on every mode and stack the results; raises :class:`TopologyError`.

    Cached per tuple of modes (the compiled step reads the tables many times while tracing)."""
    if isinstance(modes, TopologyMode) or not isinstance(modes, Sequence):
        raise TopologyError(f"modes: {shown_value(modes)}; allowed: a sequence of TopologyMode")
    if not all(isinstance(mode, TopologyMode) for mode in modes):
        raise TopologyError(f"modes: {shown_value(modes)}; allowed: a sequence of TopologyMode")
    return _switching_tables(tuple(modes))


@functools.lru_cache(maxsize=64)
def _switching_tables(modes: tuple[TopologyMode, ...]) -> SwitchingTables:
    if not modes:
        raise TopologyError("a switching topology needs at least one mode")
    starts = np.array([md.start for md in modes], dtype=float)
    for k in range(1, len(modes)):  # the order first: a mode out of place is not a late start
        if not starts[k] > starts[k - 1]:
            raise TopologyError(
                f"mode start times must be strictly increasing: mode {k} starts at "
                f"t = {starts[k]} after mode {k - 1} at t = {starts[k - 1]}"
            )
    if starts[0] > 0.0:
        raise TopologyError(f"the first mode must start at t <= 0, got t_start = {starts[0]}")
    m = modes[0].n_agents
    trees = []
    for k, md in enumerate(modes):
        if md.n_agents != m:
            raise TopologyError(
                f"mode {k} (t_start = {md.start}) has {md.n_agents} agents, mode 0 has {m}"
            )
        try:
            trees.append(md.hierarchy())
        except TopologyError as err:
            raise TopologyError(f"mode {k} (t_start = {md.start}): {err}") from err
    parents = np.stack([np.where(h.parents == LEADER, m, h.parents) for h in trees])
    return SwitchingTables(
        starts=_frozen(starts),
        parents=_frozen(parents),
        gains=_frozen(np.stack([h.gains for h in trees])),
        signs=_frozen(np.stack([h.signs for h in trees])),
        targets=_frozen(np.stack([h.targets for h in trees])),
        layers=_frozen(np.stack([h.layers for h in trees])),
    )


def mode_index(starts, t):
    """Mode in force at time ``t``: the last ``k`` with ``starts[k] <= t`` (0 before the first).

    ``starts`` must be strictly increasing; ``t`` may be a scalar or an array (same shape out).
    """
    k = np.searchsorted(np.asarray(starts, dtype=float), t, side="right") - 1
    return np.maximum(k, 0)


def paper_modes() -> tuple[TopologyMode, ...]:
    """Paper scenario, Figure 3: the leader feeds agent 1, agent 1 feeds 2, 3, 4; switch at t=19."""
    lw = [1.0, 0.0, 0.0, 0.0]
    modes = []
    for start, (a21, a31, a41) in ((0.0, (1.0, -1.0, -1.0)), (19.0, (-1.0, 1.0, -1.0))):
        a = np.zeros((4, 4))
        a[1, 0], a[2, 0], a[3, 0] = a21, a31, a41
        modes.append(TopologyMode.from_arrays(start, a, lw))
    return tuple(modes)


def figure1_example() -> tuple[np.ndarray, np.ndarray]:
    """Paper Figure 1: ``l = [1, 1, 0, 0]``, ``a_31 = 1, a_32 = -3, a_41 = 3, a_42 = -1``."""
    a = np.zeros((4, 4))
    a[2, 0], a[2, 1], a[3, 0], a[3, 1] = 1.0, -3.0, 3.0, -1.0
    return a, np.array([1.0, 1.0, 0.0, 0.0])


#: The band of target-gain magnitudes |κ_i| masctl runs without ``--force`` (docs/scenarios.md,
#: "Target gains"): κ_i is the product of the gains down the tree (§2.4), so weights away from
#: ±1 compound with depth; far above the band the states follow a target too large for the
#: controller and diverge, far below it the target is about zero and the MAE measures nothing.
TARGET_GAIN_BAND = (1e-2, 1e2)


def target_gain_range(tables: SwitchingTables) -> tuple[float, float]:
    """The smallest and largest ``|κ_i|`` over every agent and mode."""
    magnitudes = np.abs(tables.targets)
    return float(magnitudes.min()), float(magnitudes.max())


def target_gains_outside(tables: SwitchingTables) -> list[tuple[int, int, float]]:
    """``(mode, agent, κ_i)`` (0-based) of every target gain outside `TARGET_GAIN_BAND`, in
    mode then agent order."""
    low, high = TARGET_GAIN_BAND
    magnitudes = np.abs(tables.targets)
    modes, agents = np.nonzero((magnitudes < low) | (magnitudes > high))
    return [(int(k), int(i), float(tables.targets[k, i])) for k, i in zip(modes, agents)]


def off_tree_edges(mode: TopologyMode) -> list[tuple[int, int, float]]:
    """The edges ``(i, j, a_ij)`` (0-based) of ``mode`` that the hierarchical scheme does not
    read: every edge except each agent's edge from its parent ``p(i)`` (§2: an agent follows its
    parent only, so a cycle or a second in-edge changes no signal)."""
    parents = mode.hierarchy().parents
    return [(i, j, w) for i, j, w in mode.edges if parents[i] != j]
