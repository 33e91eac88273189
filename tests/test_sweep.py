"""Sweep files, design expansion, Sobol points, chunked / sharded / multi-process execution,
crash safety and resume (masctl.experiments.sweep)."""

from __future__ import annotations

import hashlib
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from strict_json import loads

from masctl.experiments.sweep import (
    SweepError,
    load_sweep,
    merge_sweep,
    parse_sweep,
    run_sweep,
    sobol,
)
from masctl.experiments.sweep.spec import SweepSpec

#: A tiny sweep: 6 points x 2 seeds = 12 runs of 20 Euler steps (every test shares its
#: compilation: same scenario, same chunk shapes).
TINY = """\
[scenario]
horizon = 0.02
integrator = "euler"

[grid]
trigger = { values = ["FT", "RT", "ST"] }
observer = { values = [true, false] }

[run]
seeds = 2
"""


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sweepfile") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def reference(tiny_file, tmp_path_factory) -> str:
    """results.csv of an uninterrupted run with chunk size 2 on all local devices."""
    out = tmp_path_factory.mktemp("reference")
    outcome = run_sweep(tiny_file, out, chunk_size=2, progress=False)
    assert outcome.results == out / "results.csv"
    assert outcome.chunks_run == 6 and outcome.runs_run == 12
    return (out / "results.csv").read_text()


# --- design expansion ---------------------------------------------------------------------------


def test_grid_expansion_forms_and_order():
    spec = parse_sweep("""
[grid]
varpi2 = { values = [0.05, 0.1] }
H = { linspace = [0.0, 1.2, 5] }
Delta0 = { logspace = [0.05, 0.8, 4] }
[run]
seeds = 3
""")
    assert spec.n_points == 2 * 5 * 4 and spec.n_runs == 120
    H = spec.grid[1].values
    np.testing.assert_allclose(H, [0.0, 0.3, 0.6, 0.9, 1.2])
    D = np.asarray(spec.grid[2].values)
    np.testing.assert_allclose(D, [0.05, 0.05 * 16 ** (1 / 3), 0.05 * 16 ** (2 / 3), 0.8])
    np.testing.assert_allclose(D[1:] / D[:-1], (0.8 / 0.05) ** (1 / 3))  # values, geometric
    design = spec.design()
    cols = design.columns
    # the last axis varies fastest, the first slowest
    np.testing.assert_array_equal(cols["Delta0"][:4], D)
    np.testing.assert_array_equal(cols["H"][:8:4], [0.0, 0.3])
    assert cols["varpi2"][19] == 0.05 and cols["varpi2"][20] == 0.1
    assert set(design.batched) == {"varpi2", "H", "Delta0"}
    run, point, seed = spec.runs(0, 7)
    np.testing.assert_array_equal(point, [0, 0, 0, 1, 1, 1, 2])
    np.testing.assert_array_equal(seed, [0, 1, 2, 0, 1, 2, 0])


def test_random_design_crossed_with_grid():
    spec = parse_sweep("""
[grid]
varpi1 = [0.05, 0.1, 0.2]
[random]
samples = 8
axes = { c1 = { low = 5.0, high = 30.0, log = true }, nu1 = { low = 5.0, high = 40.0 } }
[run]
seeds = 2
base_seed = 100
""")
    assert spec.n_points == 24 and spec.n_runs == 48
    design = spec.design()
    c1, nu1 = design.columns["c1"], design.columns["nu1"]
    assert c1.min() == 5.0 and c1.max() < 30.0 and nu1.min() == 5.0 and nu1.max() < 40.0
    np.testing.assert_array_equal(c1[:8], c1[8:16])  # the same samples under every grid value
    np.testing.assert_allclose(c1[1], np.sqrt(5.0 * 30.0))  # Sobol point 1 = 0.5, log scale
    np.testing.assert_allclose(nu1[1], 22.5)
    assert spec.runs(0, 4)[2].tolist() == [100, 101, 100, 101]
    uniform = parse_sweep(
        spec.text.replace("samples = 8", 'samples = 8\nmethod = "uniform"\nseed = 3')
    )
    u1, u2 = uniform.design().columns["nu1"], uniform.design().columns["nu1"]
    np.testing.assert_array_equal(u1, u2)
    assert 5.0 <= u1.min() and u1.max() < 40.0


