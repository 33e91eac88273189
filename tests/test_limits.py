"""Resource limits (masctl.engine.limits): huge runs and sweeps are refused before anything is
allocated, with the size, the limit and the flag; the switching table and the random design do
not grow with the step count or the design size. Nothing here compiles a program."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from masctl.cli import main
from masctl.engine import limits
from masctl.experiments.sweep import SweepError, parse_sweep, sobol
from masctl.model.clock import STAGE_OFFSETS, switch_steps
from masctl.model.scenario import paper_scenario
from masctl.model.topology import switching_tables


def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


def _reset_peak() -> None:
    """Reset VmHWM (the peak resident set) to the current resident set (Linux >= 4.0)."""
    Path("/proc/self/clear_refs").write_text("5")


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux /proc")
def test_huge_run_and_sweep_are_refused_at_once_without_memory(tmp_path, capsys):
    """1e9 steps, a 1e6 x 1e6 grid and a 1e12-value axis: each refused within 2 s, with the
    peak resident memory (VmHWM, reset before) growing by less than 50 MiB."""
    grid = tmp_path / "grid.toml"
    grid.write_text(
        "[grid]\nc1 = { linspace = [5.0, 30.0, 1000000] }\n"
        "c2 = { linspace = [5.0, 30.0, 1000000] }\n"
    )
    axis = tmp_path / "axis.toml"
    axis.write_text("[grid]\nc1 = { linspace = [5.0, 30.0, 1000000000000] }\n")
    main(["simulate", "--horizon", "0.01", "--max-steps", "1"])  # imports, parsers: warm
    capsys.readouterr()
    cases = [
        (["simulate", "--horizon", "1", "--dt", "1e-9"], "1,000,000,000 steps per run"),
        (["sweep", str(grid), "--check"], "design: 1,000,000,000,000 runs (1,000,000 x 1,000,000)"),
        (["sweep", str(grid), "--out", str(tmp_path / "o")], "at most 1,000,000,000 runs"),
        (["sweep", str(axis), "--check"], "[grid] c1: 1,000,000,000,000 values; allowed: at most"),
    ]
    for argv, fragment in cases:
        _reset_peak()
        before = _status_kb("VmHWM")
        start = time.perf_counter()
        assert main(argv) == 2
        elapsed = time.perf_counter() - start
        growth = _status_kb("VmHWM") - before
        err = capsys.readouterr().err
        assert fragment in err, err
        assert elapsed < 2.0 and growth < 50 * 1024, (argv, elapsed, growth)
    assert not (tmp_path / "o").exists()


def test_step_limits_name_the_flag(capsys):
    code = main(["simulate", "--horizon", "1", "--dt", "1e-9"])
    err = capsys.readouterr().err
    assert code == 2 and err.strip() == (
        "masctl simulate: error: 1,000,000,000 steps per run (horizon 1 s / dt 1e-09 s): more "
        "than the limit of 10,000,000 steps; shorten the horizon, raise dt, or pass "
        "--max-steps N to allow longer runs"
    )
    assert main(["simulate", "--horizon", "1", "--dt", "1e-9", "--max-steps", "2000000000"]) == 2
    assert "in float32 the step instants t = s·dt are exact only up to 16,777,216" in (
        capsys.readouterr().err
    )
    for argv in (["--horizon", "1e9"], ["--dt", "1e-300"]):
        assert main(["simulate", *argv]) == 2
        assert "the most the simulator can count (int32 step indices)" in capsys.readouterr().err


def test_memory_limit_refuses_what_does_not_fit(capsys):
    """Recorded signals of 1e7 steps in float64: the estimate (32 padded runs) exceeds 1 GiB;
    --memory-limit sets the limit the message names."""
    argv = ["simulate", "--horizon", "10000", "--x64", "--plot", "/nonexistent/never"]
    assert main([*argv, "--memory-limit", "1G"]) == 2
    err = capsys.readouterr().err
    assert "this run needs about" in err and "trajectories on the host (10,000,000 steps)" in err
    assert "more than the limit of 1.0 GiB (--memory-limit)" in err
    assert "pass --memory-limit SIZE if the machine has more" in err
    with pytest.raises(SystemExit) as exit_info:  # argparse: usage and exit status 2
        main(["simulate", "--memory-limit", "lots"])
    assert exit_info.value.code == 2
    assert "--memory-limit: 'lots': allowed: a size such as 64G" in capsys.readouterr().err


def test_an_accelerator_holds_its_share_of_a_call():
    """With a device memory (an accelerator), the call is split over the devices and checked
    against it; the host keeps only its arrays."""
    scn = paper_scenario(horizon=1.0)
    share = sum(limits.call_bytes(scn, 256, 4).values()) // 4
    limits.check_run(scn, 256, 256, False, devices=4, device_memory=share + 1024)
    with pytest.raises(
        limits.LimitError, match=r"\(on each device\) needs about .* \(one device's memory\)"
    ):
        limits.check_run(scn, 256, 256, False, devices=4, device_memory=share // 2)


def test_noise_block_is_part_of_the_estimate(tmp_path, capsys):
    path = tmp_path / "nb.toml"
    path.write_text("[scenario]\nnoise_block = 100000000\n")
    assert main(["sweep", str(path), "--check"]) == 2
    err = capsys.readouterr().err
    assert "100,000,000 in whole noise blocks of 100,000,000" in err and "lower noise_block" in err
    path.write_text("[scenario]\nnoise_block = 30000\n")
    assert main(["sweep", str(path), "--check", "--memory-limit", "50M"]) == 2
    err = capsys.readouterr().err
    assert "one chunk (1 runs) needs about" in err and "noise block (30,000 steps)" in err
    assert "lower [scenario] noise_block (30,000)" in err


def test_estimates_scale_with_what_they_count():
    scn = paper_scenario(horizon=1.0)
    a = limits.call_bytes(scn, 64, 4)
    b = limits.call_bytes(scn, 128, 4)
    assert b["noise block (250 steps)"] == 2 * a["noise block (250 steps)"]
    rec = limits.call_bytes(scn, 32, 4, ("y", "z"))["recorded signals (1,000 steps)"]
    assert rec == 2 * 32 * 1000 * (4 + 8) * 4  # y: M values, z: n x M, per run and step
    assert limits.parse_size("64G") == 64 * 2**30 and limits.parse_size("512MiB") == 2**29
    assert limits.parse_size("2000") == 2000 and limits.format_size(1536) == "1.5 KiB"


def test_signal_sizes_match_the_simulator():
    """`simulation.signal_values` (which the limits use) against the shapes the simulator
    records (tracing only)."""
    import jax
    import jax.numpy as jnp

    from masctl.engine.noise import seed_keys
    from masctl.engine.simulation import RECORDABLE, LoopOptions, signal_values, simulate_core
    from masctl.params import expand_params

    scn = paper_scenario(horizon=0.01, integrator="euler")
    leaves = expand_params(scn, scn.default_params(), 3, jnp.float32, xp=np)
    shapes = jax.eval_shape(
        lambda p, k: simulate_core(scn, p, k, LoopOptions(record=tuple(RECORDABLE)))[1],
        leaves,
        seed_keys(np.arange(3)),
    )
    for name, shape in shapes.items():
        per_run_step = int(np.prod(shape.shape)) // (scn.n_steps * 3)
        assert signal_values(name, scn.n_agents, scn.n_states) == per_run_step, name


def _switch_steps_table(scenario, steps):
    """The switching table as it was computed before: every instant s·dt + offset·dt of
    0..steps-1 in float64, then the first one past each switch (a table of `steps` rows)."""
    s = np.arange(steps, dtype=np.float64)
    starts = np.asarray(switching_tables(scenario.topology).starts, dtype=np.float64)
    out = []
    for bounds, past_of in (
        (scenario.faults.sensor_onset, np.greater),
        (scenario.faults.actuator_onset, np.greater),
        (starts, np.greater_equal),
    ):
        rows = []
        for offset in STAGE_OFFSETS:
            t = (s * scenario.dt + offset * scenario.dt)[:, None]
            past = past_of(t, np.asarray(bounds, np.float64))
            rows.append(np.where(past.any(axis=0), past.argmax(axis=0), steps).astype(np.int32))
        out.append(np.stack(rows))
    return out


@pytest.mark.parametrize("dt", [1e-3, 2e-3, 5e-4, 1e-4, 0.007, 0.01 / 3])
def test_switch_steps_equal_the_full_table(dt):
    """Onsets at 10 s and 15 s and the switch at 19 s fall on the 1e-3 grid: the first step
    past each, per RK4 stage offset, is the one the full float64 table gives."""
    for n in (5, 2_000, 10_000, 25_000, 30_000, 40_000):  # 2 s and 30 s: the shipped sweeps
        try:
            scn = paper_scenario(horizon=round(n * dt, 12), dt=dt)
        except ValueError:
            continue  # not a whole number of steps
        steps = scn.n_steps + scn.noise_block + 1
        for new, old in zip(switch_steps(scn, steps), _switch_steps_table(scn, steps)):
            assert new.dtype == old.dtype and new.shape == old.shape
            np.testing.assert_array_equal(new, old)


def test_switch_steps_do_not_grow_with_the_step_count():
    scn = paper_scenario()
    _reset_peak() if Path("/proc/self/clear_refs").exists() else None
    start = time.perf_counter()
    table = switch_steps(scn, 2_000_000_000)
    assert time.perf_counter() - start < 0.5
    assert table.sensor[0, 0] == 15_001 and table.actuator[0, 0] == 10_001  # t > onset
    assert table.modes[0, 1] == 19_000 and table.modes[2, 1] == 18_999  # t >= 19 s


RANDOM = """
[grid]
varpi1 = [0.05, 0.1, 0.2]
[random]
samples = 40
method = "{method}"
seed = 3
skip = 7
axes = {{ c1 = {{ low = 5.0, high = 30.0, log = true }}, nu1 = {{ low = 5.0, high = 40.0 }} }}
[run]
seeds = 2
"""


@pytest.mark.parametrize("method", ["sobol", "uniform"])
def test_random_design_of_some_points_equals_the_full_design(method):
    """A chunk's design generates only its own samples, with the bits of the whole design."""
    spec = parse_sweep(RANDOM.format(method=method))
    full = spec.design()
    for points in ([45, 46, 57, 44], [37, 38, 39, 40, 41, 90, 5]):  # within a grid point and
        part = spec.design(np.array(points))  # across a grid boundary, out of order
        for name in ("c1", "nu1", "varpi1"):
            np.testing.assert_array_equal(part.columns[name], full.columns[name][points])
    if method == "uniform":  # the documented definitions: default_rng(seed), skip rows
        rows = np.random.default_rng(3).random((7 + 40, 2))[7:]
    else:  # points skip .. skip + samples - 1 of the sequence
        rows = sobol(7 + 40, 2)[7:]
    np.testing.assert_array_equal(spec.unit_samples(), rows)


