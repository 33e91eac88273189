"""Sweeps and searches on a Dask cluster, the driver's side (the extra ``masctl[dask]``,
docs/cluster.md).

The driver (the process that runs `masctl.experiments.sweep.run_sweep` or
`masctl.experiments.search.run_search`) plans the work and writes the store exactly as a local run
does; the workers only simulate (`masctl.experiments.sweep.dask_worker`: plain-data tasks, the
worker plugin). A local cluster (``local:N``) starts its workers by spawn, never by fork, bound to
the loopback interface. This module imports Dask only when it connects.

Faults are Dask's: a task whose worker dies is rescheduled on another worker, up to the
scheduler's ``distributed.scheduler.allowed-failures`` (`ALLOWED_FAILURES` for a local
cluster); a task that kills that many workers fails with ``KilledWorker``, reported by the
task's name. An exception inside a task is not retried (``retries=0``): simulation is
deterministic, so it would fail again.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Generator, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.config import ConfigError, shown_value
from masctl.base.errors import MasctlError
from masctl.files.store.folder import WorkError

#: How to install what ``--dask`` needs.
INSTALL = "pip install 'masctl[dask]'"

#: Seconds to wait for a scheduler to answer, and for its first worker.
CONNECT_TIMEOUT = 30.0

#: Worker deaths a task may cause before it is reported (a local cluster's setting).
ALLOWED_FAILURES = 3

#: Tasks in flight per worker: enough to keep every worker busy while the driver writes.
IN_FLIGHT_PER_WORKER = 2

#: The most workers ``local:N`` starts.
MAX_LOCAL_WORKERS = 256

#: Address schemes of a scheduler (Dask's TCP, TLS and websocket transports).
SCHEMES = ("tcp", "tls", "ws", "wss")

#: The largest scheduler file read (Dask writes a few hundred bytes).
MAX_SCHEDULER_FILE = 1 << 20

#: What --dask accepts, for its refusals.
ALLOWED = (
    "allowed: local:N (N worker processes here), tcp://HOST:PORT (a running scheduler) or a "
    "scheduler file (dask scheduler --scheduler-file PATH)"
)


class DaskError(ConfigError):
    """A ``--dask`` value, scheduler or cluster that masctl cannot use (exit status 2)."""


class TaskFailed(WorkError):
    """A task that failed on the cluster, named (exit status 1: the work, not the input)."""


@dataclass(frozen=True)
class Target:
    """Where the workers are: ``local`` (``workers`` processes on this machine), or the
    ``address`` of a scheduler, given as such or read from a scheduler file (``source``)."""

    kind: str
    workers: int = 0
    address: str = ""
    source: str = ""

    def __str__(self) -> str:
        if self.kind == "local":
            return f"local:{self.workers}"
        return self.address if not self.source else f"{self.source} ({self.address})"


def parse_target(value: Any) -> Target:
    """``--dask``: ``local:N`` (N worker processes here), ``SCHEME://HOST:PORT`` (a running
    scheduler; SCHEME one of `SCHEMES`) or the path of a scheduler file
    (``dask scheduler --scheduler-file PATH``, read now); else `DaskError`."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    shown = shown_value(value)
    if not isinstance(value, str) or not value.strip() or value != value.strip():
        raise DaskError(f"--dask {shown}: {ALLOWED}")
    if value.startswith("local:") or value == "local":
        count = value.partition(":")[2]
        if not re.fullmatch(r"[0-9]{1,4}", count) or not 1 <= int(count) <= MAX_LOCAL_WORKERS:
            raise DaskError(
                f"--dask {shown}: local needs a worker count 1..{MAX_LOCAL_WORKERS}, e.g. local:2"
            )
        return Target("local", workers=int(count))
    if "://" in value:
        return Target("address", address=_address(value, f"--dask {shown}"))
    path = Path(value)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "is not a regular file"
        what = what if path.exists() else "does not exist"
        raise DaskError(f"--dask {shown}: the file {what}; {ALLOWED}")
    return Target("file", address=_scheduler_file(path, shown), source=value)


def _address(value: str, where: str) -> str:
    """``value`` if it is ``SCHEME://HOST:PORT`` (SCHEME in `SCHEMES`); else `DaskError`."""
    scheme, _, rest = value.partition("://")
    if scheme not in SCHEMES:
        raise DaskError(f"{where}: scheme {shown_value(scheme)}; allowed: {', '.join(SCHEMES)}")
    host, sep, port = rest.rpartition(":")
    good_host = bool(host) and host.isprintable() and not any(c.isspace() for c in host)
    if not sep or not good_host or not port.isdigit() or not 0 < int(port) < 65536:
        raise DaskError(f"{where}: allowed: {scheme}://HOST:PORT, port 1..65535")
    return value


