"""Chunked, sharded execution of a sweep, on one process or many (`jax.distributed`).

Runs are cut into chunks of ``chunk_size`` consecutive run ids; the last chunk is padded by
repeating its last run, so every chunk has the same shape and one compilation serves the whole
sweep. Each chunk is sharded over the local devices by `masctl.runner.simulate_batch`. With
several processes, process ``i`` of ``P`` runs the chunks ``c`` with ``c % P == i`` and writes
its own part files; the merge (process 0 after a barrier, or ``masctl sweep --merge DIR``) builds
one table. A run's noise depends only on its seed, so results do not depend on the chunk size,
the device count or the process count.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from masctl.progress import Progress
from masctl.results import result_rows, results_header
from masctl.sweep.spec import SweepError, SweepSpec, load_sweep
from masctl.sweep.store import SweepStore, _now

DEFAULT_CHUNK_SIZE = 256


@dataclass
class SweepOutcome:
    """What one call of `run_sweep` did: chunks and runs computed by this process, its
    throughput, and the merged table's path (None when this process did not merge)."""

    out_dir: Path
    chunks_total: int
    chunks_run: int
    chunks_skipped: int
    runs_run: int
    seconds: float
    results: Path | None
    note: str | None = None

    @property
    def runs_per_second(self) -> float:
        return self.runs_run / self.seconds if self.seconds > 0 else 0.0


def distributed_initialize(
    coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None
) -> None:
    """Start JAX's multi-process runtime; arguments default to ``MASCTL_COORDINATOR``,
    ``MASCTL_NUM_PROCESSES``, ``MASCTL_PROCESS_ID``, then to JAX's cluster auto-detection
    (SLURM, Open MPI, ...). Call it before anything else uses JAX."""
    import jax

    coordinator = coordinator or os.environ.get("MASCTL_COORDINATOR")
    if num_processes is None and os.environ.get("MASCTL_NUM_PROCESSES"):
        num_processes = int(os.environ["MASCTL_NUM_PROCESSES"])
    if process_id is None and os.environ.get("MASCTL_PROCESS_ID"):
        process_id = int(os.environ["MASCTL_PROCESS_ID"])
    jax.distributed.initialize(
        coordinator_address=coordinator, num_processes=num_processes, process_id=process_id
    )


def _barrier(name: str) -> None:
    """Wait until every process of the distributed runtime reaches ``name``."""
    from jax._src import distributed

    client = distributed.global_state.client
    if client is not None:
        client.wait_at_barrier(name, timeout_in_ms=24 * 3600 * 1000)
        return
    from jax.experimental import multihost_utils

    multihost_utils.sync_global_devices(name)


def run_sweep(
    sweep: str | Path | SweepSpec,
    out_dir: str | Path,
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    resume: bool = False,
    devices: int | None = None,
    x64: bool = False,
    process_id: int | None = None,
    num_processes: int | None = None,
    merge: bool | None = None,
    max_chunks: int | None = None,
    progress: bool = True,
) -> SweepOutcome:
    """Run a sweep into ``out_dir`` (part files, then ``results.csv`` and ``manifest.json``).

    Arguments:
        sweep: a sweep file path or a `SweepSpec` from `load_sweep`.
        out_dir: results directory (created); must be new unless ``resume``.
        chunk_size: runs per compiled batch, at most the sweep's run count (a resumed sweep
            keeps its original one).
        resume: skip the chunks whose part files exist; refused for a different sweep file.
        devices: local devices to shard each chunk over (default: all).
        x64: simulate in float64.
        process_id, num_processes: this process's share (chunks ``c % num_processes ==
            process_id``); default: JAX's ``process_index()`` / ``process_count()``, i.e. the
            distributed runtime's, or 0 / 1.
        merge: merge when done (default: on one process, or on process 0 of a distributed
            runtime after a barrier; explicit ids without the runtime merge with
            ``masctl sweep --merge DIR``).
        max_chunks: stop after computing this many chunks (for tests of crash and resume).
        progress: draw a progress bar on stderr.
    """
    import jax

    from masctl.runner import simulate_batch

    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    if chunk_size < 1:
        raise SweepError(f"chunk size {chunk_size}: allowed: an integer >= 1")
    chunk_size = min(chunk_size, spec.n_runs)  # never pad a small sweep up to a big chunk
    runtime = process_id is None and num_processes is None and jax.process_count() > 1
    pid = jax.process_index() if process_id is None else process_id
    nproc = jax.process_count() if num_processes is None else num_processes
    if not 0 <= pid < nproc:
        raise SweepError(f"process id {pid}: allowed 0..{nproc - 1} for {nproc} processes")
    store = SweepStore(out_dir)
    if runtime and pid != 0:
        _barrier("masctl-sweep-prepared")  # process 0 checks and records the directory first
        chunk_size, note = store.prepare(spec, chunk_size, True, nproc)
    else:
        chunk_size, note = store.prepare(spec, chunk_size, resume, nproc)
        if runtime:
            _barrier("masctl-sweep-prepared")
    n_chunks = -(-spec.n_runs // chunk_size)
    mine = [c for c in range(n_chunks) if c % nproc == pid]
    done = store.finished()
    todo = [c for c in mine if c not in done]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    local = jax.local_devices()
    n_dev = max(1, min(devices or len(local), len(local)))
    head = results_header(spec.columns(), spec.scenario.n_agents)
    start, t0, runs_run = _now(), time.perf_counter(), 0
    runs_todo = sum(min(chunk_size, spec.n_runs - c * chunk_size) for c in todo)
    label = f"sweep {Path(spec.source).name} " + (f"[{pid}/{nproc}] " if nproc > 1 else "")
    with Progress(runs_todo, "runs", label, enabled=progress) as bar:
        for chunk in todo:
            lo, hi = chunk * chunk_size, min((chunk + 1) * chunk_size, spec.n_runs)
            run, point, seed = spec.runs(lo, hi)
            pad = chunk_size - len(run)
            padded = np.concatenate([point, np.repeat(point[-1:], pad)])
            seeds = np.concatenate([seed, np.repeat(seed[-1:], pad)])
            design = spec.design(padded)
            out = simulate_batch(
                spec.scenario,
                design.batched,
                params=spec.base_params,
                seeds=seeds,
                x64=x64,
                devices=n_dev,
            )
            metrics = {k: v[: len(run)] for k, v in out.metrics.items()}
            columns = {k: v[: len(run)] for k, v in design.columns.items()}
            rows = result_rows(
                run, point, seed, spec.columns(), columns, metrics, spec.scenario.n_agents
            )
            store.write_part(chunk, head, rows)
            runs_run += len(run)
            bar.update(len(run), extra=f"chunk {chunk + 1}/{n_chunks}")
    seconds = time.perf_counter() - t0
    store.record_session(
        pid,
        {
            "process_id": pid,
            "num_processes": nproc,
            "start": start,
            "end": _now(),
            "chunks": len(todo),
            "runs": runs_run,
            "seconds": seconds,
            "runs_per_second": runs_run / seconds if seconds > 0 else 0.0,
            "devices": [f"process {pid}: {d}" for d in local[:n_dev]],
            "chunk_size": chunk_size,
            "x64": x64,
        },
    )
    if runtime:
        _barrier("masctl-sweep-finished")
    if merge is None:
        merge = nproc == 1 or (runtime and pid == 0)
    results = None
    if merge and len(store.finished()) == n_chunks:
        results = store.merge()
    return SweepOutcome(
        store.root, n_chunks, len(todo), len(mine) - len(todo), runs_run, seconds, results, note
    )


def merge_sweep(out_dir: str | Path) -> Path:
    """Merge the part files of a finished sweep into ``results.csv`` and ``manifest.json``."""
    return SweepStore(out_dir).merge()
