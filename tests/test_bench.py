"""``masctl bench``, `masctl.experiments.bench.measure_throughput` and the dry run of
benchmarks/device_check.py (no timing thresholds: CI is noisy)."""

import jax
import pytest
from benchmark_scripts import load_benchmark
from strict_json import loads

from masctl import cli
from masctl.experiments.bench import measure_throughput

KEYS = {"runs_per_second", "compile_seconds", "batch", "horizon", "dtype", "device"}


def test_bench_json(capsys):
    assert cli.main(["bench", "--batch", "4", "--horizon", "0.05", "--repeats", "1", "--json"]) == 0
    out = loads(capsys.readouterr().out)
    assert set(out) == KEYS
    assert out["batch"] == 4 and out["horizon"] == 0.05 and out["dtype"] == "float32"
    assert out["runs_per_second"] > 0 and out["compile_seconds"] >= 0
    assert out["device"].startswith("2 x cpu (")  # conftest: two CPU devices


def test_bench_readable_line(capsys):
    assert cli.main(["bench", "--batch", "4", "--horizon", "0.05", "--repeats", "1"]) == 0
    line = capsys.readouterr().out
    assert "runs/s" in line and "compile" in line and " on 2 x cpu (" in line


def test_bench_rejects_bad_batch(capsys):
    assert cli.main(["bench", "--batch", "0"]) == 2
    assert "--batch" in capsys.readouterr().err


def test_measure_throughput_positive():
    r = measure_throughput(4, 0.05, repeats=2)
    assert r["runs_per_second"] > 0 and r["compile_seconds"] >= 0
    assert r["seconds_per_call"] > 0 and len(r["times"]) == 2
    assert r["steps"] == 50 and r["agents"] == 4 and r["diverged"] == 0
    assert r["agent_steps_per_second"] == pytest.approx(r["runs_per_second"] * 4 * 50)


def test_compile_seconds_counts_compiling_only():
    """A new shape compiles inside its first call; the same shape again compiles nothing.

    (The old first-minus-steady estimate would read ~0 for a cold compile whenever the steady
    calls were slower than the first, and never exactly 0 for a warm one.)"""
    cold = measure_throughput(3, 0.07, repeats=1)  # a shape no other test uses
    assert 0 < cold["compile_seconds"] <= cold["first_call_seconds"]
    warm = measure_throughput(3, 0.07, repeats=1)
    assert warm["compile_seconds"] == 0.0 and warm["first_call_seconds"] > 0


# Last in this file: it reuses the float32 program of the tests above (the paper scenario at
# 0.05 s in calls of 64 runs) and then turns JAX's x64 mode on for its float64 phase.
def test_device_check_dry_run(tmp_path, monkeypatch):
    """The whole script on the CPU backend: both precisions against the stored reference,
    throughput rows, the same bits across call sizes, a sweep and a search through the CLI."""
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")  # main() sets it if unset; restore it after
    assert load_benchmark("device_check").main([str(tmp_path), "--dry-run"]) == 0
    report = loads((tmp_path / "device_check.json").read_text())
    assert report["dry_run"] and report["ok"]
    for precision in ("float32", "float64"):
        phase = report["phases"][precision]
        assert phase["complete"] and phase["devices"]["default_backend"] == "cpu"
        assert phase["devices"]["jax"] == jax.__version__
        assert phase["correctness"]["ok"] and phase["correctness"]["horizon"] == 0.05
        rows = phase["throughput"]
        assert [r["batch"] for r in rows] == [32, 64]
        assert all(r["dtype"] == precision and r["runs_per_second"] > 0 for r in rows)
        assert rows[1]["same_bits_as_previous_batch"] is True
        assert rows[0]["runs_per_second_30s"] == pytest.approx(
            rows[0]["runs_per_second"] * 0.05 / 30
        )
    assert report["cli"]["sweep"]["returncode"] == 0
    assert report["cli"]["sweep"]["results_rows"] == 64
    assert report["cli"]["search"]["returncode"] == 0
    assert report["cli"]["search"]["results_rows"] == 128
    text = (tmp_path / "summary.txt").read_text()
    assert "dry run" in text and "float64 correctness" in text and "ALL OK" in text