def _scheduler_file(path: Path, shown: str) -> str:
    """The scheduler's address from a scheduler file (JSON with ``"address"``)."""
    where = f"--dask {shown}"
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_SCHEDULER_FILE + 1)
    except OSError as err:
        raise DaskError(f"{where}: cannot read the file: {err.strerror}") from None
    if len(data) > MAX_SCHEDULER_FILE:
        raise DaskError(f"{where}: more than 1 MiB; {ALLOWED}")
    try:
        document = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError):
        document = None
    address = document.get("address") if isinstance(document, dict) else None
    if not isinstance(address, str):
        raise DaskError(
            f'{where}: not a scheduler file (JSON with an "address", as dask scheduler '
            f"--scheduler-file writes it)"
        )
    return _address(address, f"{where}: address")


def require_distributed() -> None:
    """Import Dask's distributed scheduler, or `DaskError` saying how to install it."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise DaskError(f"--dask needs Dask's distributed scheduler: {INSTALL}") from None


class Pool:
    """A client of a Dask scheduler whose workers have masctl's `WorkerSetup` (`connect`);
    `map` runs tasks. ``owned``: what `close` closes (the client masctl opened, a local
    cluster); a caller's own client stays open."""

    def __init__(self, client: Any, owned: tuple = (), target: str = ""):
        self.client = client
        self.owned = list(owned)
        self.target = target or str(getattr(client, "scheduler", "") or "")

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        while self.owned:
            self.owned.pop(0).close()

    @property
    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def describe(self) -> list[str]:
        """One line per worker (its address), for a session record."""
        info = self.client.scheduler_info(n_workers=-1)["workers"]
        return [f"dask worker {addr}" for addr in sorted(info)]

    def simulate_points(
        self,
        scenario: Any,
        points: Mapping[str, Any],
        seeds: Any,
        *,
        params: Mapping[str, Any] | None = None,
        x64: bool = False,
        devices: int | None = None,
        name: str = "batch",
    ) -> dict[str, np.ndarray]:
        """`masctl.engine.points.simulate_points` (same arguments, same metrics) on the workers
        (`points_on`), for a caller that takes that function as an argument (tune)."""
        from masctl.files.store.identity import environment

        return points_on(
            self,
            scenario,
            points,
            seeds,
            params=params,
            x64=x64,
            devices=devices,
            environment=environment(x64),
            name=name,
        )

    def map(self, tasks: Iterable[tuple[str, str, Any, Any]]) -> Iterator[tuple[Any, dict]]:
        """Run ``(key, name, tag, task)`` items (``key``: the task's name on the dashboard,
        ``name``: its name in messages) on the cluster, at most `IN_FLIGHT_PER_WORKER` per
        worker at a time (a sweep may have millions of chunks); yields ``(tag, metrics)`` as
        tasks finish, in any order. A failed task raises `TaskFailed` naming it; leaving the
        loop early (a failure, Ctrl-C, an error while writing) cancels what is in flight."""
        from distributed import as_completed

        from masctl.experiments.sweep.dask_worker import simulate_task

        items = iter(tasks)
        pending: dict[str, tuple[str, Any, Any]] = {}
        done = as_completed(loop=self.client.loop)
        try:
            for _ in range(self.workers * IN_FLIGHT_PER_WORKER):
                if not self._submit(simulate_task, items, pending, done):
                    break
            for future in done:
                name, tag, _ = pending.pop(future.key)
                metrics = _result(future, name)
                self._submit(simulate_task, items, pending, done)
                yield tag, metrics
        finally:
            if pending:
                self.client.cancel([future for _, _, future in pending.values()])

    def _submit(self, function: Any, items: Iterator, pending: dict, done: Any) -> bool:
        item = next(items, None)
        if item is None:
            return False
        key, name, tag, task = item
        key = f"{key}-{os.urandom(6).hex()}"  # unique: a resumed or repeated run submits anew
        future = self.client.submit(function, task, key=key, pure=False, retries=0)
        pending[future.key] = (name, tag, future)
        done.add(future)
        return True


