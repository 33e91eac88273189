"""Sweep axes over the structure (``[structure]``): networks, fault placements and onsets, mode
starts and initial states, crossed with the gain points; each structure's rows are those of a
sweep written for that structure alone, and ``pareto --across`` pools them."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from masctl.experiments.fronts import run_pareto
from masctl.experiments.sweep import SweepError, parse_sweep, run_sweep
from masctl.experiments.sweep.structure import networks_text
from masctl.files.store.identity import digest
from masctl.model import networks

HEAD = """
[scenario]
preset = "paper"
horizon = 0.1
"""


def spec_of(text: str, tmp_path=None):
    source = str((tmp_path or ".") / "x.toml") if tmp_path is not None else "x.toml"
    return parse_sweep(HEAD + text, source)


def rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def metrics_of(row: dict) -> dict:
    return {k: v for k, v in row.items() if k.startswith(("mae", "triggers", "min_", "diverged"))}


def test_structure_points_are_crossed_outermost_with_the_gain_points():
    spec = spec_of(
        """
[structure]
sensor_agents = [1, [2, 3]]
sensor_onset = [0.02, 0.05, 0.08]
[grid]
c1 = [10.0, 12.0]
[run]
seeds = 2
"""
    )
    assert (spec.n_structures, spec.n_gain_points, spec.n_points, spec.n_runs) == (6, 2, 12, 24)
    assert spec.columns()[:3] == ["sensor_agents", "sensor_onset", "c1"]
    design = spec.design(np.arange(12))
    assert list(design.columns["sensor_agents"][:6]) == ["1"] * 6
    assert list(design.columns["sensor_agents"][6:]) == ["2+3"] * 6
    np.testing.assert_array_equal(
        design.columns["sensor_onset"][:6], [0.02, 0.02, 0.05, 0.05, 0.08, 0.08]
    )
    np.testing.assert_array_equal(design.columns["c1"], [10.0, 12.0] * 6)
    scenario = spec.scenario_of(1)  # structure 1: the sensor fault on agent 1, onset 0.05
    assert scenario.faults.sensor_onset == (0.05, math.inf, math.inf, math.inf)
    moved = spec.scenario_of(3)  # structure 3: on agents 2 and 3, onset 0.02
    assert moved.faults.sensor_onset == (math.inf, 0.02, 0.02, math.inf)
    assert moved.faults.sensor_gain == (1.0, 0.34, 0.34, 1.0)
    assert moved.faults.sensor_bias == (0.0, 0.28, 0.28, 0.0)
    assert moved.faults.actuator_onset == spec.scenario.faults.actuator_onset


def test_a_structures_known_bounds_follow_its_faults_and_the_files_parameters_stay_on_top():
    spec = spec_of(
        """