def test_categorical_and_per_agent_axes():
    spec = parse_sweep("""
[parameters]
H = 0.4
"Gamma_bar[2]" = 0.9
[grid]
trigger = { values = ["FT", "RT", "ST"] }
"sensor_gain[1]" = [0.34, 0.6]
actuator_efficiency = { values = [[0.5, 0.5, 0.5, 0.5], [1.0, 0.8, 0.6, 0.4]] }
observer = [true, false]
""")
    d = spec.design()
    assert spec.columns() == [
        "trigger",
        "sensor_gain[1]",
        "actuator_efficiency[1]",
        "actuator_efficiency[2]",
        "actuator_efficiency[3]",
        "actuator_efficiency[4]",
        "observer",
    ]
    H = d.batched["H"]
    trig = d.columns["trigger"]
    assert (H[trig == "FT"] == 0).all() and np.isinf(H[trig == "RT"]).all()
    assert (H[trig == "ST"] == 0.4).all()  # ST keeps the fixed H
    sg = d.batched["sensor_gain"]
    assert sg.shape == (24, 4) and set(sg[:, 0]) == {0.34, 0.6} and (sg[:, 1:] == 1.0).all()
    assert d.batched["actuator_efficiency"].shape == (24, 4)
    assert set(d.batched["observer"]) == {0.0, 1.0}
    np.testing.assert_array_equal(spec.base_params["Gamma_bar"], [0.34, 0.9, 1.0, 1.0])


def test_shipped_sweep_files_validate():
    root = Path(__file__).resolve().parents[1] / "sweeps"
    sizes = {
        name: load_sweep(root / f"{name}.toml")
        for name in ("paper_mechanisms", "thresholds_grid", "gains_sobol")
    }
    assert sizes["paper_mechanisms"].n_runs == 48
    assert sizes["paper_mechanisms"].scenario.horizon == 30.0
    assert 2000 <= sizes["thresholds_grid"].n_points <= 5000
    assert sizes["gains_sobol"].n_points == 4096 and sizes["gains_sobol"].method == "sobol"
    assert {a.name for a in sizes["gains_sobol"].random_axes} == {
        "c1",
        "c2",
        "nu1",
        "nu2",
        "varpi1",
        "varpi2",
        "H",
    }


# --- Sobol ---------------------------------------------------------------------------------------


def test_sobol_first_points():
    pts = sobol(8, 3)
    np.testing.assert_array_equal(pts[:, 0], [0, 0.5, 0.75, 0.25, 0.375, 0.875, 0.625, 0.125])
    np.testing.assert_array_equal(pts[:4, 1], [0, 0.5, 0.25, 0.75])
    np.testing.assert_array_equal(pts[:4, 2], [0, 0.5, 0.25, 0.75])
    np.testing.assert_array_equal(sobol(3, 2, skip=5), sobol(8, 2)[5:])


def test_sobol_stratification():
    pts = sobol(256, 21)
    assert ((0 <= pts) & (pts < 1)).all()
    for m in (1, 4, 8):  # 1-D: 2**m points, one in each interval of length 2**-m
        cells = np.floor(pts[: 2**m] * 2**m).astype(int)
        for d in range(21):
            assert sorted(cells[:, d]) == list(range(2**m))
    for k in (2, 4):  # 2-D (dimensions 1 and 2 are a (0, 2)-sequence): one per square
        n = 4**k
        cells = np.floor(sobol(n, 2) * 2**k).astype(int)
        assert len({(a, b) for a, b in cells}) == n


def test_sobol_matches_scipy():
    qmc = pytest.importorskip("scipy.stats.qmc")
    np.testing.assert_array_equal(sobol(512, 21), qmc.Sobol(21, scramble=False).random(512))


# --- refusal of bad files -------------------------------------------------------------------------


