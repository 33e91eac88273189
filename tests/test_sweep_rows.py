"""Every row of a sweep's results.csv is `masctl.simulate` of that row's parameters and seed:
whatever the chunk size, after a crash and ``--resume``, split over processes, in float32 and
float64. The parameters of each row are written out here from the sweep file (grid order,
Sobol points, mechanisms, fixed parameters), independently of `SweepSpec.design`.

Every sweep runs on one device (``devices=1``): its calls then have the shape of a single
`simulate` run, so the file compiles one program per precision.
"""

from __future__ import annotations

import itertools
import shutil

import pytest
from strict_json import loads

import masctl
from masctl.experiments.sweep import SweepError, merge_sweep, run_sweep
from masctl.files.results import read_csv
from masctl.model.metrics import METRIC_NAMES

SWEEP = """\
[scenario]
horizon = 0.02
integrator = "euler"

[parameters]
H = 0.4
varpi2 = 0.12

[grid]
trigger = { values = ["FT", "ST"] }
"c1[2]" = [12.0, 18.0]
filter_a1 = [100.0, 300.0, 1e5]

[random]
samples = 2
axes = { nu1 = { low = 10.0, high = 20.0 } }

[run]
seeds = 2
base_seed = 5
"""
SCENARIO = masctl.paper_scenario(horizon=0.02, integrator="euler")
SWEPT = ["trigger", "c1[2]", "filter_a1", "nu1"]


def expected_runs():
    """(run, point, seed, swept columns, overrides) of every run, from the file by hand: grid
    axes in file order with the last varying fastest, the random samples inside each grid
    point (Sobol points 0 and 0.5 of [10, 20)), seeds inside each point."""
    runs = []
    grid = itertools.product(("FT", "ST"), (12.0, 18.0), (100.0, 300.0, 1e5))
    points = [(g, nu1) for g in grid for nu1 in (10.0, 15.0)]
    for point, ((mech, c1_2, a1), nu1) in enumerate(points):
        overrides = {
            "H": 0.0 if mech == "FT" else 0.4,
            "varpi2": 0.12,
            "c1": [15.0, c1_2, 15.0, 15.0],
            "filter_a1": a1,
            "nu1": nu1,
        }
        for k in range(2):
            cols = {"trigger": mech, "c1[2]": c1_2, "filter_a1": a1, "nu1": nu1}
            runs.append((2 * point + k, point, 5 + k, cols, overrides))
    return runs


def metric_cells(metrics) -> list[str]:
    """The metric cells of a results row (9 significant digits, diverged as 0/1)."""
    cells = [f"{float(metrics[m][i]):.9g}" for m in METRIC_NAMES for i in range(4)]
    return cells + ["1" if bool(metrics["diverged"]) else "0"]


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rows") / "rows.toml"
    path.write_text(SWEEP)
    return path


def expected_rows(x64: bool) -> list[list[str]]:
    rows = []
    for run, point, seed, cols, overrides in expected_runs():
        result = masctl.simulate(SCENARIO, overrides=overrides, seed=seed, x64=x64)
        swept = [cols["trigger"]] + [repr(float(cols[c])) for c in SWEPT[1:]]
        rows.append([str(run), str(point), str(seed), *swept, *metric_cells(result.metrics)])
    return rows


@pytest.fixture(scope="module")
def expected():
    rows = expected_rows(x64=False)
    assert any(r[-1] == "1" for r in rows) and any(r[-1] == "0" for r in rows)
    return rows


def assert_rows(out_dir, expected):
    head, rows = read_csv(out_dir / "results.csv")
    assert head[:7] == ["run", "point", "seed", *SWEPT]
    assert len(rows) == len(expected)
    for got, want in zip(rows, expected):
        assert got == want, (got, want)


@pytest.mark.parametrize("chunk_size", [5, 48])
def test_rows_equal_simulate_for_their_parameters_and_seed(
    sweep_file, expected, tmp_path, chunk_size
):
    outcome = run_sweep(sweep_file, tmp_path, chunk_size=chunk_size, devices=1, progress=False)
    assert outcome.runs_run == 48 and outcome.chunks_total == -(-48 // chunk_size)
    assert_rows(tmp_path, expected)
    manifest = loads((tmp_path / "manifest.json").read_text())
    assert manifest["diverged_runs"] == sum(r[-1] == "1" for r in expected) == 16
    assert manifest["runs"] == 48 and manifest["points"] == 24


def test_rows_after_a_crash_and_resume(sweep_file, expected, tmp_path):
    first = run_sweep(sweep_file, tmp_path, chunk_size=6, devices=1, max_chunks=2, progress=False)
    assert first.results is None
    second = run_sweep(sweep_file, tmp_path, chunk_size=6, devices=1, resume=True, progress=False)
    assert second.chunks_skipped == 2 and second.chunks_run == 6
    assert_rows(tmp_path, expected)


def test_rows_of_a_two_process_split(sweep_file, expected, tmp_path):
    for pid in (1, 0):
        out = run_sweep(
            sweep_file,
            tmp_path,
            chunk_size=7,
            devices=1,
            process_id=pid,
            num_processes=2,
            progress=False,
        )
        assert out.results is None and out.chunks_run == (4 if pid == 0 else 3)
    merge_sweep(tmp_path)
    assert_rows(tmp_path, expected)


def test_merge_refuses_part_files_that_do_not_hold_each_run_once(sweep_file, tmp_path):
    run_sweep(sweep_file, tmp_path, chunk_size=8, devices=1, progress=False)
    merged = (tmp_path / "results.csv").read_text()
    parts = tmp_path / "parts"
    shutil.copy(parts / "part-000001.csv", parts / "part-000002.csv")  # runs 8-15 twice
    with pytest.raises(SweepError, match="part"):
        merge_sweep(tmp_path)
    assert (tmp_path / "results.csv").read_text() == merged  # nothing half-written


def test_float64_rows_equal_float64_simulate(sweep_file, tmp_path):
    """Last in the file: x64 is a process-wide switch."""
    run_sweep(sweep_file, tmp_path, chunk_size=9, devices=1, x64=True, progress=False)
    assert_rows(tmp_path, expected_rows(x64=True))