[parameters]
"Gamma_bar[4]" = 0.5
[structure]
sensor_agents = "each"
"""
    )
    assert spec.n_structures == 4
    for s in range(4):
        expected = np.ones(4)
        expected[s] = 0.34
        expected[3] = 0.5  # the file's own value wins
        np.testing.assert_array_equal(spec.params_of(s)["Gamma_bar"], expected)


ROOT = Path(__file__).resolve().parents[1]


def _paper_file(tmp_path, sensor_agent: int) -> str:
    """scenarios/paper.toml (the paper's scenario, written by hand) with its sensor fault on
    ``sensor_agent`` and the onset 0.05 s, edited as text, not by the code under test."""
    text = (ROOT / "scenarios" / "paper.toml").read_text()
    text = text.replace("agents = [1]\nonset = 15.0", f"agents = [{sensor_agent}]\nonset = 0.05")
    assert f"agents = [{sensor_agent}]\nonset = 0.05" in text
    path = tmp_path / f"moved{sensor_agent}.toml"
    path.write_text(text)
    return path.name


def test_each_structures_rows_are_a_sweep_of_that_structure_alone(tmp_path):
    grid = "[grid]\nc1 = [10.0, 14.0]\n[run]\nseeds = 2\n"
    study = tmp_path / "study.toml"
    study.write_text(HEAD + "[structure]\nsensor_agents = [3, 1]\nsensor_onset = [0.05]\n" + grid)
    run_sweep(study, tmp_path / "study", progress=False, chunk_size=3)
    table = rows(tmp_path / "study" / "results.csv")
    assert [r["sensor_agents"] for r in table] == ["3"] * 4 + ["1"] * 4
    for k, agent in enumerate((3, 1)):
        alone = tmp_path / f"alone{agent}.toml"
        scenario = f'[scenario]\nfile = "{_paper_file(tmp_path, agent)}"\nhorizon = 0.1\n'
        alone.write_text(scenario + grid)
        run_sweep(alone, tmp_path / f"alone{agent}", progress=False)
        expected = rows(tmp_path / f"alone{agent}" / "results.csv")
        got = table[4 * k : 4 * k + 4]
        assert [metrics_of(r) for r in got] == [metrics_of(r) for r in expected]
        assert [r["c1"] for r in got] == [r["c1"] for r in expected]


def test_generated_networks_are_reproduced_from_the_file_and_kept_in_the_folder(tmp_path):
    spec = spec_of(
        """
[structure]
network = { generate = "tree", samples = 3, seed = 11, camps = [2, 2] }
"""
    )
    assert spec.columns() == ["network"]
    text = networks_text(spec)
    assert text is not None
    lines = text.splitlines()
    assert lines[0] == "network,mode,start,from,to,weight"
    for j in range(3):
        # independently: the generator with seed 11 + j, camps 1-2 and 3-4
        mode = networks.with_camps(
            networks.tree(4, 11 + j), networks.camp_signs([[1, 2], [3, 4]], 4)
        )
        expected = {(0, i + 1, w) for i, w in enumerate(mode.leader_weights) if w != 0}
        expected |= {(b + 1, a + 1, w) for a, b, w in mode.edges}
        got = {
            (int(f), int(t), float(w))
            for net, _, _, f, t, w in (line.split(",") for line in lines[1:])
            if int(net) == j
        }
        assert got == expected
        assert spec.scenario_of(j).topology == (mode,)
    assert len({spec.scenario_of(j).topology for j in range(3)}) == 3


def test_a_folder_keeps_its_networks_and_structure_is_part_of_the_identity(tmp_path):
    from masctl.experiments.sweep.store import sweep_identity

    net = '[structure]\nnetwork = {{ generate = "tree", samples = 2, seed = {seed} }}\n'
    a, b = spec_of(net.format(seed=1)), spec_of(net.format(seed=2))
    assert digest(sweep_identity(a, False)) != digest(sweep_identity(b, False))
    path = tmp_path / "nets.toml"
    path.write_text(HEAD + net.format(seed=1) + "[grid]\nc1 = [10.0, 12.0]\n")
    run_sweep(path, tmp_path / "out", progress=False)
    assert (tmp_path / "out" / "networks.csv").read_text() == networks_text(a)
    other = tmp_path / "other.toml"
    other.write_text(HEAD + net.format(seed=2) + "[grid]\nc1 = [10.0, 12.0]\n")
    with pytest.raises(SweepError, match="another|different"):
        run_sweep(other, tmp_path / "out", progress=False, resume=True)


def test_pareto_across_a_structure_column_pools_its_runs(tmp_path):
    path = tmp_path / "pool.toml"
    path.write_text(
        HEAD
        + '[structure]\nsensor_agents = "each"\n[grid]\nvarpi1 = [0.04, 0.16]\n[run]\nseeds = 2\n'
    )
    run_sweep(path, tmp_path / "out", progress=False)
    table = rows(tmp_path / "out" / "results.csv")
    for worst in (False, True):
        report = run_pareto(
            tmp_path / "out", across=["sensor_agents"], worst_case=worst, plot=False
        )
        assert len(report.points.x) == 2  # the two gain points, each over 4 placements x 2 seeds
        for varpi1 in ("0.04", "0.16"):
            mine = [r for r in table if r["varpi1"] == varpi1]
            assert len(mine) == 8
            x = [float(r["triggers_1"]) for r in mine]
            y = [float(r["mae_1"]) for r in mine]
            k = [
                i
                for i, v in enumerate(report.points.columns["varpi1"])
                if float(v) == float(varpi1)
            ]
            assert len(k) == 1
            assert report.points.x[k[0]] == pytest.approx(max(x) if worst else np.mean(x))
            assert report.points.y[k[0]] == pytest.approx(max(y) if worst else np.mean(y))
    with pytest.raises(ValueError, match="--across seed: not a swept column"):
        run_pareto(tmp_path / "out", across=["seed"], plot=False)
    twice = run_pareto(tmp_path / "out", across=["sensor_agents"] * 2, plot=False)
    first = twice.front_csv.read_text().splitlines()[0]
    assert first == "# view: agent = 1, mean over seeds and sensor_agents"


@pytest.mark.parametrize(
    ("structure", "message"),
    [
        ('sensor_agents = "some"', "sensor_agents"),
        ("sensor_agents = [5]", "agent numbers 1..4"),
        ("sensor_agents = [[]]", "no fault at all"),
        ("sensor_agents = [[1, 1]]", "one agent twice"),
        ("sensor_agents = [true]", "agent numbers"),
        ("sensor_agents = []", "non-empty list"),
        ("sensor_onset = [-1.0]", "sensor_onset"),
        ("sensor_onset = [nan]", "sensor_onset"),
        ('sensor_onset = ["soon"]', "sensor_onset"),
        ("mode_start = [20.0]", "horizon"),
        ("mode_start = [[0.05, 0.06]]", "mode_start"),
        ("mode_start = [0.0]", "mode_start"),
        ('network = { generate = "ring", samples = 2 }', "samples = 1"),
        ('network = { generate = "tree", samples = 0 }', "samples"),
        ('network = { generate = "tree", samples = 2, seed = -1 }', "seed"),
        ('network = { generate = "tre" }', "did you mean"),
        ("network = { samples = 2 }", "generate"),
        ('network = { generate = "tree", camps = [1, 1] }', "camps"),
        ('network = { generate = "tree", bogus = 1 }', "bogus"),
        ('network = ["missing.toml"]', "missing.toml"),
        ("network = [1]", "scenario file"),
        ("network = 3", "non-empty list"),
        ("initial = { low = [0.0], high = [1.0], samples = 2 }", "2 numbers"),
        ("initial = { low = [1.0, 1.0], high = [0.0, 0.0], samples = 2 }", "low < high"),
        ("initial = { low = [0.0, 0.0], high = [1.0, 1.0] }", "samples"),
        ("initial = [0.0, 1.0]", "initial"),
        ("faulty = [1]", "unknown"),
        ('sensor_agents = "Each"', '"each", or a non-empty list of agent numbers 1..4'),
        ("sensor_agents = [1, 1]", "sensor_agents[2]: the same value as sensor_agents[1]"),
        ("actuator_agents = [[1, 2], [2, 1]]", "actuator_agents[2]: the same value"),
        ("sensor_onset = [0.05, 0.05]", "sensor_onset[2]: the same value"),
        ("mode_start = [0.05, [0.05]]", "mode_start[2]: the same value"),
        ("sensor_onset = [0.2]", "onsets <= the horizon 0.1 s"),
        ("actuator_onset = [1e308]", "actuator_onset[1]: 1e+308; allowed: onsets <= the horizon"),
        ("mode_start = [1e308]", "starts <= the horizon 0.1 s"),
        (
            "initial = { low = [0.0, 0.0], high = [1e308, 1.0], samples = 2 }",
            "initial.high: 1e+308",
        ),
        ("initial = { low = [-1e7, 0.0], high = [0.0, 1.0], samples = 2 }", "initial.low: -1"),
        ("initial = { low = [0.0, 0.0], high = [1.0, 1.0] }", "initial.samples: missing"),
        ('network = { generate = "digraph", extra_edges = 1000000 }', "network: extra_edges"),
        ('network = { generate = "tree" }\nmode_start = [0.05]', "the networks have one mode"),
        ('network = ["a\\u0000.toml"]', "network[1]: 'a\\x00.toml': not a usable path"),
        ("network = [{ agents = 4, modes = 3 }]", "network[1] [initial]"),
        ("sensor_onset = [[0.02, inf]]", "2 onsets; allowed: one number or 4"),
        ("sensor_onset = [[inf, inf, inf, inf]]", "at least one agent"),
        ("sensor_agents = [1]\nsensor_onset = [[0.02, inf, 0.03, inf]]", "drop sensor_agents"),
        ("sensor_onset = [[0.02, inf, 0.5, inf]]", "inf for a healthy agent"),
        ("sensor_onset = [[0.02, -1.0, 0.03, inf]]", "sensor_onset[1]"),
        ("initial = [[0.1]]", "initial[1][1]"),
        ("initial = [[[0.1, 0.1]]]", "or 4 rows of 2"),
        ("initial = [[0.1, nan]]", "initial[1]"),
        ("initial = [[0.1, 1e9]]", "magnitude"),
        ("initial = [[0.1, 0.2], [0.1, 0.2]]", "the same value"),
        ("initial = []", "non-empty"),
    ],
)
def test_a_bad_structure_axis_is_refused_naming_it(structure, message):
    with pytest.raises(SweepError) as info:
        spec_of(f"[structure]\n{structure}\n")
    assert message in str(info.value)
    assert "[structure]" in str(info.value)


def test_generators_that_draw_nothing_take_no_seed():
    for kind in ("ring", "chain", "star"):
        spec = spec_of(f'[structure]\nnetwork = {{ generate = "{kind}", weight = 2.0 }}\n')
        expected = networks.with_magnitude(getattr(networks, kind)(4), 2.0)
        assert spec.scenario_of(0).topology == (expected,)
        with pytest.raises(SweepError, match="network.seed: not a parameter"):
            spec_of(f'[structure]\nnetwork = {{ generate = "{kind}", seed = 1 }}\n')


def test_a_results_column_names_every_start_time_to_the_last_digit(tmp_path):
    three = "agents = 4\n[initial]\ndefault = [0.1, 0.1]\n" + "".join(
        f'[[modes]]\nstart = {t}\ngenerate = "{kind}"\n'
        for t, kind in ((0.0, "chain"), (5.0, "ring"), (9.0, "star"))
    )
    (tmp_path / "three.toml").write_text(three)
    starts = "[[0.0123456781, 0.05], [0.0123456782, 0.05]]"
    spec = spec_of(f'[structure]\nnetwork = ["three.toml"]\nmode_start = {starts}\n', tmp_path)
    column = list(spec.design(np.arange(2)).columns["mode_start"])
    assert column == ["0.0123456781+0.05", "0.0123456782+0.05"]


def test_the_recorded_sweep_holds_its_network_files_and_reads_back_anywhere(tmp_path):
    (tmp_path / "b.toml").write_text(
        (ROOT / "scenarios" / "paper.toml")
        .read_text()
        .replace(
            "[[1, 2, 1.0], [1, 3, -1.0], [1, 4, -1.0]]", "[[1, 2, 1.0], [2, 3, 1.0], [3, 4, -1.0]]"
        )
    )
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.toml").write_text((ROOT / "scenarios" / "paper.toml").read_text())
    spec = spec_of('[structure]\nnetwork = ["sub/a.toml", "b.toml"]\n', tmp_path)
    assert "a.toml" not in spec.text and "b.toml" not in spec.text  # no path left to resolve
    elsewhere = parse_sweep(spec.text, str(tmp_path / "elsewhere" / "sweep.toml"))
    assert elsewhere.structure == spec.structure
    assert elsewhere.scenario == spec.scenario
    assert elsewhere.text == spec.text  # read again, the record is kept as it is
    from masctl.experiments.sweep.store import sweep_identity

    assert digest(sweep_identity(elsewhere, False)) == digest(sweep_identity(spec, False))
    with pytest.raises(SweepError, match=r"network\[2\]: the same value as network\[1\]"):
        spec_of('[structure]\nnetwork = ["b.toml", "b.toml"]\n', tmp_path)


def test_a_design_too_large_is_refused_by_its_counts_before_any_value_is_checked(monkeypatch):
    from masctl.experiments.sweep import parse

    def no_checks(*args):
        raise AssertionError("values checked before the design's size")

    monkeypatch.setattr(parse, "check_scenarios", no_checks)
    with pytest.raises(SweepError, match=r"structures x 100,000 points x 1,000 seeds\)"):
        spec_of(
            "[structure]\ninitial = { low = [0.0, 0.0], high = [1.0, 1.0], samples = 100 }\n"
            "[grid]\nc1 = { linspace = [5.0, 30.0, 100000] }\n[run]\nseeds = 1000\n"
        )


def test_across_takes_distinct_names_and_never_a_column_it_also_groups_by():
    from masctl.experiments.fronts import across_columns

    assert across_columns("network", None, None) == ("network",)
    assert across_columns(["a", "b", "a"], "c", "d") == ("a", "b")
    with pytest.raises(ValueError, match="--by a and --across a: a pooled column"):
        across_columns(["a"], "a", None)
    with pytest.raises(ValueError, match="--color-by b and --across b"):
        across_columns(["a", "b"], None, "b")


def test_a_structure_axis_needs_what_it_moves_and_a_shape_it_keeps(tmp_path):
    with pytest.raises(SweepError, match="no sensor fault to move"):
        parse_sweep(_no_faults() + "[structure]\nsensor_agents = [1]\n", "x.toml")
    with pytest.raises(SweepError, match="no actuator fault"):
        parse_sweep(_no_faults() + "[structure]\nactuator_onset = [1.0]\n", "x.toml")
    five = tmp_path / "five.toml"
    five.write_text(
        'agents = 5\n[initial]\ndefault = [0.1, 0.1]\n[[modes]]\nstart = 0.0\ngenerate = "chain"\n'
    )
    path = str(tmp_path / "x.toml")
    with pytest.raises(SweepError, match="5 agents; allowed: the scenario's 4"):
        parse_sweep(HEAD + '[structure]\nnetwork = ["five.toml"]\n', path)
    search = "[search]\naxes = { c1 = { low = 5.0, high = 30.0 } }\n"
    spec = parse_sweep(HEAD + "[structure]\nsensor_onset = [0.05]\n" + search, path)
    assert spec.search is not None and spec.n_structures == 1  # a search's points run on each


def _no_faults() -> str:
    return (
        "[scenario]\nagents = 4\nhorizon = 0.1\n[scenario.initial]\ndefault = [0.1, 0.1]\n"
        '[[scenario.modes]]\nstart = 0.0\ngenerate = "chain"\n'
    )


def test_the_per_value_figure_shows_each_values_mean_and_range_over_its_runs(tmp_path):
    from masctl.analysis.plots.studies import per_value, plot_per_value, plot_spread

    table = {
        "sensor_agents": np.asarray(["1", "1", "2", "2", "3"], dtype=object),
        "diverged": np.asarray([0, 0, 0, 0, 1.0]),
        "mae_1": np.asarray([1.0, 3.0, 2.0, 2.0, 9.0]),
        "mae_2": np.asarray([3.0, 5.0, 6.0, 2.0, 9.0]),
        "triggers_1": np.asarray([10.0, 20.0, 5.0, 5.0, 1.0]),
        "triggers_2": np.asarray([1.0, 2.0, 5.0, 7.0, 1.0]),
    }
    stats = per_value(table, "sensor_agents")
    assert list(stats["value"]) == ["1", "2", "3"]
    np.testing.assert_allclose(stats["mae_mean"][:2], [3.0, 3.0])  # (2 + 4) / 2, (4 + 2) / 2
    np.testing.assert_allclose(stats["worst_high"][:2], [5.0, 6.0])
    np.testing.assert_allclose(stats["updates_low"][:2], [11.0, 10.0])
    assert np.isnan(stats["mae_mean"][2])  # its one run diverged
    saved = plot_per_value(table, "sensor_agents", tmp_path / "f.png", "t", "faulty agent")
    assert saved.exists() and saved.data["x"] == ["1", "2", "3"]
    network = np.asarray([0, 0, 1, 1])
    x, y = np.asarray([1.0, 2.0, 1.5, 3.0]), np.asarray([2.0, 1.0, 2.5, 0.5])
    spread = plot_spread(
        [("ST", network, x, y)],
        [
            (
                "ST",
                np.asarray([1.2, 2.5]),
                np.asarray([2.2, 0.8]),
                np.asarray([2.0, 0.5]),
                np.asarray([2.5, 1.0]),
            )
        ],
        tmp_path / "s.png",
        "t",
    )
    assert spread.data["ST networks"] == 2
    np.testing.assert_array_equal(spread.data["ST mean y"], [2.2, 0.8])


def test_a_search_over_structures_runs_every_point_on_each_and_pools_them(tmp_path):
    """A search file's [structure]: every proposed point runs on every structure (generation 0
    is the same points whatever the archive), each structure's rows are those of the same
    search on that structure's scenario alone, and the archive is the mean over both."""
    from masctl.experiments.search import run_search
    from masctl.experiments.search.execute import archive_of, reference_point
    from masctl.experiments.search.spec import SearchError, load_search
    from masctl.files.results import load_results

    search = (
        "[search]\nbudget = 8\nbatch = 8\nseed = 3\n"
        "[search.axes]\nc1 = { low = 5.0, high = 30.0 }\n[run]\nseeds = 1\n"
    )
    both = tmp_path / "both.search.toml"
    both.write_text(HEAD + "[structure]\nsensor_agents = [3, 1]\nsensor_onset = [0.05]\n" + search)
    run_search(both, tmp_path / "both", progress=False, plot=False)
    table = rows(tmp_path / "both" / "results.csv")
    assert len(table) == 8 and [r["sensor_agents"] for r in table[:2]] == ["3", "1"]
    assert [int(r["run"]) for r in table] == list(range(8))
    for agent in (3, 1):
        alone = tmp_path / f"alone{agent}.search.toml"
        scenario = f'[scenario]\nfile = "{_paper_file(tmp_path, agent)}"\nhorizon = 0.1\n'
        alone.write_text(
            scenario + search.replace("batch = 8", "batch = 4").replace("budget = 8", "budget = 4")
        )
        run_search(alone, tmp_path / f"alone{agent}", progress=False, plot=False)
        expected = rows(tmp_path / f"alone{agent}" / "results.csv")
        got = [r for r in table if r["sensor_agents"] == str(agent)]
        assert [metrics_of(r) for r in got] == [metrics_of(r) for r in expected]
        assert [r["c1"] for r in got] == [r["c1"] for r in expected]
    spec = load_search(both)
    loaded = load_results(tmp_path / "both" / "results.csv")
    archive = archive_of(spec, loaded, reference_point(spec, loaded))
    mae = np.asarray([float(r["mae_1"]) for r in table]).reshape(4, 2).mean(axis=1)
    np.testing.assert_allclose(archive.objectives[:, 1], mae)
    from masctl.experiments.fronts import run_pareto

    plain = run_pareto(tmp_path / "both", out=tmp_path / "plain.csv", plot=False)
    across = run_pareto(
        tmp_path / "both", out=tmp_path / "across.csv", plot=False, across="sensor_agents"
    )
    assert "sensor_agents" not in plain.points.columns  # a point has no one structure
    np.testing.assert_array_equal(plain.points.y, across.points.y)
    np.testing.assert_allclose(np.sort(plain.points.y), np.sort(mae))
    with pytest.raises(ValueError, match="--by sensor_agents: every point of this search"):
        run_pareto(tmp_path / "both", out=tmp_path / "by.csv", plot=False, by="sensor_agents")
    bad = tmp_path / "bad.search.toml"
    bad.write_text(
        both.read_text().replace("batch = 8", "batch = 3").replace("budget = 8", "budget = 9")
    )
    with pytest.raises(SearchError, match="multiple of .run. seeds = 1 x 2 structures"):
        load_search(bad)


