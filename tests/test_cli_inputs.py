"""Inputs a user can type and outputs nothing may throw away: exact refusals (exit status 2,
no traceback), no silent overwrites, results printed or written before anything optional fails,
strict JSON for diverged runs. One compiled shape (a recorded 0.02 s run) plus one tuning."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from strict_json import loads as strict_loads

from masctl.cli import build_parser, main
from masctl.files.results import metric_columns, results_header
from masctl.params import ParameterError

TINY = '[scenario]\nhorizon = 0.02\nintegrator = "euler"\n[grid]\ntrigger = { values = ["FT"] }\n'


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def argparse_error(capsys, *argv) -> str:
    """The one line of an option argparse refuses, without its pointer to the help."""
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in argv])
    assert info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0].removesuffix(f" (see masctl {argv[0]} --help)")


# --- simulate: a diverged run, a failing figure, an unwritable folder -------------------------


def test_diverged_run_prints_null_json_and_draws_its_figures(capsys, tmp_path):
    code, out, _ = run(
        capsys, "simulate", "--horizon", "0.02", "--integrator", "euler", "--set", "c1=1e30",
        "--json", "--plot", tmp_path / "fig",
    )  # fmt: skip
    assert code == 0
    doc = strict_loads(out)
    assert doc["diverged"] is True and doc["agents"][0]["mae"] is None
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert names == [".masctl.json", "control.png", "inter_event.png", "outputs.png"] + [
        "tracking_errors.png"
    ]


def test_a_failing_figure_keeps_the_printed_result(capsys, tmp_path, monkeypatch):
    import masctl.analysis.plots

    def broken(result, folder):
        raise RuntimeError("disk full")

    monkeypatch.setattr(masctl.analysis.plots, "run_figures", broken)
    code, out, err = run(
        capsys, "simulate", "--horizon", "0.02", "--integrator", "euler", "--json",
        "--plot", tmp_path / "fig",
    )  # fmt: skip
    assert code == 1 and strict_loads(out)["diverged"] is False
    assert err == "masctl simulate: error: figures not written: disk full\n"


def test_plot_folders_are_checked_before_the_run(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, out, err = run(capsys, "simulate", "--plot", blocker / "sub")
    assert code == 2 and out == "" and "cannot write there (Not a directory)" in err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    code, _, err = run(capsys, "simulate", "--plot", mine)
    assert code == 2 and err == (
        f"masctl simulate: error: --plot {mine}: the folder is not empty and holds no "
        f".masctl.json of masctl; refusing to write masctl simulate --plot's files into it: "
        f"choose another folder, or pass --force\n"
    )
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_claimed_folders_are_reused_only_by_their_command(tmp_path, capsys):
    from masctl.files.outputs import OutputError, claim_folder

    folder = tmp_path / "repro"
    claim_folder(folder, "masctl reproduce")
    (folder / "table2.csv").write_text("old")
    claim_folder(folder, "masctl reproduce")
    assert capsys.readouterr().err == (
        f"note: replacing the earlier outputs of masctl reproduce in {folder}\n"
    )
    with pytest.raises(OutputError, match="was written by masctl reproduce"):
        claim_folder(folder, "masctl simulate --plot", flag="--plot")
    claim_folder(folder, "masctl simulate --plot", force=True)
    assert (folder / "table2.csv").read_text() == "old"


def test_reproduce_refuses_a_foreign_folder_before_any_work(tmp_path, capsys):
    (tmp_path / "paper.pdf").write_text("%PDF")
    code, _, err = run(capsys, "reproduce", "--out", tmp_path, "--seeds", "1")
    assert code == 2 and "--out " + str(tmp_path) + ": the folder is not empty" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper.pdf"]


# --- tune: a diverging start, an unreadable --front --------------------------------------------

TUNE = """\
[scenario]
preset = "paper"
horizon = 0.01
integrator = "euler"
divergence_bound = 0.3
[objective]
agents = [1]
lambda = 0.0
seeds = [0]
[tune.c1]
lower = 14.5
upper = 40.0
[optimizer]
name = "adam"
learning_rate = 0.05
steps = 1
[temperature]
start = 0.1
end = 0.05
[gradient]
window = 0
[evaluate]
seeds = [7]
"""


def test_tune_front_is_read_before_the_optimisation(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text(TUNE)
    (tmp_path / "front").mkdir()
    (tmp_path / "front" / "front.csv").write_text("not,a,front\n")
    code, _, err = run(capsys, "tune", path, "--out", tmp_path / "o", "--front", tmp_path / "x")
    assert code == 2 and f"--front {tmp_path / 'x'}: cannot read" in err
    code, _, err = run(capsys, "tune", path, "--out", tmp_path / "o", "--front", tmp_path / "front")
    assert code == 2 and "not a front.csv of masctl pareto" in err
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_tune_with_a_diverging_start_writes_strict_json(tmp_path, capsys):
    """A bound of 0.3 makes the start point diverge: the row is frozen, and tuned.json is still
    written, with null where the metrics are not finite."""
    path = tmp_path / "t.toml"
    path.write_text(TUNE)
    code, out, _ = run(capsys, "tune", path, "--out", tmp_path / "o", "--quiet")
    assert code == 0 and "start            : diverged" in out
    doc = strict_loads((tmp_path / "o" / "tuned.json").read_text())
    assert doc["start"]["metrics"]["diverged"] == 1
    assert doc["start"]["metrics"]["mae"]["mean"] == [None] * 4
    assert doc["hypervolume"]["reference"] == [None, None]


# --- sweep inputs ---------------------------------------------------------------------------------


def test_sweep_refuses_a_foreign_folder_unless_forced(tmp_path, capsys):
    from masctl.experiments.sweep import run_sweep

    sweep = tmp_path / "s.toml"
    sweep.write_text(TINY)
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("results.csv", "sweep.toml", "manifest.json"):
        (out / name).write_text("mine")
    code, _, err = run(capsys, "sweep", sweep, "--out", out, "--quiet")
    assert code == 2 and err == (
        f"masctl sweep: error: {out}: exists, is not empty (manifest.json, results.csv, "
        f"sweep.toml) and holds no sweep (no "
        f"{out / 'parts' / 'sweep.json'}); refusing to write sweep.toml, results.csv and "
        f"manifest.json into it: choose another --out, or pass --force to write into it anyway\n"
    )
    assert all((out / n).read_text() == "mine" for n in ("results.csv", "sweep.toml"))
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "results.csv", "sweep.toml"]
    run_sweep(sweep, out, force=True, max_chunks=0, progress=False)  # prepares, computes none
    assert (out / "sweep.toml").read_text() == TINY and (out / "parts" / "sweep.json").exists()


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--chunk-size", "0"], "argument --chunk-size: '0': allowed: an integer >= 1"),
        (["--devices", "0"], "argument --devices: '0': allowed: an integer >= 1"),
        (["--devices", "-1"], "argument --devices: '-1': allowed: an integer >= 1"),
        (["--num-processes", "0"], "argument --num-processes: '0': allowed: an integer >= 1"),
    ],
)
def test_sweep_counts_must_be_positive(tmp_path, capsys, argv, message):
    sweep = tmp_path / "s.toml"
    sweep.write_text(TINY)
    assert (
        argparse_error(capsys, "sweep", sweep, "--check", *argv)
        == f"masctl sweep: error: {message}"
    )


def test_library_sweep_counts_are_checked(tmp_path):
    from masctl.experiments.sweep import SweepError, load_sweep, run_sweep

    (tmp_path / "s.toml").write_text(TINY)
    spec = load_sweep(tmp_path / "s.toml")
    with pytest.raises(SweepError, match="chunk size 0: allowed: an integer >= 1"):
        run_sweep(spec, tmp_path / "o", chunk_size=0)
    with pytest.raises(SweepError, match="devices = 0: allowed: an integer >= 1"):
        run_sweep(spec, tmp_path / "o", devices=0)


@pytest.mark.parametrize(
    "text,message",
    [
        (
            '[scenario]\nhorizon = "0.5"\n',
            "s.toml: [scenario] horizon = '0.5': allowed: a number",
        ),
        (
            "[scenario]\nnoise_block = 1e8\n",
            "s.toml: [scenario] noise_block = 100000000.0: allowed: an integer",
        ),
        (
            "[scenario]\ndivergence_bound = 0\n",
            "s.toml: [scenario]: divergence_bound = 0: allowed: a finite number > 0 (a run is "
            "flagged diverged when a state exceeds it; 0 or less flags every run)",
        ),
        ("[scenario]\ndivergence_bound = -1.0\n", "s.toml: [scenario]: divergence_bound = -1.0: "),
        ("[scenario]\ndivergence_bound = nan\n", "s.toml: [scenario]: divergence_bound = nan: "),
        (
            "[grid]\nc1 = [1.0, 1e39]\n",
            "s.toml: parameter 'c1' = 1e+39 is not representable in float32 (magnitudes "
            "1.4013e-45 .. 3.40282e+38); use --x64 (float64) or another value",
        ),
    ],
)
def test_sweep_file_values_are_refused_by_key(tmp_path, capsys, text, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, _, err = run(capsys, "sweep", path, "--check")
    assert code == 2 and f"masctl sweep: error: {tmp_path}/{message}" in err


def test_a_non_utf8_sweep_file_is_refused(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_bytes(b"[scenario]\nhorizon = 0.5 # \xff\xfe\n")
    code, _, err = run(capsys, "sweep", path, "--check")
    assert code == 2 and err == (
        f"masctl sweep: error: {path}: not UTF-8 text (invalid byte at offset 27); save the "
        f"sweep file as UTF-8\n"
    )


def test_a_public_coordinator_needs_the_explicit_flag(tmp_path, capsys):
    from masctl.experiments.sweep.cluster import coordinator_bind_address

    path = tmp_path / "s.toml"
    path.write_text(TINY)
    argv = ["sweep", path, "--out", tmp_path / "o", "--num-processes", "2", "--process-id", "0"]
    code, _, err = run(capsys, *argv, "--coordinator", "10.1.2.3:12355")
    assert code == 2 and err == (
        "masctl sweep: error: --coordinator 10.1.2.3:12355: 10.1.2.3 is not a loopback "
        "address, and the coordinator accepts any connection that reaches its port; on one "
        "machine use 127.0.0.1, for a cluster on a trusted network pass "
        "--allow-remote-coordinator\n"
    )
    assert coordinator_bind_address("127.0.0.1:12355") == "127.0.0.1:12355"
    assert coordinator_bind_address("localhost:12355") == "localhost:12355"
    assert coordinator_bind_address("10.1.2.3:12355", allow_remote=True) is None
    with pytest.raises(ValueError, match="allowed: HOST:PORT"):
        coordinator_bind_address("127.0.0.1")


# --- simulate inputs ------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ["4294967296", "99999999999999999999999", "-1"])
def test_seeds_beyond_32_bits_are_refused(capsys, seed):
    assert argparse_error(capsys, "simulate", "--seed", seed) == (
        f"masctl simulate: error: argument --seed: {seed}: allowed: an integer 0 .. 4294967295 "
        f"(the noise key is 32-bit)"
    )


def test_library_seeds_beyond_32_bits_are_refused():
    from masctl.engine.runner import simulate_batch
    from masctl.model.scenario import paper_scenario

    for seeds in (2**32, [0, 2**70], -3):
        with pytest.raises(ParameterError, match=r"allowed: integers 0 .. 4294967295"):
            simulate_batch(paper_scenario(horizon=0.01), seeds=seeds)


def test_values_float32_cannot_hold_are_refused(capsys):
    code, out, err = run(capsys, "simulate", "--set", "c1=1e39")
    assert (
        code == 2
        and out == ""
        and err
        == (
            "masctl simulate: error: parameter 'c1' = 1e+39 is not representable in float32 "
            "(magnitudes 1.4013e-45 .. 3.40282e+38); use --x64 (float64) or another value\n"
        )
    )


def test_set_accepts_one_agents_entry_as_sweep_files_do(capsys):
    from masctl.cli.common import params_from_args, scenario_from_args

    args = build_parser().parse_args(["simulate", "--set", "c1[2]=3", "--set", "Gamma_bar[1]=0.5"])
    scenario = scenario_from_args(args)
    params = params_from_args(scenario, args)
    np.testing.assert_array_equal(params["c1"], [15.0, 3.0, 15.0, 15.0])
    np.testing.assert_array_equal(params["Gamma_bar"][0], 0.5)
    for setting, message in [
        ("c1[7]=3", "--set c1[7]=3: agent '7'; allowed: 1..4 (agents are numbered from 1)"),
        ("c1[2]=1,2", "--set c1[2]=1,2: one agent's value must be one number"),
        ("cc1[2]=3", "unknown parameter 'cc1'. Did you mean 'c1'?"),
        ("Delta0[1]=2", "parameter 'Delta0' = [2.0, 0.5, 0.5, 0.5]: allowed values are"),
    ]:
        code, _, err = run(capsys, "simulate", "--set", setting)
        assert code == 2 and message in err, err


# --- pareto ---------------------------------------------------------------------------------------


def _results(folder: Path, diverged: bool) -> None:
    """A hand-written results.csv of two points x two seeds (no simulation)."""
    head = results_header(["H"], 4)
    rows = []
    for run_id in range(4):
        metrics = (
            ["nan"] * len(metric_columns(4))
            if diverged
            else [
                str(0.01 * (1 + run_id)) if c.startswith("mae") else str(100 + run_id)
                for c in metric_columns(4)
            ]
        )
        rows.append([str(run_id), str(run_id // 2), str(run_id % 2), "0.5", *metrics])
        rows[-1].append("1" if diverged else "0")
    folder.mkdir()
    (folder / "results.csv").write_text("\n".join(",".join(r) for r in [head, *rows]) + "\n")


def test_pareto_on_an_all_diverged_sweep(tmp_path, capsys):
    _results(tmp_path / "d", diverged=True)
    code, _, err = run(capsys, "pareto", tmp_path / "d")
    assert code == 2 and err == (
        f"masctl pareto: error: {tmp_path / 'd'}: no point left after dropping diverged runs "
        f"(4 of 4 runs diverged): there is no front\n"
    )


@pytest.mark.parametrize("ref", [["nan", "nan"], ["-1", "-1"], ["inf", "1"]])
def test_pareto_reference_point_must_be_finite_and_nonnegative(tmp_path, capsys, ref):
    _results(tmp_path / "r", diverged=False)
    code, _, err = run(capsys, "pareto", tmp_path / "r", "--no-plot", "--ref", *ref)
    shown = tuple(float(r) for r in ref)
    assert code == 2 and err == (
        f"masctl pareto: error: reference point (--ref) {shown}: allowed: two finite numbers >= 0 "
        f"(triggers, error)\n"
    )
    assert not (tmp_path / "r" / "front.csv").exists()


def test_pareto_out_overwrites_only_its_own_figures(tmp_path, capsys):
    folder = tmp_path / "p"
    _results(folder, diverged=False)
    results = (folder / "results.csv").read_text()
    code, _, err = run(capsys, "pareto", folder, "--out", folder / "results.csv")
    assert (
        code == 2
        and err
        == f"masctl pareto: error: --out {folder / 'results.csv'}: allowed: a .png, .pdf, "
        ".svg or .html file\n"
    )
    other = tmp_path / "photo.png"
    other.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 16)
    code, _, err = run(capsys, "pareto", folder, "--out", other)
    assert code == 2 and err == (
        f"masctl pareto: error: --out {other}: exists and is not a front figure of masctl "
        f"pareto; refusing to overwrite it: choose another file, or pass --force\n"
    )
    figure = tmp_path / "front.png"
    assert run(capsys, "pareto", folder, "--out", figure)[0] == 0
    assert run(capsys, "pareto", folder, "--out", figure)[0] == 0  # its own figure: replaced
    assert (folder / "results.csv").read_text() == results and other.stat().st_size == 24


def test_a_damaged_results_table_is_refused_by_line(tmp_path, capsys):
    folder = tmp_path / "t"
    _results(folder, diverged=False)
    text = (folder / "results.csv").read_text()
    (folder / "results.csv").write_text(text[: text.index("\n", text.index("\n") + 1) + 12])
    code, _, err = run(capsys, "pareto", folder, "--no-plot")
    assert code == 2 and f"{folder / 'results.csv'}: line 3 has" in err and "damaged" in err


# --- reproduce with one seed ----------------------------------------------------------------------


def test_one_seed_has_no_standard_deviation():
    """With one seed the sample standard deviation is undefined: NaN in the tables (nan in the
    CSV), no ± in the Markdown."""
    from masctl.experiments.reproduce.tables import markdown, ratio_rows, table_rows
    from masctl.model.paper import DESIGNS
    from masctl.model.scenario import paper_scenario

    metrics = {
        d.name: {
            "mae": np.full((1, 4), 0.012),
            "mae_true": np.full((1, 4), 0.02),
            "triggers": np.full((1, 4), 1300.0 + i),
            "min_inter_event": np.full((1, 4), 0.001),
            "mean_inter_event": np.full((1, 4), 0.02),
            "diverged": np.zeros(1, bool),
        }
        for i, d in enumerate(DESIGNS)
    }
    rows = table_rows(metrics, 1)
    assert all(math.isnan(r["mae_std"]) and r["mae_mean"] == 0.012 for r in rows)
    ratios = ratio_rows(metrics)
    assert all(math.isnan(r["ours_per_seed_std_pct"]) for r in ratios)
    text = markdown(rows, ratios, paper_scenario(), 1)
    assert "0.012000 ±" not in text and "| 0.012000 |" in text


def test_pareto_figure_format_by_extension_or_flag(tmp_path, capsys):
    folder = tmp_path / "p"
    _results(folder, diverged=False)
    code, out, _ = run(capsys, "pareto", folder, "--out", tmp_path / "front.pdf", "--dpi", "80")
    assert code == 0 and (tmp_path / "front.pdf").read_bytes()[:5] == b"%PDF-"
    assert f"figure: {tmp_path / 'front.pdf'}" in out
    code, out, _ = run(capsys, "pareto", folder, "--format", "svg")
    assert code == 0 and (folder / "front.svg").exists() and f"{folder / 'front.svg'}" in out
    code, _, err = run(capsys, "pareto", folder, "--out", tmp_path / "f.pdf", "--format", "svg")
    assert code == 2 and "choose one" in err and not (tmp_path / "f.pdf").exists()
