"""Refusals found by hostile probes of the finished tool: each input is refused in one line that
names it (a `masctl.MasctlError`, exit status 2), never a traceback or a silent result. Host side:
nothing here compiles."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import masctl
from masctl.base.errors import MasctlError
from masctl.cli import main
from masctl.files.store import identity
from masctl.model.scenario import ScenarioError
from masctl.model.scenario_file import load_scenario

BASE = """\
agents = 3
horizon = 0.2
{extra}
[initial]
default = [0.1, 0.2]
[[modes]]
start = 0.0
leader_edges = [[1, 1.0]]
edges = [[1, 2, 1.0], [2, 3, -1.0]]
{tables}
"""


def scenario_file(tmp_path: Path, extra: str = "", tables: str = "") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(BASE.format(extra=extra, tables=tables))
    return path


def one_line_refusal(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("dt", ["1e-320", "5e-324"])
def test_a_denormal_dt_is_refused_not_overflowed(tmp_path, capsys, dt):
    err = one_line_refusal(capsys, ["scenario", str(scenario_file(tmp_path, f"dt = {dt}"))])
    assert "dt = " in err and "more steps than a number holds" in err
    err = one_line_refusal(capsys, ["simulate", "--dt", dt, "--horizon", "1"])
    assert "allowed: a step whose count fits the run's limit (--max-steps)" in err
    with pytest.raises(ScenarioError, match="steps"):
        masctl.paper_scenario(horizon=0.2, dt=float(dt))


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ("[[faults.sensor]]\nagents = [1]\nonset = 0.1\ngain = 0.0", "sensor_gain = 0"),
        (
            "[[faults.actuator]]\nagents = [2]\nonset = 0.1\nefficiency = 0.0",
            "actuator_efficiency = 0",
        ),
        (
            "[[faults.actuator]]\nagents = [3]\nonset = 0.1\nefficiency = -0.5",
            "actuator_efficiency = -0.5 (agent 3)",
        ),
    ],
)
def test_a_fault_the_known_bounds_cannot_follow_is_refused_by_the_file_check(
    tmp_path, capsys, table, key
):
    """The check command refuses what every run would (a zero Γ̄ or a non-positive η̄ divides
    the control law), naming the fault, not the derived bound."""
    path = scenario_file(tmp_path, tables="[faults]\n" + table)
    err = one_line_refusal(capsys, ["scenario", str(path)])
    assert f"faults.{key}" in err and "known bound" in err, err
    # a fault that never comes (onset inf) asks nothing of the bounds
    fine = table.replace("onset = 0.1", "onset = inf")
    assert load_scenario(scenario_file(tmp_path, tables="[faults]\n" + fine)).n_agents == 3


def test_a_leader_term_out_of_range_is_named_by_its_key(tmp_path, capsys):
    path = scenario_file(tmp_path, tables="[leader]\nterms = [[0.8, 1.0], [1.0, 1e7]]")
    err = one_line_refusal(capsys, ["scenario", str(path)])
    assert "leader terms[2].frequency: 10000000.0" in err


def test_a_leader_term_that_is_not_a_number_is_named_by_its_key(tmp_path, capsys):
    path = scenario_file(
        tmp_path, tables="[leader]\nterms = [{ amplitude = nan, frequency = 1.0 }]"
    )
    err = one_line_refusal(capsys, ["scenario", str(path)])
    assert "[leader] terms[1].amplitude: nan" in err


def test_initial_rows_against_the_topology_are_named_before_the_faults():
    chain = masctl.model.networks.chain(3)
    bad = masctl.Scenario(
        topology=(chain,), initial_state=((0.1, 0.2),) * 2, faults=masctl.Faults.none(3)
    )
    with pytest.raises(ScenarioError, match="topology has 3 agents but initial_state has 2"):
        bad.validated()


def write_table(folder: Path, text: str) -> Path:
    folder.mkdir()
    (folder / "results.csv").write_text(text)
    return folder


def test_load_results_refuses_what_it_cannot_read_as_masctl_errors(tmp_path):
    for path in (tmp_path / "nope", 5, Path(__file__).parent.parent / "README.md"):
        with pytest.raises(MasctlError) as info:
            masctl.load_results(path)
        assert "\n" not in str(info.value)
    handmade = write_table(
        tmp_path / "hand",
        "run,point,seed,mae_1,triggers_1,diverged\n0,0,0,0.1,10,0\n1,1,0,abc,12,0\n",
    )
    with pytest.raises(MasctlError, match="line 3, column mae_1: 'abc' is not a number"):
        masctl.load_results(handmade)
    partial = write_table(
        tmp_path / "partial", "run,point,seed,mae_1,triggers_1,diverged\n0,0,0,0.1,10,0\n"
    )
    assert list(masctl.load_results(partial).mae_1) == [0.1]  # wide: as the file has it
    with pytest.raises(MasctlError, match="no column mae_true_1"):
        masctl.load_results(partial, long=True)


def test_pareto_names_a_results_csv_that_is_not_a_file(tmp_path, capsys):
    folder = tmp_path / "f"
    (folder / "results.csv").mkdir(parents=True)
    err = one_line_refusal(capsys, ["pareto", str(folder)])
    assert "results.csv: not a regular file; remove it" in err
    (folder / "results.csv").rmdir()
    (folder / "results.csv").symlink_to("/dev/zero")
    assert "not a regular file" in one_line_refusal(capsys, ["pareto", str(folder)])


def test_run_refuses_a_key_that_is_not_a_typed_key():
    scenario = masctl.paper_scenario(horizon=0.01)
    for key in (0, None, "seed"):
        with pytest.raises(masctl.ParameterError, match="allowed: one typed PRNG key"):
            masctl.run(scenario, scenario.default_params(), key)


def test_a_resume_refusal_names_the_changed_plug_in():
    then = {"environment": {"plugins": [{"name": "hplug", "sha256": "a", "helpers": ""}]}}
    now = {"environment": {"plugins": [{"name": "hplug", "sha256": "b", "helpers": ""}]}}
    text = identity.describe(identity.differences(then, now))
    assert text.startswith('environment.plugins["hplug"].sha256: "a" then, "b" now')


def test_re_exporting_a_csv_says_why_force_is_needed(tmp_path, capsys):
    path = scenario_file(tmp_path)
    target = tmp_path / "edges.csv"
    assert main(["scenario", str(path), "--export", str(target)]) == 0
    capsys.readouterr()
    err = one_line_refusal(capsys, ["scenario", str(path), "--export", str(target)])
    assert "a CSV file carries no mark of who wrote it" in err
    assert math.isfinite(len(target.read_text()))
