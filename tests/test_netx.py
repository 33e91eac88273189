"""Networks in and out: the file's edge convention in Python, networkx both ways, and
``masctl scenario --export`` (CSV read back by ``edges_csv`` to the same scenario, GraphML and
node-link JSON read by networkx; no replaced user file). Host side, nothing compiles."""

from __future__ import annotations

import json
import math
from pathlib import Path

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from masctl.cli import main
from masctl.model import networks
from masctl.model.edgelist import file_edges
from masctl.model.netx import agent_nodes, from_networkx, to_networkx
from masctl.model.scenario_file import ScenarioFileError, load_scenario, scenario_table, toml_text
from masctl.model.topology import TopologyError, TopologyMode

ROOT = Path(__file__).resolve().parents[1]
RING = ROOT / "scenarios" / "ring20_camps.toml"
PAPER = ROOT / "scenarios" / "paper.toml"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# --- the file's convention in Python --------------------------------------------------------


def test_from_edges_is_the_files_mode():
    scenario = load_scenario(PAPER)
    mode = TopologyMode.from_edges(0.0, [[1, 2, 1.0], [1, 3, -1.0], [1, 4, -1.0]], [[1, 1.0]])
    assert mode == scenario.topology[0]
    assert TopologyMode.from_edges(19.0, *file_edges(scenario.topology[1])) == scenario.topology[1]


@pytest.mark.parametrize(
    "edges, leader, agents, message",
    [
        (
            [[1, 2, 1.0], [1, 9, 1.0]],
            [[1, 1.0]],
            3,
            "edges[2]: agent 9 does not exist; allowed: 1..3",
        ),
        ([[2, 2, 1.0]], [[1, 1.0]], None, "a self loop"),
        ([[1, 2, 1.0], [1, 2, 2.0]], [[1, 1.0]], None, "duplicate edge"),
        ([[1, 2, math.nan]], [[1, 1.0]], None, "weight nan; allowed: a finite nonzero"),
        ([[1, 2]], [[1, 1.0]], None, "allowed: [from, to, weight]"),
        ([[1, 2, 1.0]], [[1, 0]], None, "leader_edges[1]: weight 0"),
        (None, [[1, 1.0]], None, "edges: None; allowed: a list of rows"),
        ("1,2,1.0", [[1, 1.0]], None, "edges: '1,2,1.0'; allowed: a list of rows"),
        (
            [[1, 10**12, 1.0]],
            [[1, 1.0]],
            None,
            "1000000000000 agents but 2 edges",
        ),  # no MemoryError
        ([], [[1, 1.0]], 10**12, "cannot be reached from the leader"),
    ],
)
def test_from_edges_refuses_as_the_file_does(edges, leader, agents, message):
    with pytest.raises(ScenarioFileError, match=message.replace("[", r"\[").replace("]", r"\]")):
        TopologyMode.from_edges(0.0, edges, leader, agents)


# --- networkx both ways ---------------------------------------------------------------------


@st.composite
def modes(draw):
    m = draw(st.integers(1, 8))
    seed = draw(st.integers(0, 10_000))
    extra = draw(st.integers(0, min(6, (m - 1) ** 2 - (m - 1))))
    mode = networks.digraph(m, seed, extra)
    weight = draw(st.floats(0.1, 10, allow_nan=False))
    return networks.with_magnitude(mode, weight)


@settings(max_examples=25, deadline=None)
@given(modes(), st.floats(-5, 50, allow_nan=False))
def test_networkx_round_trip(mode, start):
    mode = TopologyMode(start, mode.edges, mode.leader_weights)
    graph = to_networkx(mode)
    assert from_networkx(graph) == mode
    assert all(graph.nodes[v]["layer"] >= 1 for v in range(1, mode.n_agents + 1))


def test_named_nodes_are_numbered_in_node_order():
    graph = nx.DiGraph()
    graph.add_edge("leader", "Zoë", weight=2.0)
    graph.add_edge("Zoë", "Ålice", weight=-1.0)
    graph.add_edge("Ålice", "bob 3", weight=0.5)
    assert agent_nodes(graph) == ["Zoë", "Ålice", "bob 3"]
    assert from_networkx(graph) == TopologyMode.from_edges(
        0.0, [[1, 2, -1.0], [2, 3, 0.5]], [[1, 2.0]]
    )


def test_to_networkx_takes_a_mode_only():
    with pytest.raises(TopologyError, match="allowed: a TopologyMode"):
        to_networkx(load_scenario(PAPER))


def _graph(*edges, **attrs):
    graph = nx.DiGraph(**attrs)
    for u, v, *w in edges:
        graph.add_edge(u, v, **({"weight": w[0]} if w else {}))
    return graph


