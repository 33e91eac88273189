"""Tests for the hierarchical algorithm (SPEC §2): paper cases, validation, properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from masctl.base.config import LISTED
from masctl.model.networks import random_signed_topology
from masctl.model.topology import (
    Hierarchy,
    SwitchingTables,
    TopologyError,
    TopologyMode,
    figure1_example,
    hierarchy,
    mode_index,
    paper_modes,
    switching_tables,
)

# --- paper cases ------------------------------------------------------------------------------


def test_figure1_example():
    h = hierarchy(*figure1_example())
    np.testing.assert_array_equal(h.layers, [1, 1, 2, 2])
    np.testing.assert_array_equal(h.parents, [-1, -1, 1, 0])  # [leader, leader, 2, 1] 1-based
    np.testing.assert_array_equal(h.gains, [1.0, 1.0, -3.0, 3.0])
    np.testing.assert_array_equal(h.signs, [1, 1, -1, 1])
    np.testing.assert_array_equal(h.targets, [1.0, 1.0, -3.0, 3.0])
    assert h.groups == ((0, 1, 3), (2,))  # X1 = {x1, x2, x4}, X2 = {x3}


def test_figure3_paper_modes():
    m1, m2 = paper_modes()
    assert (m1.start, m2.start) == (0.0, 19.0)
    h1, h2 = m1.hierarchy(), m2.hierarchy()
    for h in (h1, h2):
        np.testing.assert_array_equal(h.layers, [1, 2, 2, 2])
        np.testing.assert_array_equal(h.parents, [-1, 0, 0, 0])
    np.testing.assert_array_equal(h1.gains, [1, 1, -1, -1])
    np.testing.assert_array_equal(h2.gains, [1, -1, 1, -1])
    np.testing.assert_array_equal(h1.targets, [1, 1, -1, -1])
    np.testing.assert_array_equal(h2.targets, [1, -1, 1, -1])
    assert h1.groups == ((0, 1), (2, 3))
    assert h2.groups == ((0, 2), (1, 3))


def test_hierarchy_arrays_are_read_only():
    h = hierarchy(*figure1_example())
    with pytest.raises(ValueError, match="read-only"):
        h.gains[0] = 5.0


# --- errors -----------------------------------------------------------------------------------


def test_one_unreachable_agent_is_named():
    a, lw = figure1_example()
    a[3, :] = 0.0  # agent 4 loses both in-edges
    with pytest.raises(TopologyError, match=r"agent 4 cannot be reached.*Assumption 1"):
        hierarchy(a, lw)


def test_two_unreachable_agents_are_named():
    a = np.zeros((4, 4))
    a[1, 0] = 1.0
    a[2, 3] = a[3, 2] = 2.0  # agents 3 and 4 only feed each other
    with pytest.raises(TopologyError, match=r"agents 3, 4 cannot be reached"):
        hierarchy(a, [1.0, 0.0, 0.0, 0.0])


def test_no_leader_edge_names_everyone():
    with pytest.raises(TopologyError, match=r"agents 1, 2 cannot"):
        hierarchy([[0.0, 1.0], [1.0, 0.0]], [0.0, 0.0])


def test_ties_go_to_lowest_index():
    a = np.zeros((4, 4))
    a[3, 2], a[3, 1], a[3, 0] = 2.0, -2.0, 1.0  # agents 2 and 3 tie at |a| = 2
    h = hierarchy(a, [1.0, 1.0, 1.0, 0.0])
    assert h.parents[3] == 1
    assert h.gains[3] == -2.0
    assert h.signs[3] == -1


def test_parent_only_from_layer_above():
    # agent 3 (layer 2, via agent 1) has a heavier in-edge from agent 4 (layer 3): ignored.
    a = np.zeros((4, 4))
    a[1, 0], a[2, 0], a[3, 1], a[2, 3] = 1.0, 1.0, -1.0, 5.0
    h = hierarchy(a, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(h.layers, [1, 2, 2, 3])
    assert h.parents[2] == 0
    assert h.gains[2] == 1.0


def test_self_loop_rejected():
    a, lw = figure1_example()
    a[2, 2] = 1.0
    with pytest.raises(TopologyError, match=r"self loop.*agent 3"):
        hierarchy(a, lw)


@pytest.mark.parametrize(
    ("a", "lw", "pattern"),
    [
        (np.zeros((3, 2)), np.ones(3), "square"),
        (np.zeros(3), np.ones(3), "square"),
        (np.zeros((3, 3)), np.ones(2), r"shape \(3,\)"),
        (np.zeros((0, 0)), np.ones(0), "at least one agent"),
        (np.array([[0.0, np.nan], [1.0, 0.0]]), np.ones(2), "finite"),
        (np.zeros((2, 2)), [1.0, np.inf], "finite"),
        ([[0.0, 1.0], [1.0]], [1.0, 1.0], "real arrays"),
    ],
)
def test_malformed_inputs(a, lw, pattern):
    with pytest.raises(TopologyError, match=pattern):
        hierarchy(a, lw)


def test_topology_error_is_value_error():
    assert issubclass(TopologyError, ValueError)


# --- modes and switching tables ---------------------------------------------------------------


def test_topology_mode_is_hashable_and_round_trips():
    a, lw = figure1_example()
    md = TopologyMode.from_arrays(0, a, lw)
    assert md == TopologyMode.from_arrays(0.0, a.tolist(), list(lw))
    assert hash(md) == hash(TopologyMode.from_arrays(0.0, a, lw))
    assert isinstance(md.start, float)
    assert md.n_agents == 4
    a2, lw2 = md.arrays()
    np.testing.assert_array_equal(a2, a)
    np.testing.assert_array_equal(lw2, lw)
    assert len({md, *paper_modes()}) == 3


def test_switching_tables_paper():
    tab = switching_tables(paper_modes())
    assert isinstance(tab, SwitchingTables)
    assert (tab.n_modes, tab.n_agents) == (2, 4)
    np.testing.assert_array_equal(tab.starts, [0.0, 19.0])
    np.testing.assert_array_equal(tab.parents, [[4, 0, 0, 0], [4, 0, 0, 0]])  # leader = M
    np.testing.assert_array_equal(tab.gains, [[1, 1, -1, -1], [1, -1, 1, -1]])
    np.testing.assert_array_equal(tab.signs, [[1, 1, -1, -1], [1, -1, 1, -1]])
    np.testing.assert_array_equal(tab.targets, tab.gains)
    # the leader encoding gathers the leader's row from an (M+1,) signal array
    signal = np.array([10.0, 20.0, 30.0, 40.0, 99.0])
    np.testing.assert_array_equal(signal[tab.parents[0]], [99.0, 10.0, 10.0, 10.0])


def test_switching_tables_figure1_leader_encoding():
    tab = switching_tables([TopologyMode.from_arrays(0.0, *figure1_example())])
    np.testing.assert_array_equal(tab.parents, [[4, 4, 1, 0]])


def test_switching_tables_errors():
    m1, m2 = paper_modes()
    with pytest.raises(TopologyError, match="at least one mode"):
        switching_tables([])
    with pytest.raises(TopologyError, match="first mode must start"):
        switching_tables([m2])
    with pytest.raises(TopologyError, match=r"strictly increasing.*mode 1"):
        switching_tables([m1, TopologyMode.from_arrays(0.0, m2.adjacency, m2.leader_weights)])
    with pytest.raises(TopologyError, match="strictly increasing"):
        switching_tables([m1, m2, TopologyMode.from_arrays(5.0, m2.adjacency, m2.leader_weights)])
    three = TopologyMode.from_arrays(30.0, np.zeros((3, 3)), [1.0, 1.0, 1.0])
    with pytest.raises(TopologyError, match=r"mode 2 \(t_start = 30.0\) has 3 agents"):
        switching_tables([m1, m2, three])
    bad = TopologyMode.from_arrays(25.0, np.zeros((4, 4)), [1.0, 0.0, 1.0, 0.0])
    with pytest.raises(TopologyError, match=r"mode 2 \(t_start = 25.0\): agents 2, 4 cannot"):
        switching_tables([m1, m2, bad])
    with pytest.raises(TopologyError, match="finite"):
        TopologyMode.from_arrays(float("nan"), m1.adjacency, m1.leader_weights)


def test_switching_tables_negative_first_start_allowed():
    m1, m2 = paper_modes()
    tab = switching_tables([TopologyMode.from_arrays(-1.0, m1.adjacency, m1.leader_weights), m2])
    assert tab.starts[0] == -1.0


def test_mode_index():
    starts = np.array([0.0, 19.0, 30.0])
    assert mode_index(starts, 0.0) == 0
    assert mode_index(starts, 18.999) == 0
    assert mode_index(starts, 19.0) == 1
    assert mode_index(starts, 29.0) == 1
    assert mode_index(starts, 1e6) == 2
    assert mode_index(starts, -1.0) == 0
    np.testing.assert_array_equal(
        mode_index(starts, np.array([0.0, 19.0, 25.0, 31.0])), [0, 1, 1, 2]
    )


# --- random topologies ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("m", "extra"),
    [(1, 0), (4, 0), (4, 3), (16, 0), (16, 20), (64, 0), (64, 100), (256, 0), (256, 500)],
)
def test_random_signed_topology_reachable(m, extra):
    md = random_signed_topology(m, seed=7, extra_edges=extra)
    assert md.start == 0.0
    assert md.n_agents == m
    a, lw = md.arrays()
    n_tree = np.count_nonzero(a) + np.count_nonzero(lw) - extra
    assert n_tree == m  # spanning tree: one in-edge per agent, plus the extra edges
    assert set(np.abs(a[a != 0])) <= {1.0, 2.0, 3.0}
    h = md.hierarchy()  # raises if some agent is unreachable
    _check_tree(a, lw, h)


def test_random_signed_topology_deterministic():
    assert random_signed_topology(16, 3, extra_edges=5) == random_signed_topology(16, 3, 5)
    assert random_signed_topology(16, 3) != random_signed_topology(16, 4)
    with pytest.raises(TopologyError, match="extra_edges"):
        random_signed_topology(3, 0, extra_edges=100)
    with pytest.raises(TopologyError, match=r"agents = 0: allowed: an integer 1 \.\. 100,000"):
        random_signed_topology(0, 0)


# --- properties on random signed digraphs -----------------------------------------------------

WEIGHTS = [0.0] * 6 + [-3.0, -2.0, -1.0, -0.5, 0.5, 1.0, 2.0, 3.0]


@st.composite
def signed_digraphs(draw, reachable: bool):
    m = draw(st.integers(1, 7))
    a = np.array(draw(st.lists(st.sampled_from(WEIGHTS), min_size=m * m, max_size=m * m)))
    a = a.reshape(m, m)
    np.fill_diagonal(a, 0.0)
    lw = np.array(draw(st.lists(st.sampled_from(WEIGHTS), min_size=m, max_size=m)))
    if reachable:  # overlay a random spanning tree: agent order[k] hangs off an earlier node
        order = draw(st.permutations(range(m)))
        for k, i in enumerate(order):
            r = draw(st.integers(0, k))
            w = draw(st.sampled_from([v for v in WEIGHTS if v != 0.0]))
            if r == 0:
                lw[i] = w
            else:
                a[i, order[r - 1]] = w
    return a, lw


def _distances(a, lw):
    """Shortest hop counts from the leader by Bellman-Ford relaxation (inf = unreachable)."""
    d = np.where(lw != 0, 1.0, np.inf)
    for _ in range(len(lw)):
        d = np.minimum(d, np.min(np.where(a != 0, d[None, :] + 1, np.inf), axis=1, initial=np.inf))
    return d


def _unreachable(a, lw):
    """Agents with no path from the leader, by depth-first search."""
    seen, stack = set(), [i for i in range(len(lw)) if lw[i] != 0]
    while stack:
        j = stack.pop()
        if j not in seen:
            seen.add(j)
            stack.extend(i for i in range(len(lw)) if a[i, j] != 0)
    return sorted(set(range(len(lw))) - seen)


def _check_tree(a, lw, h: Hierarchy):
    m = len(lw)
    np.testing.assert_array_equal(h.layers, _distances(a, lw))
    for i in range(m):
        p = h.parents[i]
        if h.layers[i] == 1:
            assert p == -1
            assert h.gains[i] == lw[i]
            continue
        assert 0 <= p < m
        assert h.layers[p] == h.layers[i] - 1
        assert a[i, p] != 0
        above = [j for j in range(m) if a[i, j] != 0 and h.layers[j] == h.layers[i] - 1]
        best = max(abs(a[i, j]) for j in above)
        assert abs(h.gains[i]) == best
        assert h.gains[i] == a[i, p]
        assert p == min(j for j in above if abs(a[i, j]) == best)
        # walk the tree up to the leader: sign and target are products along the path
        sign, kappa, node, steps = 1, 1.0, i, 0
        while node != -1:
            sign *= int(np.sign(h.gains[node]))
            kappa *= h.gains[node]
            node, steps = h.parents[node], steps + 1
        assert steps == h.layers[i]
        assert h.signs[i] == sign
        assert h.targets[i] == pytest.approx(kappa, rel=1e-12)
    x1, x2 = h.groups
    assert sorted(x1 + x2) == list(range(m))
    assert all(h.signs[i] == 1 for i in x1)
    assert all(h.signs[i] == -1 for i in x2)
    np.testing.assert_array_equal(np.sign(h.targets), h.signs)


@settings(max_examples=300, deadline=None)
@given(signed_digraphs(reachable=True))
def test_property_reachable_graphs(graph):
    a, lw = graph
    _check_tree(a, lw, hierarchy(a, lw))


@settings(max_examples=300, deadline=None)
@given(signed_digraphs(reachable=False))
def test_property_arbitrary_graphs(graph):
    a, lw = graph
    missing = _unreachable(a, lw)
    if not missing:
        _check_tree(a, lw, hierarchy(a, lw))
        return
    with pytest.raises(TopologyError) as info:
        hierarchy(a, lw)
    named = str(info.value).split(" cannot be reached")[0]
    shown = ", ".join(str(i + 1) for i in missing[:LISTED])
    more = f" and {len(missing) - LISTED} more" if len(missing) > LISTED else ""
    expected = f"agent {shown}" if len(missing) == 1 else f"agents {shown}{more}"
    assert named == expected


@settings(max_examples=50, deadline=None)
@given(signed_digraphs(reachable=True), st.integers(1, 3))
def test_property_switching_tables_match_hierarchy(graph, k):
    a, lw = graph
    m = len(lw)
    modes = [TopologyMode.from_arrays(float(s), a, lw * (-1) ** s) for s in range(k)]
    tab = switching_tables(modes)
    for s, md in enumerate(modes):
        h = md.hierarchy()
        np.testing.assert_array_equal(tab.parents[s], np.where(h.parents < 0, m, h.parents))
        np.testing.assert_array_equal(tab.gains[s], h.gains)
        np.testing.assert_array_equal(tab.signs[s], h.signs)
        np.testing.assert_array_equal(tab.targets[s], h.targets)
        assert mode_index(tab.starts, s + 0.5) == s
