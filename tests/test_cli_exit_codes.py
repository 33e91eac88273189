"""Every command through the command line: exit status 0 on success, 2 with a message (no
traceback) on input a user can type wrong; every ``--json`` and JSON file strict (NaN and
infinity written as null), including a diverged run and an RT run (H = inf).

The runs share one compiled shape (0.02 s, Euler, one device) with tests/test_sweep_rows.py's.
"""

from __future__ import annotations

import pytest
from strict_json import loads

from masctl.cli import main

TINY = ["--horizon", "0.02", "--integrator", "euler"]
SWEEP = """\
[scenario]
horizon = 0.02
integrator = "euler"

[grid]
trigger = { values = ["RT", "ST"] }
filter_a1 = [100.0, 200.0, 1e5]
"""


def run(capsys, *argv):
    """``(exit status, stdout, stderr)`` of one command; argparse's own refusals (SystemExit)
    count as an exit status like any other."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def test_simulate_json_of_a_diverged_run_is_strict(capsys):
    code, out, _ = run(capsys, "simulate", *TINY, "--json", "--set", "filter_a1=1e5")
    assert code == 0
    data = loads(out)
    assert data["diverged"] is True
    for row in data["agents"]:
        assert all(row[name] is None for name in row if name != "agent"), row


def test_simulate_json_of_an_rt_run_is_strict(capsys):
    code, out, _ = run(capsys, "simulate", *TINY, "--json", "--trigger", "RT", "--seed", "4")
    assert code == 0
    data = loads(out)
    assert data["parameters"]["H"] is None  # H = inf
    assert data["diverged"] is False and data["seed"] == 4
    assert all(row["triggers"] >= 1 and row["mae"] > 0 for row in data["agents"])


@pytest.mark.parametrize(
    "argv,shown",
    [
        ([], "trigger ST (H = 0.6)"),
        (["--trigger", "RT"], "trigger RT (H = inf)"),
        (
            ["--trigger", "periodic", "--set", "trigger_period=0.01"],
            "trigger periodic (every 0.01 s)",
        ),
        (
            ["--trigger", "dynamic", "--set", "trigger_theta=2"],
            "trigger dynamic (beta = 1, theta = 2,",
        ),
        (["--trigger", "continuous"], "trigger continuous"),
    ],
)
def test_simulate_table_names_the_trigger(capsys, argv, shown):
    code, out, _ = run(capsys, "simulate", *TINY, *argv)
    assert code == 0 and shown in out.splitlines()[0]


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["--horizon", "0"], "horizon = 0.0"),
        (["--dt", "0.3"], "dt = 0.3"),
        (["--preset", "nope"], "preset 'nope'"),
        (["--set", "H=-1"], "parameter 'H' = -1.0"),
        (["--set", "observer=2"], "parameter 'observer' = 2.0"),
        (["--set", "c1=abc"], "cannot read 'abc'"),
    ],
)
def test_simulate_bad_input_exits_2(capsys, argv, fragment):
    code, out, err = run(capsys, "simulate", *TINY, *argv)
    assert code == 2 and out == "" and fragment in err, err


def test_argparse_errors_exit_2_in_one_line(capsys):
    for argv in (
        ["simulate", "--integrator", "rk5"],
        ["pareto", "x", "--agent", "first"],
        ["sweep", "--chunk-size", "many"],
        ["sweep", "x.toml", "--check", "--chunk-size", "0"],
        ["simulate", "--seed", "-1"],
        ["simulate", "--trigger", "XX"],
        ["simulate", "--memory-limit", "lots"],
        ["reproduce"],
        ["nosuchcommand"],
    ):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ": error: " in err and "--help)" in err, err


@pytest.fixture
def sweep_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    return path


def test_sweep_resume_merge_and_pareto_exit_codes(sweep_file, tmp_path, capsys):
    out = tmp_path / "out"
    common = ["--chunk-size", "1", "--devices", "1", "--quiet"]
    assert run(capsys, "sweep", sweep_file, "--check")[0] == 0 and not out.exists()
    assert run(capsys, "sweep", sweep_file, "--out", out, *common)[0] == 0
    code, _, err = run(capsys, "sweep", sweep_file, "--out", out, *common)
    assert code == 2 and "--resume" in err  # the directory already holds this sweep
    code, text, _ = run(capsys, "sweep", sweep_file, "--out", out, "--resume", *common)
    assert code == 0 and "0 chunks run, 6 already done" in text
    code, text, _ = run(capsys, "sweep", "--merge", out)
    assert code == 0 and "merged" in text
    manifest = loads((out / "manifest.json").read_text())
    assert manifest["diverged_runs"] == 2 and manifest["runs"] == 6
    for name in ("parts/sweep.json", "parts/process-0.json"):
        loads((out / name).read_text())

    code, text, _ = run(capsys, "pareto", out, "--no-plot")
    assert code == 0 and "2 diverged run(s) dropped" in text
    code, _, err = run(capsys, "pareto", out, "--no-plot", "--agent", "9")
    assert code == 2 and "agent 9" in err
    code, _, err = run(capsys, "pareto", tmp_path / "empty")
    assert code == 2 and "no results.csv" in err


def test_sweep_bad_input_exits_2(sweep_file, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(SWEEP.replace("1e5", "2e5"))
    cases = [
        (["sweep"], "give a sweep FILE"),
        (["sweep", sweep_file], "--out DIR is required"),
        (["sweep", tmp_path / "missing.toml", "--out", tmp_path / "o"], "missing.toml"),
        (["sweep", sweep_file, "--out", tmp_path / "o", "--num-processes", "2"], "--coordinator"),
        (["sweep", sweep_file, "--out", tmp_path / "o", "--no-runtime"], "--no-runtime needs"),
        (["sweep", "--merge", tmp_path / "nothing"], "no sweep here"),
    ]
    for argv, fragment in cases:
        code, out, err = run(capsys, *argv)
        assert code == 2 and fragment in err, (argv, err)
    # an unfinished sweep (one process of two, no runtime) cannot be merged or resumed by
    # another sweep file
    split = ["--no-runtime", "--num-processes", "2", "--process-id", "0", "--chunk-size", "1"]
    out = tmp_path / "split"
    code, text, _ = run(
        capsys, "sweep", sweep_file, "--out", out, "--quiet", "--devices", "1", *split
    )
    assert code == 0 and "3 chunks run" in text and "--merge" in text
    code, _, err = run(capsys, "sweep", "--merge", out)
    assert code == 2 and "chunks missing" in err
    code, _, err = run(capsys, "sweep", other, "--out", out, "--resume", "--quiet")
    assert code == 2 and "another sweep" in err and 'spec.grid["filter_a1"].values[2]' in err


def test_reproduce_and_bench_bad_input_exits_2(tmp_path, capsys):
    for argv, fragment in (
        (["reproduce", "--out", tmp_path / "r", "--seeds", "0"], "--seeds 0"),
        (["reproduce", "--out", tmp_path / "r", "--horizon", "-1"], "--horizon -1"),
        (["reproduce", "--out", tmp_path / "r", "--horizon", "nan"], "--horizon nan"),
        (["bench", "--batch", "0"], "--batch 0"),
        (["bench", "--repeats", "0"], "--repeats 0"),
        (["bench", "--horizon", "0"], "--horizon 0"),
    ):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == "" and fragment in err, (argv, err)
    assert not (tmp_path / "r").exists()


def test_sweep_chunk_size_zero_exits_2(sweep_file, tmp_path, capsys):
    argv = ["--out", tmp_path / "o", "--chunk-size", "0", "--devices", "1", "--quiet"]
    code, _, err = run(capsys, "sweep", sweep_file, *argv)
    assert code == 2 and "--chunk-size" in err and "'0'" in err


def test_pareto_nan_reference_exits_2(sweep_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(capsys, "sweep", sweep_file, "--out", out, "--devices", "1", "--quiet")[0] == 0
    code, _, err = run(capsys, "pareto", out, "--no-plot", "--ref", "1", "nan")
    assert code == 2 and "--ref" in err
