"""Figures of large networks: ``simulate --plot``'s four figures grouped by X1 / X2 beyond
`GROUPED_ABOVE` agents (medians and bands read back from the artists, the worst agents named,
pages that do not grow with M), agent labels of 10 and up, and the topology figure by layers
up to `DRAWN_AGENTS`. Synthetic signals, nothing compiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from masctl.analysis import plots
from masctl.analysis.plots.groups import GROUPED_ABOVE, QUANTILES, group_band, worst_agents
from masctl.analysis.plots.topology import DRAWN_AGENTS, draw_layers
from masctl.cli import main
from masctl.engine.runner import RunResult
from masctl.model import networks
from masctl.model.scenario_file import load_scenario
from masctl.model.topology import TopologyError

ROOT = Path(__file__).resolve().parents[1]
STEPS = 200


def synthetic_run(scenario, seed: int = 3, mae=None) -> RunResult:
    rng = np.random.default_rng(seed)
    M = scenario.n_agents
    tr = {name: rng.normal(size=(STEPS, M)) for name in plots.RUN_SIGNALS}
    tr["triggered"] = rng.random((STEPS, M)) < 0.2
    tr["y_d"] = rng.normal(size=(STEPS, 1))
    metrics = {
        "triggers": tr["triggered"].sum(axis=0) + 1.0,
        "mae": np.linspace(0.1, 1.0, M) if mae is None else mae,
    }
    time = np.arange(STEPS) * scenario.dt
    return RunResult(scenario, scenario.default_params(), metrics, False, 0, tr, time)


@pytest.fixture(scope="module")
def ring20():
    return load_scenario(ROOT / "scenarios" / "ring20_camps.toml", horizon=STEPS * 1e-3)


def test_large_runs_draw_groups_with_bands_and_name_the_worst(ring20, tmp_path):
    run = synthetic_run(ring20)
    outputs, errors, control, inter = plots.run_figures(run, tmp_path)
    assert ring20.n_agents > GROUPED_ABOVE
    (ax,) = outputs.axes
    signs = ring20.topology[0].hierarchy().signs  # no switch within 0.2 s
    x1 = np.broadcast_to(signs > 0, (STEPS, 20))
    median, lo, hi = group_band(run.trajectory["y"], x1)
    drawn = next(line for line in ax.lines if line.label.startswith("X1"))
    np.testing.assert_array_equal(drawn.y, median)
    np.testing.assert_array_equal(median, np.percentile(run.trajectory["y"][:, signs > 0], 50, 1))
    np.testing.assert_array_equal(lo, np.percentile(run.trajectory["y"][:, signs > 0], 10, 1))
    worst = [line.label for line in ax.lines if line.label.startswith("follower")]
    assert worst == ["follower 20", "follower 19", "follower 18"]  # the largest MAE
    np.testing.assert_array_equal(ax.line("follower 20").y, run.trajectory["y"][:, 19])
    assert "follower 20 (MAE 1)" in [line.label for line in errors.axes[0].lines]
    for saved in (outputs, errors, control, inter):
        width, height = saved.figure.get_size_inches() * saved.figure.dpi
        assert width <= 1400 and height <= 1000, saved.name
        legend_entries = sum(len(leg.get_texts()) for leg in saved.figure.legends)
        assert legend_entries <= 10, saved.name
    assert "most: " in inter.axes[0].title
    assert QUANTILES == (10.0, 90.0)


def test_same_file_for_a_large_run_at_50_agents(tmp_path):
    mode = networks.with_camps(
        networks.ring(50), networks.camp_signs([list(range(1, 26)), list(range(26, 51))], 50)
    )
    scenario = load_scenario(ROOT / "scenarios" / "ring20_camps.toml", horizon=0.2)
    scenario = scenario.replace(
        topology=(mode,),
        initial_state=((0.2, 0.2),) * 50,
        faults=type(scenario.faults).none(50),
    )
    inter = plots.run_figures(synthetic_run(scenario, mae=np.full(50, np.nan)), tmp_path)[3]
    width, height = inter.figure.get_size_inches() * inter.figure.dpi
    assert height < 1000  # one page, not 50 panels


def test_worst_agents_skip_nan_and_break_ties_by_index():
    assert worst_agents([0.1, np.nan, 0.5, 0.5, 0.2]) == [2, 3, 4]
    assert worst_agents([np.nan, np.nan]) == []


def test_labels_of_agent_ten_and_up_are_whole_subscripts(tmp_path):
    mode = networks.chain(10)
    scenario = load_scenario(ROOT / "scenarios" / "ring20_camps.toml", horizon=0.2)
    scenario = scenario.replace(
        topology=(mode,),
        initial_state=((0.2, 0.2),) * 10,
        faults=type(scenario.faults).none(10),
    )
    outputs, errors, control, _ = plots.run_figures(synthetic_run(scenario), tmp_path)
    labels = [line.label for line in outputs.axes[0].lines]
    assert "follower 10: $y_{10} = \\iota_{10,1}$" in labels
    assert "$w_{10}$ (continuous law)" in [line.label for line in control.axes[9].lines]
    assert not any("y_1" + "0" in label for label in labels)
    assert control.figure.get_size_inches()[1] <= 11.5  # one page, panels shrunk


def test_topology_by_layers_up_to_a_thousand_agents(tmp_path):
    tree = load_scenario(ROOT / "scenarios" / "tree1000.toml")
    A, lw = tree.topology[0].arrays()
    saved = plots.plot_topologies([("tree", A, lw)], tmp_path / "tree.png")
    (drawing,) = saved.data["panels"]
    assert len(drawing.positions) == DRAWN_AGENTS + 1  # the agents and the leader
    layers = drawing.hierarchy.layers
    assert all(drawing.positions[i][1] == -layers[i] for i in range(DRAWN_AGENTS))
    assert "1000 agents, 13 layers" in saved.figure.axes[0].get_title()
    big = networks.chain(DRAWN_AGENTS + 1)
    with pytest.raises(TopologyError, match="export it"):
        plots.plot_topologies([("chain", *big.arrays())], tmp_path / "big.png")


def test_ring_closing_edge_is_drawn_beside_the_chain():
    from masctl.analysis.plots.canvas import subplots

    _, ax = subplots()
    A, lw = networks.ring(20).arrays()
    drawing = draw_layers(ax, A, lw)
    off = [e for e in drawing.edges if not e[3]]
    assert off == [(19, 0, 1.0, False)]
    arc = ax.collections[0].get_segments()[0]
    assert np.ptp(arc[:, 0]) > 0.05  # bowed, not under the vertical chain


def test_scenario_plot_of_tree1000_runs(capsys, tmp_path):
    assert main(["scenario", str(ROOT / "scenarios" / "tree1000.toml"), "--json", "--plot",
                 str(tmp_path / "t.png")]) == 0  # fmt: skip
    assert (tmp_path / "t.png").stat().st_size > 10_000