BAD = [
    ("[grdi]\nc1 = [1.0]\n", ["grdi", "unknown table", "[grid]"]),
    ("[grid]\nc9 = [1.0]\n", ["[grid] c9", "unknown parameter"]),
    ("[grid]\nvarpi = [1.0]\n", ["[grid] varpi", "Did you mean"]),
    ("[parameters]\nc0 = 1.0\n", ["[parameters] c0", "unknown parameter"]),
    ("[grid]\nc1 = { value = [1.0] }\n", ["[grid] c1.value", "allowed: values, linspace"]),
    ("[grid]\nc1 = { values = [] }\n", ["[grid] c1.values", "empty axis"]),
    ("[grid]\nc1 = { linspace = [1.0, 2.0, 0] }\n", ["[grid] c1.linspace", "empty axis"]),
    ("[grid]\nc1 = { linspace = [2.0, 1.0, 3] }\n", ["[grid] c1.linspace", "bad bounds"]),
    ("[grid]\nc1 = { logspace = [0.0, 1.0, 3] }\n", ["[grid] c1.logspace", "bad bounds"]),
    ("[grid]\nDelta0 = { values = [0.5, 1.5] }\n", ["[grid] Delta0", "open interval (0, 1)"]),
    ('[grid]\ntrigger = { values = ["XT"] }\n', ["[grid] trigger", "'FT', 'RT', 'ST'"]),
    ('[grid]\n"c1[7]" = [1.0]\n', ["[grid] c1[7]", "agent 7", "1..4"]),
    (
        "[random]\nsamples = 4\naxes = { c1 = { low = 3.0, high = 1.0 } }\n",
        ["[random] axes.c1", "bad bounds", "low < high"],
    ),
    (
        "[random]\nsamples = 4\naxes = { c1 = { low = 0.0, high = 1.0, log = true } }\n",
        ["[random] axes.c1", "bad bounds"],
    ),
    (
        "[random]\nsamples = 0\naxes = { c1 = { low = 1.0, high = 2.0 } }\n",
        ["[random] samples", "integer >= 1"],
    ),
    (
        '[random]\nsamples = 4\nmethod = "halton"\naxes = { c1 = { low = 1.0, high = 2.0 } }\n',
        ["[random] method", "'sobol', 'uniform'"],
    ),
    (
        "[random]\nsamples = 4\naxes = { c1 = { low = 1.0, hi = 2.0 } }\n",
        ["[random] axes.c1.hi", "allowed: low, high, log"],
    ),
    (
        "[grid]\nH = [0.1]\n[random]\nsamples = 2\naxes = { H = { low = 0.0, high = 1.0 } }\n",
        ["[random] axes H", "also swept"],
    ),
    ("[scenario]\nhorizn = 1.0\n", ["[scenario]", "horizn", "allowed"]),
    ("[run]\nseed = 3\n", ["[run] seed", "allowed: seeds, base_seed"]),
    ("[run]\nseeds = 0\n", ["[run] seeds", "integer >= 1"]),
    ("[grid\nc1 = [1.0]\n", ["malformed TOML"]),
]


@pytest.mark.parametrize("text,expected", BAD, ids=[b[1][0] for b in BAD])
def test_bad_sweep_files_are_refused(text, expected):
    with pytest.raises(SweepError) as info:
        parse_sweep(text, source="bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml: ")
    for part in expected:
        assert part in message, message


def test_cli_refuses_before_running(tmp_path, capsys):
    from masctl.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nc1 = { values = [] }\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "[grid] c1.values" in err and "empty axis" in err
    assert not (tmp_path / "out").exists()
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2


# --- execution: invariance, crash safety, resume, processes -------------------------------------


def test_results_table_and_manifest(tiny_file, reference, tmp_path):
    lines = reference.splitlines()
    head = lines[0].split(",")
    assert head[:5] == ["run", "point", "seed", "trigger", "observer"]
    for metric in ("mae", "mae_true", "triggers", "min_inter_event"):
        assert [f"{metric}_{i}" for i in range(1, 5)] == [
            h for h in head if h.rsplit("_", 1)[0] == metric
        ]
    assert head[-1] == "diverged" and len(lines) == 13
    first = dict(zip(head, lines[1].split(",")))
    assert first["trigger"] == "FT" and first["seed"] == "0" and first["diverged"] == "0"


