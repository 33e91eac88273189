"""``masctl simulate`` from the command line: JSON output, the table, clear errors."""

import json

import pytest

from masctl.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_is_one_object_with_the_documented_keys(capsys):
    code, out, _ = run_cli(
        capsys,
        "simulate",
        "--horizon",
        "0.05",
        "--json",
        "--trigger",
        "FT",
        "--set",
        "c1=12",
        "--seed",
        "3",
    )
    assert code == 0
    data = json.loads(out)  # exactly one JSON document on stdout
    assert set(data) >= {"agents", "diverged", "parameters", "scenario"}
    assert [a["agent"] for a in data["agents"]] == [1, 2, 3, 4]
    for row in data["agents"]:
        assert set(row) == {
            "agent",
            "mae",
            "mae_true",
            "triggers",
            "min_inter_event",
            "mean_inter_event",
        }
        assert row["mae"] > 0 and row["triggers"] >= 1
    assert data["parameters"]["H"] == 0.0 and data["parameters"]["c1"] == 12.0
    assert data["diverged"] is False and data["scenario"]["steps"] == 50


def test_table_has_one_row_per_agent(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--horizon", "0.05", "--no-noise", "--no-observer")
    assert code == 0
    rows = [line for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 4 and "mae_true" in out


@pytest.mark.parametrize(
    "setting,fragment",
    [
        ("cc1=3", "unknown parameter 'cc1'. Did you mean 'c1'?"),
        ("Delta0=2", "parameter 'Delta0' = 2.0: allowed values are a number in the open interval"),
        ("c1", "expected NAME=VALUE"),
        ("Gamma_bar=1,2", "one value per agent (4 values)"),
    ],
)
def test_bad_set_exits_nonzero_naming_the_parameter(capsys, setting, fragment):
    code, out, err = run_cli(capsys, "simulate", "--horizon", "0.05", "--set", setting)
    assert code == 2 and out == ""
    assert fragment in err


def test_bad_scenario_value_is_refused(capsys):
    code, _, err = run_cli(capsys, "simulate", "--horizon", "-1")
    assert code == 2 and "horizon = -1.0" in err