def _result(future: Any, name: str) -> dict:
    """A finished task's metrics, or `TaskFailed` naming the task and the cause."""
    from distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker:
        raise TaskFailed(
            f"{name} failed: every worker that ran it died (the scheduler's allowed-failures "
            f"was reached), so it is not retried; run it without --dask, or give the workers "
            f"more memory, to see why"
        ) from None
    except MasctlError as err:
        raise TaskFailed(f"{name} failed on a worker: {err}") from None
    except Exception as err:
        text = str(err).splitlines()[0][:300] if str(err) else ""
        raise TaskFailed(f"{name} failed on a worker: {type(err).__name__}: {text}") from None


def connect(
    target: Any,
    *,
    devices: int | None = None,
    security: Any = None,
    timeout: float = CONNECT_TIMEOUT,
) -> Pool:
    """A `Pool` for ``target``: a ``--dask`` string (`parse_target`), a `Target`, a
    ``distributed.Client`` of the caller's (left open when the pool closes) or a `Pool`.

    Arguments:
        devices: XLA CPU devices per worker (default: one per core; ``local:N`` gives each of
            its workers an equal share of this machine's cores).
        security: a ``distributed.security.Security`` (TLS certificates) for the scheduler;
            ``tls://`` addresses need one, or Dask's configuration (docs/cluster.md).
        timeout: seconds to wait for the scheduler and for its first worker.

    Raises `DaskError` for a bad value, a missing Dask, an unreachable scheduler or one with no
    worker after ``timeout``.
    """
    if isinstance(target, Pool):
        return target
    if not (isinstance(timeout, int | float) and math.isfinite(timeout) and timeout > 0):
        raise DaskError(f"timeout = {shown_value(timeout)}: allowed: seconds > 0")
    require_distributed()
    from distributed import Client
    from distributed.security import Security

    if security is not None and not isinstance(security, Security):
        raise DaskError(
            f"security = {shown_value(security)}: allowed: a distributed.security.Security"
        )
    if isinstance(target, Client):
        return _ready(Pool(target), devices, timeout)
    target = target if isinstance(target, Target) else parse_target(target)
    if target.kind == "local":
        share = devices or max(1, (os.cpu_count() or 1) // target.workers)
        return _ready(_local(target.workers, security), share, timeout)
    security = security if security is not None else Security()  # Dask's configuration
    _knock(target, security, timeout)
    try:
        client = Client(target.address, timeout=timeout, security=security, set_as_default=False)
    except Exception as err:  # whatever the transport raises, one line
        raise DaskError(f"--dask {target}: cannot connect ({_reason(err)})") from None
    return _ready(Pool(client, (client,), str(target)), devices, timeout)


def _knock(target: Target, security: Any, timeout: float) -> None:
    """Open and close one connection to the scheduler, so that an unreachable one is refused
    before a ``Client`` exists (a client that failed to start lingers and blocks the exit)."""
    import asyncio

    from distributed.comm import connect as open_comm

    async def knock() -> None:
        comm = await open_comm(
            target.address, timeout=timeout, **security.get_connection_args("client")
        )
        await comm.close()

    try:
        asyncio.run(knock())
    except Exception as err:  # refused, timed out, TLS, garbage: one line
        reason = _reason(err)
        advice = "start one (dask scheduler) or check the address"
        if target.address.startswith("tls://"):
            advice = "check the address and the TLS certificates (docs/cluster.md, Security)"
        raise DaskError(f"--dask {target}: no scheduler answered ({reason}); {advice}") from None


def _reason(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return (text[0][:200] if text else "") or type(err).__name__


def _local(n_workers: int, security: Any) -> Pool:
    """A local cluster of ``n_workers`` worker processes started by spawn, one task at a time
    each, bound to the loopback interface."""
    import dask
    from distributed import Client, LocalCluster

    settings = {
        "distributed.worker.multiprocessing-method": "spawn",
        "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
        # one task on a worker at a time, the rest queued on the scheduler: a worker's death
        # then counts against the chunk it was running only
        "distributed.scheduler.worker-saturation": 1.0,
    }
    with dask.config.set(settings):
        try:
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=":0" if _has_bokeh() else None,
                silence_logs=50,
                **({"security": security} if security is not None else {}),
            )
        except (RuntimeError, OSError, TimeoutError) as err:
            raise DaskError(
                f"--dask local:{n_workers}: the workers did not start ({type(err).__name__}: "
                f"{str(err).strip()[:200]}); workers start by spawn, which imports the main "
                f"script again: in a script, call masctl under if __name__ == '__main__':"
            ) from None
        client = Client(cluster, set_as_default=False)
    return Pool(client, (client, cluster), f"local:{n_workers}")


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _ready(pool: Pool, devices: int | None, timeout: float) -> Pool:
    """Register `WorkerSetup` (on the workers there are and every later one) and wait for a
    worker; `DaskError` when none comes within ``timeout``."""
    try:
        pool.client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        pool.close()
        raise DaskError(
            f"--dask {pool.target}: the scheduler has no worker after {timeout:g} s; start "
            f"workers (dask worker ADDRESS) or use --dask local:N"
        ) from None
    from masctl.experiments.sweep.dask_worker import WorkerSetup

    pool.client.register_plugin(WorkerSetup(devices, _cache(), _plugin_files()))
    return pool


def _cache() -> str | None:
    from masctl.base.compilation_cache import cache_dir

    directory = cache_dir()
    return None if directory is None else str(directory)


def _plugin_files() -> tuple[str, ...]:
    from masctl import plugins

    return tuple(
        item["source"] for item in plugins.loaded_plugins() if Path(item["source"]).is_file()
    )


def computed_on(
    pool: Pool,
    spec: Any,
    todo: Iterable[int],
    chunk_size: int,
    x64: bool,
    devices: int | None,
    environment: dict,
) -> Generator[tuple[int, tuple, dict], None, None]:
    """A sweep's chunks of ``todo`` simulated on ``pool``'s workers, as the local path yields
    them (`masctl.experiments.sweep.execute`): (chunk, (run, point, seed, swept columns), metrics),
    in the order they finish. Each task is the local call: the chunk padded to ``chunk_size``."""
    from masctl.experiments.sweep.dask_worker import Task
    from masctl.experiments.sweep.structure import call_size, chunk_calls, chunk_inputs

    def tasks() -> Iterator[tuple[str, str, Any, Any]]:
        for chunk in todo:
            run, point, seed, design = chunk_inputs(spec, chunk, chunk_size)
            calls = tuple(chunk_calls(spec, point, seed, design.batched)) if spec.structure else ()
            task = Task(
                spec.scenario,
                design.batched,
                seed,
                spec.base_params,
                x64,
                devices,
                call_size(spec, chunk_size),
                environment,
                calls,
            )
            name = f"chunk {chunk} (runs {run[0]}..{run[-1]})"
            yield f"masctl-chunk-{chunk}", name, (chunk, run, point, seed, design.columns), task

    for (chunk, run, point, seed, columns), metrics in pool.map(tasks()):
        yield chunk, (run, point, seed, columns), metrics


def points_on(
    pool: Pool,
    scenario: Any,
    points: Mapping[str, Any],
    seeds: Any,
    *,
    params: Mapping[str, Any] | None,
    x64: bool,
    devices: int | None,
    environment: dict,
    name: str,
) -> dict[str, np.ndarray]:
    """`masctl.engine.points.simulate_points` on ``pool``'s workers: the runs laid out as there,
    cut into one slice per worker (whole `masctl.engine.runner.LANES`, at most the local path's call
    size), each padded by repeating its last run as the local call pads; the metrics of every
    run in order. A run's bits do not depend on its batch (`masctl.engine.runner`), so they are the
    local ones."""
    from masctl.engine.points import layout
    from masctl.engine.runner import LANES, batch_layout
    from masctl.experiments.sweep.dask_worker import Task

    n_points = len(next(iter(points.values()))) if points else 1
    index, seed = layout(n_points, seeds)
    batched = {k: np.asarray(v)[index] for k, v in points.items()}
    size = len(seed)
    share = -(-size // pool.workers)
    step = min(-(-share // LANES) * LANES, batch_layout(size, devices)[1])
    starts = range(0, size, step)

    def tasks() -> Iterator[tuple[str, str, Any, Any]]:
        for lo in starts:
            rows = slice(lo, lo + step)
            part = {k: v[rows] for k, v in batched.items()}
            task = Task(scenario, part, seed[rows], params, x64, devices, step, environment)
            label = f"{name}, runs {lo}..{min(lo + step, size) - 1}"
            yield f"masctl-{name.replace(' ', '-')}", label, lo, task

    parts = dict(pool.map(tasks()))
    return {k: np.concatenate([parts[lo][k] for lo in starts]) for k in parts[0]}