def test_chunk_size_invariance(tiny_file, reference, tmp_path):
    outcome = run_sweep(tiny_file, tmp_path, chunk_size=5, progress=False)  # last chunk padded
    assert outcome.chunks_total == 3
    assert (tmp_path / "results.csv").read_text() == reference


def test_kill_and_resume(tiny_file, reference, tmp_path):
    first = run_sweep(tiny_file, tmp_path, chunk_size=2, max_chunks=2, progress=False)
    assert first.results is None and not (tmp_path / "results.csv").exists()
    (tmp_path / "parts" / ".part-000002.csv.123.tmp").write_text("half a chunk")  # a crash
    with pytest.raises(SweepError, match="pass --resume"):
        run_sweep(tiny_file, tmp_path, chunk_size=2, progress=False)
    with pytest.raises(SweepError, match="cannot merge: 4 of 6 chunks missing"):
        merge_sweep(tmp_path)
    other = tmp_path.parent / "other.toml"
    other.write_text(TINY.replace("seeds = 2", "seeds = 3"))
    with pytest.raises(SweepError, match="another sweep .*spec.seeds: 2 then, 3 now"):
        run_sweep(other, tmp_path, chunk_size=2, resume=True, progress=False)
    second = run_sweep(tiny_file, tmp_path, chunk_size=4, resume=True, progress=False)
    assert second.chunks_skipped == 2 and second.chunks_run == 4
    assert "chunk size 2" in second.note
    assert (tmp_path / "results.csv").read_text() == reference
    manifest = loads((tmp_path / "manifest.json").read_text())
    assert manifest["sweep_sha256"] == hashlib.sha256(TINY.encode()).hexdigest()
    assert manifest["sweep_text"] == TINY and len(manifest["sessions"]) == 2
    for key in ("masctl_version", "jax_version", "devices", "start_time", "end_time"):
        assert manifest[key]
    assert manifest["runs_per_second"] > 0 and manifest["runs"] == 12


def test_explicit_process_split_and_merge(tiny_file, reference, tmp_path):
    spec = load_sweep(tiny_file)
    a = run_sweep(spec, tmp_path, chunk_size=2, process_id=0, num_processes=2, progress=False)
    assert a.results is None and a.chunks_run == 3  # chunks 0, 2, 4
    with pytest.raises(SweepError, match="missing"):
        merge_sweep(tmp_path)
    b = run_sweep(spec, tmp_path, chunk_size=2, process_id=1, num_processes=2, progress=False)
    assert b.chunks_run == 3 and b.results is None
    merge_sweep(tmp_path)
    assert (tmp_path / "results.csv").read_text() == reference


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_jax_distributed_device_count_invariance(tiny_file, reference, tmp_path):
    """Two processes over loopback with jax.distributed, one CPU device each
    (MASCTL_CPU_DEVICES=1), chunk size 3: the table equals the reference made by one process
    on all (2) local devices with chunk size 2, so results depend neither on the device count
    nor on the process count."""
    env = dict(os.environ, MASCTL_CPU_DEVICES="1", XLA_FLAGS="")
    env.pop("MASCTL_NO_XLA_FLAGS", None)
    port = _free_port()
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "masctl.cli",
        "sweep",
        str(tiny_file),
        "--out",
        str(out),
        "--chunk-size",
        "3",
        "--quiet",
        "--coordinator",
        f"127.0.0.1:{port}",
        "--num-processes",
        "2",
        "--process-id",
    ]
    procs = [
        subprocess.Popen(
            cmd + [str(i)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        for i in (0, 1)
    ]
    logs = []
    try:
        for p in procs:
            logs.append(p.communicate(timeout=150)[0])
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert [p.returncode for p in procs] == [0, 0], logs
    assert "results:" in logs[0] and "2 chunks run" in logs[1]
    assert (out / "results.csv").read_text() == reference
    manifest = loads((out / "manifest.json").read_text())
    assert manifest["processes"] == 2 and len(manifest["devices"]) == 2


def test_spec_is_hashable_value():
    a, b = parse_sweep(TINY), parse_sweep(TINY)
    assert isinstance(a, SweepSpec) and a.sha256 == b.sha256 and a.n_runs == 12
