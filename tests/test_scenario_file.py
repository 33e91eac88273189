"""Scenario files (masctl/model/scenario_file.py), generators (masctl/model/networks.py), [scenario]
in sweep, search and tuning files, and the command-line overrides: host side, nothing compiled."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import masctl
from masctl.cli import main
from masctl.experiments.search.spec import load_search
from masctl.experiments.sweep.spec import SweepError, load_sweep
from masctl.experiments.tune import load_spec
from masctl.model import networks
from masctl.model.scenario import ScenarioError
from masctl.model.scenario_file import Overrides, ScenarioFileError, load_scenario, toml_value
from masctl.model.topology import TopologyError

ROOT = Path(__file__).parent.parent
PAPER = ROOT / "scenarios" / "paper.toml"

SMALL = """\
agents = 3
horizon = 1.0

[initial]
default = [0.1, 0.2]

[faults]
[[faults.sensor]]
agents = [2]
onset = 0.5
gain = 0.5

[[modes]]
start = 0.0
leader_edges = [[1, 1.0]]
edges = [[1, 2, 1.0], [2, 3, -1.0]]
"""


def write(tmp_path: Path, text: str, name: str = "net.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the paper's file -------------------------------------------------------------------------


def test_paper_file_is_the_paper_preset():
    """Equal (and equally hashed) static scenarios compile to the same program: same bits."""
    scenario = load_scenario(PAPER)
    assert scenario == masctl.paper_scenario()
    assert hash(scenario) == hash(masctl.paper_scenario())
    assert load_scenario(PAPER, horizon=5.0) == masctl.paper_scenario(horizon=5.0)


def test_a_small_file_reads_every_part():
    scenario = load_scenario_text(SMALL)
    assert scenario.n_agents == 3 and scenario.horizon == 1.0
    assert scenario.initial_state == ((0.1, 0.2),) * 3
    assert scenario.faults.sensor_onset == (np.inf, 0.5, np.inf)
    assert scenario.default_params()["sensor_gain"].tolist() == [1.0, 0.5, 1.0]
    tree = scenario.topology[0].hierarchy()
    assert tree.parents.tolist() == [-1, 0, 1] and tree.signs.tolist() == [1, 1, -1]


def load_scenario_text(text: str) -> masctl.Scenario:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        return load_scenario(write(Path(folder), text))


# --- bad input: each a clear error naming the file, the key, the value and the rule ------------

BAD = {
    "unreachable": (
        SMALL.replace("[[1, 2, 1.0], [2, 3, -1.0]]", "[[1, 2, 1.0]]"),
        r"modes\[1\]: agent 3 cannot be reached from the leader \(Assumption 1\)",
    ),
    "agent out of range": (
        SMALL.replace("[2, 3, -1.0]", "[2, 9, -1.0]"),
        r"modes\[1\]\.edges\[2\]: agent 9 does not exist; allowed: 1\.\.3",
    ),
    "duplicate edge": (
        SMALL.replace("[2, 3, -1.0]]", "[2, 3, -1.0], [2, 3, 2.0]]"),
        r"modes\[1\]\.edges\[3\]: \[2, 3, 2\.0\]: duplicate edge from agent 2 to agent 3",
    ),
    "zero weight": (
        SMALL.replace("[2, 3, -1.0]", "[2, 3, 0.0]"),
        r"modes\[1\]\.edges\[2\]: weight 0\.0; allowed: a finite nonzero number",
    ),
    "non-finite weight": (
        SMALL.replace("[2, 3, -1.0]", "[2, 3, nan]"),
        r"modes\[1\]\.edges\[2\]: weight nan; allowed: a finite nonzero number",
    ),
    "non-finite leader weight": (
        SMALL.replace("[[1, 1.0]]", "[[1, inf]]"),
        r"modes\[1\]\.leader_edges\[1\]: weight inf; allowed: a finite nonzero number",
    ),
    "self loop": (
        SMALL.replace("[2, 3, -1.0]", "[3, 3, -1.0]"),
        r"modes\[1\]\.edges\[2\]: \[3, 3, -1\.0\]: a self loop",
    ),
    "fault for a missing agent": (
        SMALL.replace("agents = [2]", "agents = [4]"),
        r"\[\[faults\.sensor\]\] 1 agents: agent 4 does not exist; allowed: 1\.\.3",
    ),
    "fault twice": (
        SMALL + "\n[[faults.sensor]]\nagents = [2]\nonset = 0.7\n",
        r"\[\[faults\.sensor\]\] 2 agents: agent 2 already has a sensor fault",
    ),
    "initial state for a missing agent": (
        SMALL.replace("default = [0.1, 0.2]", "default = [0.1, 0.2]\nagents = [[5, 0.1, 0.1]]"),
        r"\[initial\] agents\[1\]: agent 5 does not exist; allowed: 1\.\.3",
    ),
    "initial states for more agents": (
        SMALL.replace("default = [0.1, 0.2]", "state = [[0.1, 0.2]] ").replace(
            "state = [[0.1, 0.2]] ", "state = [[0.1, 0.2], [0.1, 0.2], [0.1, 0.2], [0.1, 0.2]]"
        ),
        r"\[initial\] state: 4 rows; allowed: one row per agent \(3\)",
    ),
    "mode after the horizon": (
        SMALL + "\n[[modes]]\nstart = 2.0\nleader_edges = [[1, 1.0]]\nedges = [[1, 2, 1.0]]\n",
        r"modes\[2\]\.start: 2: the mode starts after the horizon 1 s",
    ),
    "generator with 0 agents": (
        "agents = 0\n[initial]\ndefault = [0.1, 0.2]\n[[modes]]\ngenerate = 'ring'\n",
        r"agents: 0; allowed: an integer >= 1",
    ),
    "unknown generator": (
        SMALL.replace(
            "leader_edges = [[1, 1.0]]\nedges = [[1, 2, 1.0], [2, 3, -1.0]]", "generate = 'rung'"
        ),
        r"modes\[1\]\.generate: 'rung' \(did you mean 'ring'\?\); allowed: 'ring', 'chain'",
    ),
    "unknown key": (
        SMALL.replace("horizon = 1.0", "horizon = 1.0\nhorizn = 2.0"),
        r"horizn: unknown key \(did you mean 'horizon'\?\)",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_file_is_refused_naming_file_key_value_and_rule(tmp_path, case):
    text, message = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(ScenarioFileError, match=message) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}: ")


@pytest.mark.parametrize("case", ["unreachable", "duplicate edge", "mode after the horizon"])
def test_bad_scenario_named_by_a_sweep_exits_2_and_writes_nothing(tmp_path, capsys, case):
    write(tmp_path, BAD[case][0])
    sweep = write(tmp_path, '[scenario]\nfile = "net.toml"\n[grid]\nc1 = [10, 20]\n', "s.toml")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{sweep}: [scenario] file = 'net.toml': {tmp_path / 'net.toml'}: " in err
    assert "Traceback" not in err and not out.exists()


def test_simulate_with_a_bad_scenario_file_exits_2(tmp_path, capsys):
    path = write(tmp_path, BAD["zero weight"][0])
    assert main(["simulate", "--scenario", str(path)]) == 2
    assert "weight 0.0; allowed: a finite nonzero number" in capsys.readouterr().err


def test_generators_refuse_zero_agents():
    for make in (networks.ring, networks.chain, networks.star):
        with pytest.raises(TopologyError, match="agents = 0"):
            make(0)
    with pytest.raises(TopologyError, match="agents = 0"):
        networks.tree(0, seed=1)


# --- generators -------------------------------------------------------------------------------


def test_ring_chain_star_shapes():
    assert networks.chain(5).hierarchy().layers.tolist() == [1, 2, 3, 4, 5]
    ring = networks.ring(5)
    assert (0, 4, 1.0) in ring.edges and ring.hierarchy().parents.tolist() == [-1, 0, 1, 2, 3]
    assert networks.star(5).hierarchy().layers.tolist() == [1, 2, 2, 2, 2]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_tree_and_digraph_reach_every_agent(seed):
    tree = networks.tree(300, seed)
    assert len(tree.edges) + np.count_nonzero(tree.leader_weights) == 300
    h = tree.hierarchy()  # raises unless the leader reaches every agent
    assert networks.balance(tree) is not None  # a tree is always balanced
    extra = networks.digraph(300, seed, 200)
    assert len(extra.edges) == len(tree.edges) + 200
    assert extra.hierarchy().layers.max() <= h.layers.max()


def test_camps_make_a_structurally_balanced_graph_whose_groups_are_the_camps():
    signs = networks.camp_signs([[1, 2, 3, 8], [4, 5, 6, 7]], 8)
    for base in (networks.ring(8), networks.digraph(8, 3, 10)):
        mode = networks.with_camps(base, signs)
        assert networks.balance(mode).tolist() == signs.tolist()
        assert mode.hierarchy().signs.tolist() == signs.tolist()


def test_balance_detects_an_unbalanced_cycle():
    # 1 -> 2 (+), 2 -> 3 (+), 1 -> 3 (-): 3 would be in both camps
    mode = masctl.TopologyMode(0.0, ((1, 0, 1.0), (2, 1, 1.0), (2, 0, -1.0)), (1.0, 0.0, 0.0))
    assert networks.balance(mode) is None
    assert networks.summary([mode])[0]["structurally_balanced"] is False


def test_camps_in_a_file_and_their_errors(tmp_path):
    text = SMALL.replace(
        "leader_edges = [[1, 1.0]]\nedges = [[1, 2, 1.0], [2, 3, -1.0]]",
        "generate = 'chain'\ncamps = [[1, 3], [2]]",
    )
    tree = load_scenario(write(tmp_path, text)).topology[0].hierarchy()
    assert tree.signs.tolist() == [1, -1, 1]
    with pytest.raises(ScenarioFileError, match=r"modes\[1\]\.camps: \[2, 2\]: camp sizes"):
        load_scenario(write(tmp_path, text.replace("[[1, 3], [2]]", "[2, 2]")))
    with pytest.raises(ScenarioFileError, match=r"camps: agents 2 are in no camp"):
        load_scenario(write(tmp_path, text.replace("[[1, 3], [2]]", "[[1, 3], []]")))


def test_edges_from_csv(tmp_path):
    (tmp_path / "edges.csv").write_text("from,to,weight\n1,2,1.0\n2,3,-2\n")
    text = SMALL.replace("edges = [[1, 2, 1.0], [2, 3, -1.0]]", 'edges_csv = "edges.csv"')
    mode = load_scenario(write(tmp_path, text)).topology[0]
    assert mode.edges == ((1, 0, 1.0), (2, 1, -2.0))
    (tmp_path / "edges.csv").write_text("from,to,weight\n1,2,1.0\n2,7,-2\n")
    with pytest.raises(ScenarioFileError, match=r"edges.csv line 3: agent 7 does not exist"):
        load_scenario(write(tmp_path, text))


def test_sparse_modes_scale_to_thousands_of_agents():
    big = networks.tree(4096, 1)
    assert big.hierarchy().n_agents == 4096 and len(big.edges) < 4096
    assert len(networks.chain(4096).hierarchy().layers) == 4096


# --- [scenario] in sweep, search and tuning files ---------------------------------------------


def test_sweep_scenario_file_is_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "nets").mkdir()
    write(tmp_path / "nets", SMALL)
    sweep = write(
        tmp_path,
        '[scenario]\nfile = "nets/net.toml"\nhorizon = 0.5\n[grid]\nc1 = [1, 2]\n',
        "s.toml",
    )
    spec = load_sweep(sweep)
    assert spec.scenario == load_scenario(tmp_path / "nets" / "net.toml", horizon=0.5)
    assert spec.columns() == ["c1"]


def test_sweep_scenario_inline_equals_the_file(tmp_path):
    inline = "\n".join(
        line
        if not line.startswith("[")
        else line.replace("[", "[scenario.", 1).replace("[scenario.[", "[[scenario.")
        for line in SMALL.splitlines()
    )
    sweep = write(tmp_path, "[scenario]\n" + inline + "\n[grid]\nc1 = [1, 2]\n", "s.toml")
    assert load_sweep(sweep).scenario == load_scenario(write(tmp_path, SMALL))


def test_paper_preset_and_paper_file_give_one_sweep(tmp_path):
    grid = "\n[grid]\nc1 = [10, 20]\n"
    by_preset = load_sweep(
        write(tmp_path, '[scenario]\npreset = "paper"\nhorizon = 1.0' + grid, "a.toml")
    )
    by_file = load_sweep(
        write(tmp_path, f'[scenario]\nfile = "{PAPER}"\nhorizon = 1.0' + grid, "b.toml")
    )
    assert by_preset.scenario == by_file.scenario
    assert by_preset.base_params.keys() == by_file.base_params.keys()
    for key, value in by_preset.base_params.items():
        np.testing.assert_array_equal(value, by_file.base_params[key])


def test_file_with_preset_or_structure_is_refused(tmp_path):
    sweep = write(tmp_path, f'[scenario]\nfile = "{PAPER}"\npreset = "paper"\n', "s.toml")
    with pytest.raises(SweepError, match=r"\[scenario\] preset: with file = .* only overrides"):
        load_sweep(sweep)


# --- the same overrides on every command ------------------------------------------------------


def test_toml_value_of_set():
    assert toml_value("12") == 12 and toml_value("inf") == float("inf")
    assert toml_value("0.3,1,1,1") == [0.3, 1, 1, 1] and toml_value("ST") == "ST"


def test_overrides_replace_scenario_set_horizon_and_parameters(tmp_path):
    net = write(tmp_path, SMALL)
    sweep = write(tmp_path, '[scenario]\npreset = "paper"\n[grid]\nc1 = [1, 2]\n', "s.toml")
    spec = load_sweep(sweep, Overrides(str(net), 0.25, (("c2", "7"),)))
    assert spec.scenario == load_scenario(net, horizon=0.25)
    assert float(spec.base_params["c2"]) == 7.0


def test_parameter_fixed_and_swept_is_refused(tmp_path):
    sweep = write(tmp_path, "[parameters]\nc1 = 5\n[grid]\nc1 = [1, 2]\n", "s.toml")
    with pytest.raises(SweepError, match=r"\[parameters\] c1: also swept by \[grid\] c1"):
        load_sweep(sweep)
    sweep = write(tmp_path, "[grid]\nc1 = [1, 2]\n", "s.toml")
    with pytest.raises(SweepError, match=r"--set c1: also swept by \[grid\] c1; fix it or sweep"):
        load_sweep(sweep, Overrides(sets=(("c1", "5"),)))
    agent = write(tmp_path, "[grid]\n'Gamma_bar[2]' = [0.5, 1.0]\n", "a.toml")
    load_sweep(agent, Overrides(sets=(("Gamma_bar[1]", "0.3"),)))  # another agent: fine
    with pytest.raises(SweepError, match=r"--set Gamma_bar\[2\]: also swept"):
        load_sweep(agent, Overrides(sets=(("Gamma_bar[2]", "0.3"),)))


def test_search_and_tune_files_take_the_overrides(tmp_path):
    net = write(tmp_path, SMALL)
    search = write(
        tmp_path,
        "[search]\nbudget = 64\nbatch = 32\n[search.axes]\nc1 = { low = 1.0, high = 5.0 }\n",
        "x.search.toml",
    )
    spec = load_search(search, Overrides(str(net), 0.5, (("c2", "3"),)))
    assert spec.sweep.scenario == load_scenario(net, horizon=0.5)
    based = load_search(search, Overrides(sets=(("c1", "2"),)))  # the search's base point
    assert float(based.sweep.base_params["c1"]) == 2.0
    tune = write(
        tmp_path,
        "[objective]\nlambda = 0.1\n[tune.c1]\nlower = 1.0\nupper = 20.0\n"
        "[optimizer]\nsteps = 2\n[evaluate]\nseeds = [9]\n",
        "t.toml",
    )
    tuned = load_spec(tune, Overrides(str(net), sets=(("c2", "3"),)), horizon=0.5)
    assert tuned.scenario.n_agents == 3 and tuned.scenario.horizon == 0.5


def test_scenario_and_preset_together_are_refused(capsys):
    assert main(["simulate", "--scenario", str(PAPER), "--preset", "paper"]) == 2
    assert "give --scenario FILE or --preset NAME, not both" in capsys.readouterr().err


def test_scenario_command_shows_the_network(tmp_path, capsys):
    assert main(["scenario", str(write(tmp_path, SMALL)), "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    (mode,) = doc["modes"]
    assert mode["parent"] == [0, 1, 2] and mode["X1"] == [1, 2] and mode["X2"] == [3]
    assert main(["scenario", str(PAPER)]) == 0
    out = capsys.readouterr().out
    assert "mode 2 from t = 19 s" in out and "structurally balanced" in out


def test_scenario_error_is_a_scenario_error():
    assert issubclass(ScenarioFileError, ValueError)
    with pytest.raises(ScenarioError):
        masctl.paper_scenario(horizon=-1.0)


def test_recorded_sweep_text_holds_the_scenario_and_the_overrides(tmp_path):
    """DIR/sweep.toml is read again from the results folder (merge, pareto): a relative scenario
    file and the command-line overrides must survive the move."""
    (tmp_path / "nets").mkdir()
    write(tmp_path / "nets", SMALL)
    sweep = write(tmp_path, '[scenario]\nfile = "nets/net.toml"\n[grid]\nc1 = [1, 2]\n', "s.toml")
    spec = load_sweep(sweep, Overrides(horizon=0.5, sets=(("c2", "7"),)))
    elsewhere = write(tmp_path / "nets", spec.text, "recorded.toml")
    again = load_sweep(elsewhere)
    assert again.scenario == spec.scenario and again.scenario.horizon == 0.5
    assert again.columns() == spec.columns() and float(again.base_params["c2"]) == 7.0
    assert again.text == spec.text  # the record is a fixed point: it resumes as itself
    plain = write(tmp_path, '[scenario]\npreset = "paper"\n[grid]\nc1 = [1, 2]\n', "p.toml")
    assert load_sweep(plain).text == plain.read_text()  # a preset file is recorded as written


def test_every_shipped_scenario_file_round_trips_through_its_table():
    import tomllib

    from masctl.model.scenario_file import parse_scenario, scenario_table, toml_text

    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        scenario = load_scenario(path)
        text = toml_text(scenario_table(scenario))
        assert parse_scenario(tomllib.loads(text), str(path), path.parent) == scenario


def test_every_agent_following_the_leader_has_no_parent_weights():
    """A network in which the leader feeds every agent has no agent parents at all."""
    import jax.numpy as jnp

    from masctl.model.clock import step_clocks

    text = SMALL.replace(
        "leader_edges = [[1, 1.0]]", "leader_edges = [[1, 1.0], [2, -1.0], [3, 1.0]]"
    )
    scenario = load_scenario_text(text.replace("edges = [[1, 2, 1.0], [2, 3, -1.0]]", "edges = []"))
    clocks = step_clocks(scenario, 0, jnp.float32)
    assert clocks.parent_weights.shape == (3, 0, 3, 1)
    assert clocks.leader_weight[0, :, 0].tolist() == [1.0, -1.0, 1.0]


def test_memory_estimate_of_a_large_network_grows_linearly_in_the_agents():
    """The limits check sizes a 1,000-agent tree before any work: the clock tables hold a few
    values per agent (and per weighted parent), not M² (which would refuse M = 4,096)."""
    from masctl.engine import limits

    sizes = {}
    for m in (1024, 4096):
        mode = networks.with_magnitude(networks.tree(m, 3), 1.0)
        scenario = masctl.Scenario(
            topology=(mode,), initial_state=((0.1, 0.2),) * m, faults=masctl.Faults.none(m)
        ).validated()
        sizes[m] = limits.call_bytes(scenario, 64, 4)
    for item in sizes[1024]:
        assert sizes[4096][item] <= 4.01 * sizes[1024][item], item
    assert sizes[4096]["clock tables"] < 20 * 4096 * 250 * 3 * 4


def test_largest_magnitude_stays_out_of_ynnpack_and_equals_the_max():
    """The divergence check's max over a run's states: a small leaf is one plain reduce, a large
    network's leaf is halved by elementwise maxima first, so no reduce reaches XLA's YNNPACK
    offload (which keeps the step loop from being one function): the same value, NaN
    propagated."""
    import jax
    import jax.numpy as jnp

    from masctl.engine.simulation import INLINE_REDUCE_ELEMENTS, _max_rows

    rng = np.random.default_rng(0)
    for rows in (1, 2, 3, 7, 56, 113):
        x = rng.normal(size=(rows, 64)).astype(np.float32)
        np.testing.assert_array_equal(_max_rows(jnp.asarray(x)), x.max(axis=0))
    x[17, 2] = np.nan
    assert np.isnan(np.asarray(_max_rows(jnp.asarray(x)))[2])

    def compiled(f, rows):
        return jax.jit(f).lower(jnp.zeros((rows, 64), jnp.float32)).compile().as_text()

    small = INLINE_REDUCE_ELEMENTS // 64
    one = jax.jit(_max_rows).lower(jnp.zeros((small, 64), jnp.float32)).as_text()
    assert one.count("stablehlo.reduce") == 1 and "slice" not in one  # one reduce, as jnp.max
    assert "__ynn_fusion" not in compiled(lambda x: _max_rows(jnp.abs(x)), 16 * small)


def test_resume_refuses_another_scenario_and_accepts_a_comment_only_edit(tmp_path, capsys):
    """A sweep that names a scenario file resumes after edits to comments of either file, and
    is refused once the scenario's network changes (one results table, one network)."""
    net = write(tmp_path, SMALL.replace("horizon = 1.0", "horizon = 0.02"))
    sweep = write(
        tmp_path,
        '[scenario]\nfile = "net.toml"\nintegrator = "euler"\n[grid]\nc1 = [10.0, 20.0]\n',
        "s.toml",
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 0
    sweep.write_text("# the same sweep\n" + sweep.read_text())
    net.write_text(net.read_text().replace("[initial]", "[initial]   # where they start"))
    assert main(["sweep", str(sweep), "--out", str(out), "--resume", "--quiet"]) == 0
    assert "0 chunks run, 1 already done" in capsys.readouterr().out
    net.write_text(net.read_text().replace("[2, 3, -1.0]", "[2, 3, 1.0]"))
    assert main(["sweep", str(sweep), "--out", str(out), "--resume", "--quiet"]) == 2
    assert "what differs: spec.scenario.topology[0].edges" in capsys.readouterr().err
