"""What a scenario of the user's own sets without being asked: the known bounds Γ̄ and η̄ from its
fault schedule, the range of its target gains κ_i and the refusal outside the band, the edges
the hierarchical scheme does not read, the generators' unit weights, and where a diverged run
left the bound. Host side, except the two divergence tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import masctl
from masctl import params
from masctl.cli import main
from masctl.cli.common import target_gains
from masctl.experiments.sweep.spec import load_sweep
from masctl.model import networks
from masctl.model.scenario import ScenarioError
from masctl.model.scenario_file import load_scenario
from masctl.model.topology import (
    TARGET_GAIN_BAND,
    TopologyMode,
    off_tree_edges,
    switching_tables,
    target_gain_range,
    target_gains_outside,
)

ROOT = Path(__file__).parent.parent

SIX = """\
name = "six"
agents = 6
horizon = 1.0

[initial]
default = [0.1, 0.2]

[faults]
[[faults.sensor]]
agents = [3, 5]
onset = 0.5
gain = 0.4
[[faults.sensor]]
agents = [6]
onset = 0.2
gain = 0.7
[[faults.actuator]]
agents = [2]
onset = 0.5
efficiency = 0.6

[[modes]]
start = 0.0
generate = "chain"
"""


def write(tmp_path: Path, text: str, name: str = "net.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- known bounds from the fault schedule ------------------------------------------------------


def test_known_bounds_follow_the_scenarios_own_faults(tmp_path):
    """An agent without a sensor fault gets Γ̄ = 1, one with a fault that fault's gain; η̄ the
    same from the actuator faults (hand-derived from the file above)."""
    d = load_scenario(write(tmp_path, SIX)).default_params()
    np.testing.assert_array_equal(d["Gamma_bar"], [1.0, 1.0, 0.4, 1.0, 0.4, 0.7])
    np.testing.assert_array_equal(d["eta_bar"], [1.0, 0.6, 1.0, 1.0, 1.0, 1.0])


def test_no_faults_means_bounds_of_one(tmp_path):
    text = SIX.split("[faults]")[0] + '[[modes]]\nstart = 0.0\ngenerate = "chain"\n'
    d = load_scenario(write(tmp_path, text)).default_params()
    np.testing.assert_array_equal(d["Gamma_bar"], np.ones(6))
    assert np.shape(d["eta_bar"]) == () and float(d["eta_bar"]) == 1.0


def test_the_paper_keeps_its_stated_bounds_bit_for_bit():
    """The paper's scenario derives exactly the registry's paper values (same arrays, same
    shapes), so its runs keep their bits."""
    derived = masctl.paper_scenario().default_params()
    paper = params.default_params(4, 2)
    for name in ("Gamma_bar", "eta_bar"):
        assert derived[name].shape == paper[name].shape
        assert derived[name].dtype == paper[name].dtype
        np.testing.assert_array_equal(derived[name], paper[name])


def test_ring20_gives_agent_11_its_faults_gain_and_a_set_value_wins(tmp_path):
    """In the shipped ring, agents 1 and 11 share a sensor fault; a [parameters] value (or
    --set) still replaces the derived default."""
    spec = load_sweep(ROOT / "sweeps" / "ring20_camps.toml")
    gamma = np.asarray(spec.base_params["Gamma_bar"])
    assert gamma[0] == gamma[10] == 0.34
    assert np.all(np.delete(gamma, [0, 10]) == 1.0)
    sweep = write(
        tmp_path,
        f'[scenario]\nfile = "{ROOT / "scenarios" / "ring20_camps.toml"}"\n'
        "[parameters]\nGamma_bar = 0.5\n[grid]\nc1 = [10, 20]\n",
        "s.toml",
    )
    assert np.all(np.asarray(load_sweep(sweep).base_params["Gamma_bar"]) == 0.5)


# --- target gains ------------------------------------------------------------------------------


def chain_file(tmp_path: Path, weight: float, agents: int = 20) -> Path:
    return write(
        tmp_path,
        f'name = "chain"\nagents = {agents}\nhorizon = 1.0\n[initial]\ndefault = [0.1, 0.2]\n'
        f'[[modes]]\nstart = 0.0\ngenerate = "chain"\nweight = {weight}\n',
    )


def test_target_gain_range_of_a_chain_is_the_weights_power(tmp_path):
    """κ_i = w^i down a chain of weight w: 3^20 = 3.49e9 at the end, 0.1^20 = 1e-20."""
    for weight in (3.0, 0.1):
        tables = switching_tables(load_scenario(chain_file(tmp_path, weight)).topology)
        low, high = target_gain_range(tables)
        assert math.isclose(min(low, high), min(weight, weight**20), rel_tol=1e-12)
        assert math.isclose(max(low, high), max(weight, weight**20), rel_tol=1e-12)
        outside = target_gains_outside(tables)
        lo, hi = TARGET_GAIN_BAND
        expected = [i for i in range(20) if not lo <= weight ** (i + 1) <= hi]
        assert [i for _, i, _ in outside] == expected


def test_outside_the_band_is_refused_without_force_and_warned_with_it(tmp_path, capsys):
    scenario = load_scenario(chain_file(tmp_path, 3.0))
    with pytest.raises(ScenarioError, match=r"agent 5 kappa = 243.*and 13 more.*--force"):
        target_gains(scenario, force=False)
    text = target_gains(scenario, force=True)
    assert text == "|kappa_i| 3 .. 3.49e+09"
    assert "warning" in capsys.readouterr().err
    assert target_gains(masctl.paper_scenario(), force=False) == "|kappa_i| 1 .. 1"


def test_simulate_and_sweep_refuse_exploding_gains_before_any_work(tmp_path, capsys):
    path = chain_file(tmp_path, 0.1)
    assert main(["simulate", "--scenario", str(path)]) == 2
    assert "target gains outside" in capsys.readouterr().err
    sweep = write(tmp_path, f'[scenario]\nfile = "{path}"\n[grid]\nc1 = [10, 20]\n', "s.toml")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 2
    assert "kappa" in capsys.readouterr().err and not out.exists()


def test_scenario_command_states_the_range_and_the_unused_edges(tmp_path, capsys):
    text = (
        'name = "cyc"\nagents = 4\n[initial]\ndefault = [0.2, 0.2]\n[[modes]]\nstart = 0.0\n'
        "edges = [[1, 2, 1.0], [2, 3, -1.0], [3, 4, 1.0], [4, 1, 1.0], [3, 2, 0.5]]\n"
        "leader_edges = [[1, 1.0]]\n"
    )
    assert main(["scenario", str(write(tmp_path, text))]) == 0
    out = capsys.readouterr().out
    assert "|kappa_i| 1 .. 1" in out
    assert "2 edge(s) off the spanning tree" in out and "4 -> 1, 3 -> 2" in out


def test_off_tree_edges_are_the_edges_from_a_non_parent():
    """Agent 2 hears 1 (weight 1) and 3 (weight 2): its parent is the strongest layer-1 agent
    among those reached first, here 1; the cycle 3 -> 2 and the edge 2 -> 1 are not read."""
    mode = TopologyMode(0.0, ((1, 0, 1.0), (2, 1, -1.0), (1, 2, 2.0), (0, 1, 1.0)), (1, 0, 0))
    assert mode.hierarchy().parents.tolist() == [-1, 0, 1]
    assert off_tree_edges(mode) == [(0, 1, 1.0), (1, 2, 2.0)]
    assert off_tree_edges(networks.chain(5)) == []
    assert len(off_tree_edges(networks.ring(5))) == 1


# --- generators ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 7, 123])
def test_generated_trees_keep_unit_target_gains_and_the_same_signs(seed):
    unit = networks.digraph(200, seed, 50)
    mixed = networks.digraph(200, seed, 50, mixed=True)
    assert {abs(w) for _, _, w in unit.edges} == {1.0}
    assert {abs(w) for _, _, w in mixed.edges} <= {1.0, 2.0, 3.0}
    assert [math.copysign(1, w) for *_, w in unit.edges] == [
        math.copysign(1, w) for *_, w in mixed.edges
    ]
    assert np.all(np.abs(unit.hierarchy().targets) == 1.0)


# --- divergence named ---------------------------------------------------------------------------

#: Agent 4 (a leaf of the paper's tree) with a tiny known efficiency bound: its control gain
#: 1/η̄ makes it alone leave the bound within the first tenth of a second.
LEAF_DIVERGES = ["--set", "eta_bar=0.5,0.5,0.5,1e-2"]


def test_simulate_names_the_diverged_agent_and_the_time(capsys):
    import json

    assert main(["simulate", "--horizon", "0.5", *LEAF_DIVERGES, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    where = doc["divergence"]
    assert doc["diverged"] is True
    assert where["first_agents"] == [4] and where["agents"] == [4]
    assert 0 < where["step"] < 500 and where["time"] == pytest.approx(where["step"] * 1e-3)


@pytest.mark.slow
def test_the_divergence_step_is_where_the_run_flag_turns():
    """Independent of the per-agent record: the run's own flag is clear over the steps before
    the reported step and set once that step is included."""
    scenario = masctl.paper_scenario(horizon=0.5)
    overrides = {"eta_bar": "0.5,0.5,0.5,1e-2"}
    run = masctl.simulate(scenario, overrides=overrides)
    step = masctl.engine.runner.divergence(run)["step"]
    before = masctl.simulate(masctl.paper_scenario(horizon=step * 1e-3), overrides=overrides)
    upto = masctl.simulate(masctl.paper_scenario(horizon=(step + 1) * 1e-3), overrides=overrides)
    assert not before.diverged and upto.diverged