def test_design_size_limits_at_parse_time():
    with pytest.raises(SweepError) as info:
        parse_sweep("[grid]\nc1 = { linspace = [1.0, 2.0, 2000000] }\n", "x.toml")
    assert str(info.value) == (
        "x.toml: [grid] c1: 2,000,000 values; allowed: at most 1,000,000 per axis (use a "
        "[random] design to sample a dense range)"
    )
    text = "[random]\nsamples = 100000000\naxes = { c1 = { low = 1.0, high = 2.0 } }\n"
    with pytest.raises(SweepError, match=r"design: 1,000,000,000,000 runs \(100,000,000 samples"):
        parse_sweep(text + "[run]\nseeds = 10000\n", "x.toml")
    with pytest.raises(SweepError, match=r"\[random\] skip: skip \+ samples = 4,294,967,300"):
        parse_sweep(text.replace("100000000", "10") + "skip = 4294967290\n", "x.toml")


@pytest.mark.slow
@pytest.mark.parametrize(
    "noise_block,runs,record",
    [(250, 32, ()), (2500, 32, ()), (2500, 64, ()), (25000, 32, ()), (250, 32, ("y", "z"))],
)
def test_estimates_bound_xlas_memory_analysis(noise_block, runs, record):
    """The estimate of a call is at least what XLA's memory analysis reports for it
    (temporaries and outputs), and at most 3 times that (a scan over several noise blocks)."""
    import jax.numpy as jnp

    from masctl.engine.noise import seed_keys
    from masctl.engine.runner import _compiled, compiled_args
    from masctl.engine.simulation import LoopOptions
    from masctl.params import expand_params

    scn = paper_scenario(
        horizon=2 * noise_block * 1e-3, integrator="euler", noise_block=noise_block
    )
    leaves = expand_params(scn, scn.default_params(), runs, jnp.float32, xp=np)
    keys = seed_keys(np.arange(runs))
    args = compiled_args(scn, leaves, keys, LoopOptions(record=tuple(record)), 1)
    compiled = _compiled.lower(*args).compile()
    analysis = compiled.memory_analysis()
    xla = analysis.temp_size_in_bytes + analysis.output_size_in_bytes
    estimate = sum(limits.call_bytes(scn, runs, 4, record).values())
    assert xla <= estimate <= 3 * xla, (estimate, xla)