@pytest.mark.parametrize(
    "graph, message",
    [
        (nx.Graph([("leader", 1)]), "a Graph; allowed: a networkx.DiGraph"),
        (nx.MultiDiGraph([("leader", 1)]), "a MultiDiGraph"),
        (_graph((1, 2, 1.0)), "no leader node 'leader'"),
        (_graph(("leader", 1, 1.0), (1, "leader", 1.0)), "the leader receives nothing"),
        (_graph(("leader", 1, 1.0), (1, 2)), "edge 1 -> 2: weight None"),
        (_graph(("leader", 1, math.nan)), "weight nan"),
        (_graph(("leader", 1, math.inf)), "weight inf"),
        (_graph(("leader", 1, 0)), "weight 0"),
        (_graph(("leader", 1, True)), "weight True"),
        (_graph(("leader", 1, "1")), "weight '1'"),
        (_graph(("leader", 1, 1.0), (1, 1, 1.0)), "a self loop"),
        (_graph(("leader", 1, 1.0), ("a", "b", 1.0)), r"nodes 'a', 'b': agents 2, 3 cannot be"),
        (_graph(("leader", 1, 1.0), start=math.nan), "start = nan"),
        (nx.DiGraph([("leader", "leader")]), "the leader receives nothing"),
    ],
)
def test_from_networkx_refuses_with_one_line(graph, message):
    with pytest.raises(TopologyError, match=message) as info:
        from_networkx(graph)
    assert "\n" not in str(info.value)


# --- masctl scenario --export ---------------------------------------------------------------


def test_exported_csv_reads_back_to_the_same_scenario(capsys, tmp_path):
    scenario = load_scenario(RING)
    code, out, _ = run(capsys, "scenario", RING, "--export", tmp_path / "edges.csv")
    assert code == 0
    assert "exported: " in out and 'edges_csv = "' in out
    doc = scenario_table(scenario)
    doc["modes"] = [
        {"start": mode.start, "edges_csv": f"edges.mode{k + 1}.csv", "leader_edges": leader}
        for k, mode in enumerate(scenario.topology)
        for _, leader in [file_edges(mode)]
    ]
    (tmp_path / "back.toml").write_text(toml_text(doc))
    assert load_scenario(tmp_path / "back.toml") == scenario
    lines = (tmp_path / "edges.mode1.csv").read_text().splitlines()
    assert lines[0] == "from,to,weight" and "1,2,1.0" in lines and len(lines) == 21


@pytest.mark.parametrize("suffix", [".graphml", ".json"])
def test_exported_graphs_read_by_networkx(capsys, tmp_path, suffix):
    scenario = load_scenario(PAPER)
    target = tmp_path / f"graph{suffix}"
    assert run(capsys, "scenario", PAPER, "--export", target)[0] == 0
    for k, mode in enumerate(scenario.topology):
        path = tmp_path / f"graph.mode{k + 1}{suffix}"
        if suffix == ".json":
            graph = nx.node_link_graph(json.loads(path.read_text()), edges="edges")
        else:
            graph = nx.read_graphml(path)
        assert from_networkx(graph) == mode
    # its own files are replaced without --force
    code, _, err = run(capsys, "scenario", PAPER, "--export", target)
    assert code == 0 and "note: replacing" in err


def test_export_replaces_no_user_file(capsys, tmp_path):
    mine = tmp_path / "edges.csv"
    mine.write_text("my notes\n")
    code, _, err = run(capsys, "scenario", RING, "--export", tmp_path / "edges.csv")
    assert code == 0  # two modes: edges.mode1.csv, edges.mode2.csv
    assert mine.read_text() == "my notes\n"
    code, _, err = run(capsys, "scenario", RING, "--export", tmp_path / "edges.csv")
    assert code == 2 and "a CSV file carries no mark of who wrote it" in err
    assert run(capsys, "scenario", RING, "--export", tmp_path / "edges.csv", "--force")[0] == 0
    user = tmp_path / "user.mode1.json"
    user.write_text('{"graph": {}}')
    code, _, err = run(capsys, "scenario", RING, "--export", tmp_path / "user.json")
    assert code == 2 and user.read_text() == '{"graph": {}}'
    assert not (tmp_path / "user.mode2.json").exists()  # every target checked before writing


@pytest.mark.parametrize(
    "name, message",
    [
        ("edges.txt", "unknown format '.txt'; allowed: .csv, .graphml, .json"),
        ("folder.csv", "is a folder"),
        ("missing/edges.csv", "does not exist"),
        ("", "unknown format '(no suffix)'"),  # an empty --export is no silent no-op
    ],
)
def test_export_refuses_bad_targets(capsys, tmp_path, name, message):
    (tmp_path / "folder.csv").mkdir()  # the name itself, though two modes write .modeK
    code, _, err = run(capsys, "scenario", PAPER, "--export", tmp_path / name if name else "")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
