"""Chunked, sharded execution of a sweep, on one process or many (`jax.distributed`).

Runs are cut into chunks of ``chunk_size`` consecutive run ids; the last chunk is padded by
repeating its last run, so every chunk has the same shape and one compilation serves the whole
sweep. Each chunk is sharded over the local devices by `masctl.engine.runner.simulate_batch`. With
several processes, process ``i`` of ``P`` runs the chunks ``c`` with ``c % P == i`` and writes
its own part files; the merge (process 0 after a barrier, or ``masctl sweep --merge DIR``) builds
one table. A run's noise depends only on its seed, so results do not depend on the chunk size,
the device count or the process count.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from masctl.base.jsonutil import timestamp
from masctl.base.progress import Progress
from masctl.engine import limits
from masctl.experiments.sweep.cluster import barrier
from masctl.experiments.sweep.spec import SweepError, SweepSpec, load_sweep
from masctl.experiments.sweep.store import SweepStore, sweep_identity
from masctl.files.results import result_rows, results_header
from masctl.files.store import names
from masctl.files.store.folder import WorkError
from masctl.files.store.identity import environment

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


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the message says how many chunks are kept and how to resume."""


def run_identity(x64: bool) -> dict:
    """Everything besides the sweep file that changes a sweep's numbers
    (`masctl.files.store.identity.environment`: precision, versions, platform, XLA flags,
    plug-ins)."""
    return environment(x64)


def check_sweep(
    spec: SweepSpec,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    devices: int | None = None,
    x64: bool = False,
    out_dir: str | Path | None = None,
) -> dict[str, int]:
    """The checks `run_sweep` makes before any work (`masctl sweep --check` too): steps per run,
    values representable in the precision, memory of one chunk and disk for the results
    (when ``out_dir`` is given); returns the estimates (bytes), or raises `LimitError`."""
    if chunk_size < 1:
        raise SweepError(f"chunk size {chunk_size}: allowed: an integer >= 1")
    if devices is not None and devices < 1:
        raise SweepError(f"devices = {devices}: allowed: an integer >= 1 (default: all)")
    try:
        return _check_sweep(spec, chunk_size, devices, x64, out_dir)
    except limits.LimitError as err:
        raise limits.LimitError(f"{spec.source}: {err}") from None


def _check_sweep(
    spec: SweepSpec, chunk_size: int, devices: int | None, x64: bool, out_dir: str | Path | None
) -> dict[str, int]:
    from masctl.engine.runner import batch_layout

    limits.check_steps(spec.scenario, x64)
    for name, value in spec.base_params.items():
        limits.check_representable(name, value, x64)
    for axis in spec.grid:
        try:
            values = np.asarray(axis.values, np.float64)
        except (TypeError, ValueError):
            continue  # a categorical axis of names (trigger)
        limits.check_representable(axis.name, values, x64)
    for random_axis in spec.random_axes:
        limits.check_representable(random_axis.name, [random_axis.low, random_axis.high], x64)
    chunk = min(chunk_size, spec.n_runs)
    _, call, padded = batch_layout(chunk, devices)
    b = 8 if x64 else 4
    items = {
        **limits.call_bytes(spec.scenario, call, b),
        **limits.host_bytes(spec.scenario, padded, b),
        "rows of a chunk": chunk * _row_bytes(spec) * 4,
    }
    hint = "lower --chunk-size"
    if spec.scenario.noise_block > 10_000:
        hint = f"lower [scenario] noise_block ({spec.scenario.noise_block:,})"
    limits.check_memory(items, f"one chunk ({chunk:,} runs)", hint)
    disk = _disk_bytes(spec, chunk)
    record = Path(out_dir or ".") / names.PARTS / names.record_name("sweep")
    if out_dir is not None and not record.exists():
        limits.check_disk(disk, out_dir, f"the results of {spec.n_runs:,} runs")
    return {"chunk_memory": sum(items.values()), "disk": disk}


def _disk_bytes(spec: SweepSpec, chunk: int) -> int:
    """An upper bound of the disk a sweep's results take: the table, and one part file per
    chunk of ``chunk`` runs, each with its header and end line and at least one block of the
    file system (so ``--chunk-size 1`` costs a block per run)."""
    header = len(results_header(spec.columns(), spec.scenario.n_agents)) * 16
    table = header + spec.n_runs * _row_bytes(spec)
    n_chunks = -(-spec.n_runs // chunk)
    part = header + limits.PART_END_LINE + chunk * _row_bytes(spec)
    return table + n_chunks * limits.on_disk(part)


def _row_bytes(spec: SweepSpec) -> int:
    """An upper bound of one results row's size in bytes (ids, swept values, metrics)."""
    cells = len(spec.columns()) * 24 + len(results_header([], spec.scenario.n_agents)) * 16
    return 32 + cells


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
    force: bool = False,
) -> SweepOutcome:
    """Run a sweep into ``out_dir`` (part files, then ``results.csv`` and ``manifest.json``).

    Arguments:
        sweep: a sweep file path or a `SweepSpec` from `load_sweep`.
        out_dir: results directory (created); must be new or empty unless ``resume`` (or
            ``force``: write into a non-empty folder that holds no sweep).
        chunk_size: runs per compiled batch, at most the sweep's run count (a resumed sweep
            keeps its original one).
        resume: verify and skip the chunks whose part files exist; refused for a different
            sweep file or another identity (`run_identity`: precision, versions, ...).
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
        force: write into an existing non-empty folder that is not a sweep folder.

    Raises `SweepError` or `LimitError` before any work; Ctrl-C raises `SweepInterrupted`
    (a KeyboardInterrupt) saying what was kept. Only one process per share of ``out_dir`` works
    at a time (``parts/process-I.lock``).
    """
    import jax

    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    store = SweepStore(out_dir)
    kept = store.meta() if resume else None  # a resumed sweep keeps its own chunk size
    check_sweep(
        spec, kept["chunk_size"] if kept else chunk_size, devices, x64, None if resume else out_dir
    )
    chunk_size = min(chunk_size, spec.n_runs)  # never pad a small sweep up to a big chunk
    runtime = process_id is None and num_processes is None and jax.process_count() > 1
    pid = jax.process_index() if process_id is None else process_id
    nproc = jax.process_count() if num_processes is None else num_processes
    if not 0 <= pid < nproc:
        raise SweepError(f"process id {pid}: allowed 0..{nproc - 1} for {nproc} processes")
    identity = sweep_identity(spec, x64)
    if runtime and pid != 0:
        barrier("masctl-sweep-prepared")  # process 0 checks and records the directory first
        with store.lock(pid):
            chunk_size, note = store.prepare(spec, chunk_size, True, identity, nproc)
            outcome = _run_share(
                spec, store, chunk_size, pid, nproc, x64, devices, max_chunks, progress
            )
    else:
        with store.lock(pid):
            chunk_size, note = store.prepare(spec, chunk_size, resume, identity, nproc, force)
            if runtime:
                barrier("masctl-sweep-prepared")
            outcome = _run_share(
                spec, store, chunk_size, pid, nproc, x64, devices, max_chunks, progress
            )
    if runtime:
        barrier("masctl-sweep-finished")
    if merge is None:
        merge = nproc == 1 or (runtime and pid == 0)
    n_chunks = outcome.chunks_total
    if merge and store.kept(n_chunks) == n_chunks:
        outcome.results = store.merge()
    outcome.note = note
    return outcome


