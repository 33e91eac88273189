"""Throughput measurement of the batched simulator (used by ``masctl bench`` and benchmarks/).

`measure_throughput` times `masctl.simulate_batch` on the paper scenario (RK4, dt = 1e-3) for a
batch of *distinct* parameter sets and seeds, as a user calls it: host-side preparation and the
transfer of the metrics back are included, compilation is not (it is reported separately: the
time JAX itself reports spending on tracing, lowering and compiling during the first call).
"""

from __future__ import annotations

import contextlib
import statistics
import time
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from masctl.model.scenario import PAPER_HORIZON, Scenario, paper_scenario


def sweep_params(batch: int) -> dict[str, np.ndarray]:
    """``batch`` distinct parameter sets: gains spread around the paper's values (all stable)."""
    u = np.linspace(-1.0, 1.0, batch) if batch > 1 else np.zeros(1)
    return {
        "c1": 15.0 + 3.0 * u,
        "c2": 20.0 - 4.0 * u,
        "nu1": 15.0 + 3.0 * u[::-1],
        "varpi1": 0.08 + 0.02 * u,
    }


#: Prefix of the `jax.monitoring` duration events of tracing, lowering to MLIR and XLA's compile.
COMPILE_EVENTS = "/jax/core/compile/"


@contextlib.contextmanager
def compile_timer() -> Iterator[list[float]]:
    """Seconds spent compiling inside the block, as ``spent[0]``, summed from JAX's own events.

    Timing the first call against a steady one instead mixes in the run itself, whose
    run-to-run noise at large batches exceeds the compile time.
    """
    import jax

    spent = [0.0]

    def listener(event: str, duration_secs: float, **_: str | int) -> None:
        if event.startswith(COMPILE_EVENTS):
            spent[0] += duration_secs

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield spent
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def measure_throughput(
    batch: int,
    horizon: float = PAPER_HORIZON,
    x64: bool = False,
    repeats: int = 3,
    *,
    scenario: Scenario | None = None,
    integrator: str | None = None,
    params: Mapping[str, Any] | None = None,
    batched: Mapping[str, Any] | None = None,
    devices: int | None = None,
    max_batch: int | None = None,
    keep_metrics: bool = False,
) -> dict[str, Any]:
    """Runs per second of a batch of ``batch`` runs of ``horizon`` seconds.

    Arguments:
        batch: number of runs (distinct parameter sets from `sweep_params`, seeds 0..batch-1).
        horizon: simulated seconds per run (replaces the scenario's horizon).
        x64: float64 (switches JAX's global x64 mode on for the rest of the process).
        repeats: steady calls timed after the compiling one; the median is reported.
        scenario: the scenario (default: the paper's); ``integrator`` overrides its integrator.
        params, batched: shared and swept parameters (default: the scenario's defaults and
            `sweep_params`, per-run values shared by the agents of a run).
        devices: local devices to shard over (default: all).
        max_batch: runs per compiled call (default: `masctl.engine.runner.batch_layout`'s).
        keep_metrics: also return the last call's ``metrics`` (`BatchResult.metrics`).

    Returns ``runs_per_second`` (median), ``compile_seconds`` (tracing, lowering and compiling
    in the first call, `compile_timer`; 0 where the program was compiled earlier in this
    process), ``first_call_seconds``, ``seconds_per_call`` (median), ``times`` (every steady call),
    ``batch``, ``horizon``, ``steps``, ``agents``, ``agent_steps_per_second``, ``dtype``,
    ``integrator``, ``diverged`` (runs flagged diverged in the last call) and ``device``
    (`device_description`).
    """
    from masctl.engine.runner import simulate_batch

    if batch < 1 or repeats < 1:
        raise ValueError(f"batch = {batch}, repeats = {repeats}: both must be >= 1")
    base = paper_scenario() if scenario is None else scenario
    changes: dict[str, Any] = {"horizon": float(horizon)}
    if integrator is not None:
        changes["integrator"] = integrator
    scenario = base.replace(**changes)
    if batched is None:
        batched = sweep_params(batch)
    seeds = np.arange(batch)

    def call():
        return simulate_batch(
            scenario,
            batched,
            params=params,
            seeds=seeds,
            x64=x64,
            devices=devices,
            max_batch=max_batch,
        )

    with compile_timer() as compiling:
        start = time.perf_counter()
        call()
        first = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
    steady = statistics.median(times)
    runs_per_second = batch / steady
    kept = {"metrics": result.metrics} if keep_metrics else {}
    return {
        "runs_per_second": runs_per_second,
        "compile_seconds": compiling[0],
        "first_call_seconds": first,
        "seconds_per_call": steady,
        "times": times,
        "batch": int(batch),
        "horizon": float(horizon),
        "steps": scenario.n_steps,
        "agents": scenario.n_agents,
        "agent_steps_per_second": runs_per_second * scenario.n_agents * scenario.n_steps,
        "dtype": "float64" if x64 else "float32",
        "integrator": scenario.integrator,
        "diverged": int(np.sum(result.diverged)),
        "device": device_description(devices),
        **kept,
    }


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo, else `platform`)."""
    import platform

    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def device_description(devices: int | None = None) -> str:
    """The devices a batch runs on, e.g. ``"2 x cpu (AMD EPYC 7B12)"`` or ``"1 x NVIDIA H100
    80GB HBM3 (gpu)"``: the first ``devices`` local devices (default: all)."""
    import jax

    local = jax.local_devices()[: devices or None]
    first = local[0]
    kind = "cpu" if first.platform == "cpu" else str(first.device_kind)
    where = cpu_model() if first.platform == "cpu" else first.platform
    return f"{len(local)} x {kind} ({where})"


def machine_description() -> dict[str, Any]:
    """CPU model, core count, JAX version and devices (for benchmark headers)."""
    import os
    import platform

    import jax

    devices = jax.local_devices()
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "devices": f"{len(devices)} x {devices[0].platform}",
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }
