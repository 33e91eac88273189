"""Sweeps and searches on a Dask cluster (masctl.experiments.sweep.dask_pool, the extra
masctl[dask]): the same bytes as a local run, a worker killed mid-chunk, a chunk that kills every
worker, a driver killed and resumed, and the refusals of --dask.

One local cluster of 2 worker processes (1 XLA device each) serves the file; the sweep and
the search use the same tiny scenario, so each worker compiles one shape."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
import cloudpickle  # noqa: E402
from distributed.diagnostics.plugin import WorkerPlugin  # noqa: E402
from test_sweep import TINY  # noqa: E402

from masctl.cli import main  # noqa: E402
from masctl.experiments.search import run_search  # noqa: E402
from masctl.experiments.sweep import run_sweep  # noqa: E402
from masctl.experiments.sweep.dask_pool import DaskError, TaskFailed, connect, parse_target  # noqa: E402

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the test plug-ins below

#: 6 points x 2 seeds of 20 Euler steps: tests/test_sweep.py's tiny sweep.
SWEEP = TINY

#: 3 generations of 32 points x 2 seeds, on the sweep's scenario (one compiled shape).
SEARCH = """\
[scenario]
horizon = 0.02
integrator = "euler"

[search]
budget = 192
batch = 64
seed = 7
agent = 1

[search.axes]
c1 = { low = 5.0, high = 40.0, log = true }
H = { low = 0.0, high = 1.5 }