def _run_share(
    spec: SweepSpec,
    store: SweepStore,
    chunk_size: int,
    pid: int,
    nproc: int,
    x64: bool,
    devices: int | None,
    max_chunks: int | None,
    progress: bool,
) -> SweepOutcome:
    """Compute this process's missing chunks (verifying the finished ones first)."""
    import jax

    from masctl.engine.points import simulate_runs

    n_chunks = -(-spec.n_runs // chunk_size)
    meta = store.meta()
    assert meta is not None  # prepared
    head = results_header(spec.columns(), spec.scenario.n_agents)
    done = {c for c in store.finished() if c < n_chunks and c % nproc == pid}
    store.verify_parts(done, head, meta)
    mine = range(pid, n_chunks, nproc)  # never a list: a sweep may have millions of chunks
    todo: Iterator[int] = (c for c in mine if c not in done)
    if max_chunks is not None:
        todo = itertools.islice(todo, max_chunks)
    runs_mine = len(mine) * chunk_size - (
        n_chunks * chunk_size - spec.n_runs if (n_chunks - 1) % nproc == pid else 0
    )
    runs_todo = runs_mine - sum(len(store.runs_of(c, meta)) for c in done)
    if max_chunks is not None:
        runs_todo = min(runs_todo, max_chunks * chunk_size)
    local = jax.local_devices()
    n_dev = max(1, min(devices or len(local), len(local)))
    start, t0, runs_run, chunks_run = timestamp(), time.perf_counter(), 0, 0
    label = f"sweep {Path(spec.source).name} " + (f"[{pid}/{nproc}] " if nproc > 1 else "")
    try:
        with Progress(runs_todo, "runs", label, enabled=progress) as bar:
            for chunk in todo:
                lo, hi = chunk * chunk_size, min((chunk + 1) * chunk_size, spec.n_runs)
                run, point, seed = spec.runs(lo, hi)
                design = spec.design(point)
                metrics = simulate_runs(
                    spec.scenario,
                    design.batched,
                    seed,
                    params=spec.base_params,
                    x64=x64,
                    devices=n_dev,
                    pad_to=chunk_size,  # every chunk one compiled shape
                )
                columns = design.columns
                rows = result_rows(
                    run, point, seed, spec.columns(), columns, metrics, spec.scenario.n_agents
                )
                store.write_part(chunk, head, rows)
                runs_run += len(run)
                chunks_run += 1
                bar.update(len(run), extra=f"chunk {chunk + 1}/{n_chunks}")
    except (KeyboardInterrupt, OSError) as err:
        kept = store.kept(n_chunks)
        again = f"masctl sweep {spec.source} --out {store.root} --resume" + (
            " --x64" if x64 else ""
        )
        if isinstance(err, OSError):
            raise WorkError(
                f"{err.filename or store.root}: {err.strerror}; {kept} of {n_chunks} chunks are "
                f"kept in {store.root}: fix the cause (e.g. free disk space), then resume with "
                f"{again}"
            ) from None
        raise SweepInterrupted(
            f"interrupted: {kept} of {n_chunks} chunks kept in {store.root}; resume with {again}"
        ) from None
    seconds = time.perf_counter() - t0
    store.record_session(
        pid,
        {
            "process_id": pid,
            "num_processes": nproc,
            "start": start,
            "end": timestamp(),
            "chunks": chunks_run,
            "runs": runs_run,
            "seconds": seconds,
            "runs_per_second": runs_run / seconds if seconds > 0 else 0.0,
            "devices": [f"process {pid}: {d}" for d in local[:n_dev]],
            "chunk_size": chunk_size,
            "x64": x64,
        },
    )
    return SweepOutcome(store.root, n_chunks, chunks_run, len(done), runs_run, seconds, None)


def merge_sweep(out_dir: str | Path) -> Path:
    """Merge the part files of a finished sweep into ``results.csv`` and ``manifest.json``."""
    return SweepStore(out_dir).merge()