def test_onsets_per_agent_and_listed_initial_states():
    spec = spec_of(
        """
[structure]
sensor_onset = [0.05, [0.02, inf, 0.08, inf]]
initial = [[0.1, 0.2], [[0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.4, 0.4]]]
"""
    )
    assert spec.n_structures == 4
    per_agent = spec.scenario_of(2)  # the per-agent onsets, the shared initial state
    assert per_agent.faults.sensor_onset == (0.02, math.inf, 0.08, math.inf)
    assert per_agent.faults.sensor_gain == (0.34, 1.0, 0.34, 1.0)  # the fault's magnitude moves
    assert per_agent.faults.sensor_bias == (0.28, 0.0, 0.28, 0.0)
    np.testing.assert_array_equal(spec.params_of(2)["Gamma_bar"], [0.34, 1.0, 0.34, 1.0])
    assert per_agent.initial_state == ((0.1, 0.2),) * 4
    rows_of = spec.scenario_of(1).initial_state
    assert rows_of == ((0.1, 0.1), (0.2, 0.2), (0.3, 0.3), (0.4, 0.4))
    assert spec.scenario_of(1).faults.sensor_onset == (0.05, math.inf, math.inf, math.inf)
    columns = spec.design(np.arange(4)).columns
    vector = "0.02+inf+0.08+inf"
    assert list(columns["sensor_onset"]) == [0.05, 0.05, vector, vector]
    np.testing.assert_array_equal(columns["initial"], [0, 1, 0, 1])


def test_only_a_column_that_varies_within_a_point_is_mixed():
    """A search's structure column takes several values per point (pooled by pareto); a
    sweep's structure and gain columns take one value per point."""
    from masctl.experiments.fronts import mixed_columns

    search = {"run": np.arange(4.0), "point": np.array([0, 0, 1, 1]), "seed": np.zeros(4)}
    search |= {"sensor_agents": np.array([3.0, 1, 3, 1]), "c1": np.array([5.0, 5, 9, 9])}
    search |= {"mae_1": np.ones(4), "triggers_1": np.ones(4), "diverged": np.zeros(4)}
    assert mixed_columns(search) == ("sensor_agents",)
    sweep = dict(search, point=np.arange(4))
    assert mixed_columns(sweep) == ()