[run]
seeds = 2
"""


@pytest.fixture(scope="module")
def pool():
    with connect("local:2") as pool:
        yield pool


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("daskfiles")
    (root / "tiny.toml").write_text(SWEEP)
    (root / "tiny.search.toml").write_text(SEARCH)
    return {"sweep": root / "tiny.toml", "search": root / "tiny.search.toml"}


@pytest.fixture(scope="module")
def reference(files, tmp_path_factory) -> str:
    """results.csv of the local sweep, chunk size 2."""
    out = tmp_path_factory.mktemp("local")
    run_sweep(files["sweep"], out, chunk_size=2, progress=False)
    return (out / "results.csv").read_text()


def _compiled_programs() -> int:
    """On a worker: the programs its process has compiled for `masctl.simulate_batch`."""
    from masctl.engine import runner

    return runner._compiled._cache_size()


def _ran(stream, prefix: str) -> int:
    """How many tasks of a task stream had keys starting with ``prefix``."""
    return sum(str(item["key"]).startswith(prefix) for item in stream.data)


class Kill(WorkerPlugin):
    """Ends a worker process while it runs a task whose key starts with ``prefix``: once in
    all (``once``: the first to create ``flag``), or every time."""

    name = "test-kill"

    def __init__(self, prefix: str, flag: str, once: bool = True):
        self.prefix, self.flag, self.once = prefix, flag, once

    def transition(self, key, start, finish, *args, **kwargs):
        if finish != "executing" or not str(key).startswith(self.prefix):
            return
        if self.once:
            try:
                os.close(os.open(self.flag, os.O_CREAT | os.O_EXCL))
            except FileExistsError:
                return
        os._exit(1)


class Slow(WorkerPlugin):
    """Delays each task by ``seconds``, so that a driver can be killed mid-sweep."""

    name = "test-slow"

    def __init__(self, seconds: float):
        self.seconds = seconds

    def transition(self, key, start, finish, *args, **kwargs):
        if finish == "executing":
            time.sleep(self.seconds)


def test_sweep_and_search_are_the_local_bytes(pool, files, reference, tmp_path):
    out = tmp_path / "sweep"
    with distributed.get_task_stream(client=pool.client) as stream:
        outcome = run_sweep(files["sweep"], out, chunk_size=2, progress=False, dask=pool)
    assert outcome.chunks_run == 6 and (out / "results.csv").read_text() == reference
    assert _ran(stream, "masctl-chunk-") == 6
    programs = pool.client.run(_compiled_programs)  # one shape: compiled once per worker
    assert set(programs.values()) <= {0, 1} and sum(programs.values()) >= 1, programs
    here, there = tmp_path / "here", tmp_path / "there"
    run_search(files["search"], here, progress=False, plot=False)
    with distributed.get_task_stream(client=pool.client) as stream:
        run_search(files["search"], there, progress=False, plot=False, dask=pool)
    assert _ran(stream, "masctl-generation-") == 3 * 2  # a slice per worker and generation
    for name in ("results.csv", "search.csv"):
        assert (here / name).read_bytes() == (there / name).read_bytes(), name


def test_killed_worker_chunk_is_retried_and_a_killer_chunk_is_named(
    pool, files, reference, tmp_path
):
    client = pool.client
    client.register_plugin(Kill("masctl-chunk-2-", str(tmp_path / "killed")))
    try:
        run_sweep(files["sweep"], tmp_path / "a", chunk_size=2, progress=False, dask=pool)
    finally:
        client.unregister_worker_plugin("test-kill")
    assert (tmp_path / "killed").exists()  # a worker died running chunk 2
    assert (tmp_path / "a" / "results.csv").read_text() == reference
    old = client.run_on_scheduler(_allowed_failures, 0)
    client.register_plugin(Kill("masctl-chunk-4-", "", once=False))
    try:
        with pytest.raises(TaskFailed, match=r"chunk 4 \(runs 8\.\.9\) failed: every worker"):
            run_sweep(files["sweep"], tmp_path / "b", chunk_size=2, progress=False, dask=pool)
    finally:
        client.unregister_worker_plugin("test-kill")
        client.run_on_scheduler(_allowed_failures, old)
    client.wait_for_workers(2, timeout=60)


def _allowed_failures(value: int, dask_scheduler=None) -> int:
    old = dask_scheduler.allowed_failures
    dask_scheduler.allowed_failures = value
    return old


def test_killed_driver_resumes(pool, files, reference, tmp_path):
    """A driver on the cluster's scheduler address, killed (SIGKILL) after its first parts;
    the resumed sweep writes the local table."""
    out = tmp_path / "out"
    pool.client.register_plugin(Slow(0.3))
    cmd = [sys.executable, "-m", "masctl.cli", "sweep", str(files["sweep"]), "--out", str(out)]
    cmd += ["--chunk-size", "2", "--quiet", "--dask", pool.client.scheduler.address]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("parts/part-*.csv"))) < 1 and time.monotonic() < deadline:
            assert driver.poll() is None, driver.stderr.read().decode()
            time.sleep(0.05)
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)
    finally:
        pool.client.unregister_worker_plugin("test-slow")
        if driver.poll() is None:
            driver.kill()
    assert not (out / "results.csv").exists()
    again = run_sweep(files["sweep"], out, resume=True, progress=False, dask=pool)
    assert again.chunks_skipped >= 1 and again.chunks_skipped + again.chunks_run == 6
    assert (out / "results.csv").read_text() == reference


# --- refusals (no cluster) ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, fragment",
    [
        ("local:0", "worker count 1..256"),
        ("local:x", "worker count"),
        ("local:", "worker count"),
        ("local:100000", "worker count"),
        ("http://h:1", "scheme 'http'"),
        ("tcp://host", "tcp://HOST:PORT"),
        ("tcp://host:0", "port 1..65535"),
        ("tcp://:8786", "tcp://HOST:PORT"),
        ("", "allowed: local:N"),
        (" local:2", "allowed: local:N"),
        ("missing.json", "does not exist"),
        ("ucx://h:1", "scheme 'ucx'"),
        ("local:2" * 1000, "(7,002 characters)"),
    ],
)
def test_bad_dask_values_are_refused(value, fragment):
    with pytest.raises(DaskError, match=re.escape(fragment)) as info:
        parse_target(value)
    assert len(str(info.value)) < 300


@pytest.mark.parametrize(
    "data, fragment",
    [
        (b"", "not a scheduler file"),
        (b"\x00garbage", "not a scheduler file"),
        (b'["tcp://h:1"]', "not a scheduler file"),
        (b'{"address": 5}', "not a scheduler file"),
        (b'{"address": "http://h:1"}', "address: scheme 'http'"),
        (b"[" + b"1," * 600_000 + b"1]", "more than 1 MiB"),
    ],
)
def test_bad_scheduler_files_are_refused(tmp_path, data, fragment):
    path = tmp_path / "scheduler.json"
    path.write_bytes(data)
    with pytest.raises(DaskError, match=re.escape(fragment)):
        parse_target(str(path))


def test_a_scheduler_file_gives_its_address(tmp_path):
    path = tmp_path / "scheduler.json"
    path.write_bytes(b'\xef\xbb\xbf{\r\n"address": "tcp://10.0.0.5:8786", "id": "x"}\r\n')
    assert parse_target(str(path)).address == "tcp://10.0.0.5:8786"


def test_cli_refusals_are_one_line(files, tmp_path, capsys, monkeypatch):
    sweep = ["sweep", str(files["sweep"]), "--out", str(tmp_path / "o")]
    cases = [
        (sweep + ["--dask", "local:0"], "worker count"),
        (sweep + ["--dask", str(tmp_path)], "the file is a folder"),
        (sweep + ["--dask", "local:2", "--coordinator", "127.0.0.1:1"], "not with --coordinator"),
        (sweep + ["--dask", "local:2", "--no-runtime"], "not with --no-runtime"),
        (sweep + ["--dask", "local:2", "--process-id", "0"], "not with --process-id"),
        (["search", str(files["search"]), "--dask", "tcp://h:x"], "HOST:PORT"),
    ]
    for argv, fragment in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert fragment in err and len(err.strip().splitlines()) == 1, err
    monkeypatch.setenv("MASCTL_PROCESS_ID", "0")
    assert main(sweep + ["--dask", "local:2"]) == 2
    assert "not with MASCTL_PROCESS_ID" in capsys.readouterr().err
    monkeypatch.delenv("MASCTL_PROCESS_ID")
    monkeypatch.setitem(sys.modules, "distributed", None)  # Dask not installed
    assert main(sweep + ["--dask", "local:2"]) == 2
    assert "pip install 'masctl[dask]'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_is_refused_within_the_timeout():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens
    start = time.monotonic()
    with pytest.raises(DaskError, match=f"tcp://127.0.0.1:{port}: no scheduler answered"):
        connect(f"tcp://127.0.0.1:{port}", timeout=1)
    assert time.monotonic() - start < 20


def test_a_worker_in_another_environment_is_refused():
    """A worker whose environment differs from the driver's fails its task, naming what
    differs (checked on the worker, before its first run)."""
    from masctl.experiments.sweep.dask_worker import check_environment
    from masctl.files.store.folder import WorkError
    from masctl.files.store.identity import environment

    check_environment(environment(False), False)
    with pytest.raises(WorkError, match=r"other numbers than the driver \(jax: .0\.0\.1. then"):
        check_environment(dict(environment(False), jax="0.0.1"), False)


def test_tune_on_dask_is_the_local_tune(pool, tmp_path):
    """The smoothed estimator's hard batches, the selection and the re-simulation on the
    workers: the same history and results as a local tune."""
    import copy

    from masctl.experiments import tune

    doc = {
        "scenario": {"preset": "paper", "horizon": 0.02, "integrator": "euler"},
        "objective": {"agents": [1], "lambda": [0.0, 0.1], "seeds": [0]},
        "tune": {"c1": {"lower": 14.5, "upper": 40.0}, "rho_bar": {"lower": 0.01, "upper": 1.0}},
        "optimizer": {"name": "adam", "learning_rate": 0.05, "steps": 3},
        "gradient": {"estimator": "smoothed", "pairs": 4, "sigma": 0.05},
        "evaluate": {"seeds": [7]},
    }
    spec = tune.parse_spec(copy.deepcopy(doc))
    here = tune.tune(spec, tmp_path / "here", progress=False)
    with distributed.get_task_stream(client=pool.client) as stream:
        there = tune.tune(spec, tmp_path / "there", progress=False, dask=pool)
    assert _ran(stream, "masctl-batch-") == 3 + 2  # the steps, the selection, the evaluation
    assert here is not None and there is not None
    assert here["tuned"] == there["tuned"] and here["start"] == there["start"]
    history = [(tmp_path / d / "history.csv").read_bytes() for d in ("here", "there")]
    assert history[0] == history[1]


def test_a_structure_sweep_on_the_cluster_is_the_local_one(pool, tmp_path):
    """A chunk of several structures is one task of one call per structure (the calls travel
    as plain data), and the table is the local table's bytes."""
    path = tmp_path / "structure.toml"
    path.write_text(
        SWEEP.split("[grid]")[0]
        + "[structure]\nsensor_agents = [1, 3]\n[grid]\nc1 = [10.0, 12.0]\n"
    )
    here, there = tmp_path / "here", tmp_path / "there"
    run_sweep(path, here, chunk_size=3, progress=False)  # a chunk spans both structures
    run_sweep(path, there, chunk_size=3, progress=False, dask=pool)
    assert (here / "results.csv").read_bytes() == (there / "results.csv").read_bytes()
    assert len((here / "results.csv").read_text().splitlines()) == 1 + 2 * 2
