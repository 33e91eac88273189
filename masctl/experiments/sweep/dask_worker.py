"""The worker side of a Dask run (`masctl.experiments.sweep.dask_pool`): the task, its function and
the worker plugin; imported by the driver and unpickled on every worker.

A task is plain data (`Task`: NumPy arrays, the frozen `Scenario`, flags) sent to the
module-level function `simulate_task`, which makes the local path's own call
(`masctl.engine.points.simulate_runs`, same padding, hence the same compiled shapes and bits) and
returns the metric arrays. Nothing jitted and no closure is pickled: each worker compiles a
shape once, in its own process's jit cache (and reads it from the persistent cache if warm).

`WorkerSetup` runs once per worker process, before its first JAX computation: masctl's XLA
CPU settings (`masctl.base.cpu.configure_cpu`), the compilation cache and the driver's plug-in
files. The first task of each driver on a worker compares the worker's environment
(`masctl.files.store.identity.environment`: precision, code, versions, XLA flags, plug-ins) with the
driver's, and refuses a worker whose numbers would differ.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

from masctl.files.store.folder import WorkError


@dataclass(frozen=True)
class Task:
    """One task's inputs: the runs' swept values (``(R,)`` or ``(R, M)`` arrays) and seeds
    ``(R,)``, the shared parameters, the arguments of `masctl.engine.points.simulate_runs`, and the
    driver's environment, which the worker must match."""

    scenario: Any
    batched: Mapping[str, np.ndarray]
    seeds: np.ndarray
    params: Mapping[str, Any] | None
    x64: bool
    devices: int | None
    pad_to: int | None
    environment: Mapping[str, Any]
    #: A chunk of a sweep with ``[structure]``: its calls, one per structure
    #: (`masctl.experiments.sweep.structure.chunk_calls`), which replace the fields above but
    #: ``seeds`` (the chunk's), ``x64``, ``devices`` and ``pad_to``.
    calls: tuple = ()


#: In each worker process: the driver environments already found equal to the worker's.
_CHECKED: set[tuple[bool, str]] = set()


def simulate_task(task: Task) -> dict[str, np.ndarray]:
    """On a worker: the metrics of ``task``'s runs, from the local path's own call."""
    from masctl.engine.points import simulate_runs

    check_environment(task.environment, task.x64)
    if task.calls:
        from masctl.experiments.sweep.structure import run_calls

        n = len(task.seeds)
        pad = task.pad_to if task.pad_to is not None else n
        return run_calls(task.calls, n, x64=task.x64, devices=task.devices, pad_to=pad)
    return simulate_runs(
        task.scenario,
        task.batched,
        task.seeds,
        params=task.params,
        x64=task.x64,
        devices=task.devices,
        pad_to=task.pad_to,
    )


def check_environment(expected: Mapping[str, Any], x64: bool) -> None:
    """Refuse (`WorkError`, which the driver reports as the task's `TaskFailed`) a worker whose
    environment differs from the driver's, naming the difference; checked once per worker
    process and driver environment."""
    from masctl.base.jsonutil import dumps
    from masctl.files.store.identity import describe, differences, environment

    key = (x64, dumps(dict(expected)))
    if key in _CHECKED:
        return
    diffs = differences(dict(expected), environment(x64))
    if diffs:
        raise WorkError(
            f"the worker on {socket.gethostname()} (pid {os.getpid()}) would compute other "
            f"numbers than the driver ({describe(diffs)}; then: the driver, now: the worker); "
            f"give every worker the driver's masctl, JAX, plug-ins and XLA_FLAGS"
        )
    _CHECKED.add(key)


class WorkerSetup(WorkerPlugin):
    """masctl's settings on a worker: XLA CPU flags for ``devices`` devices (None: one per
    core), the compilation cache at ``cache`` (None: off) and the driver's ``plugin_files``."""

    name = "masctl-setup"

    def __init__(self, devices: int | None, cache: str | None, plugin_files: tuple[str, ...]):
        self.devices = devices
        self.cache = cache
        self.plugin_files = plugin_files

    def setup(self, worker: Any = None) -> None:
        from masctl import plugins
        from masctl.base.cpu import backend_started, configure_cpu

        if self.devices is not None and not backend_started():
            flags = os.environ.get("XLA_FLAGS", "").split()  # the driver's count, inherited
            kept = [f for f in flags if not f.startswith("--xla_force_host_platform_device_count")]
            os.environ["XLA_FLAGS"] = " ".join(kept)
        configure_cpu(self.devices)
        if self.cache is not None:
            from masctl.base.compilation_cache import enable_compilation_cache

            enable_compilation_cache(self.cache)
        loaded = {item["source"] for item in plugins.loaded_plugins()}
        for path in self.plugin_files:
            if str(Path(path).resolve()) not in loaded:
                plugins.load_file(path)
