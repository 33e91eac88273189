"""Fault injection on a sweep's results store (masctl.experiments.sweep.store): kills at chunk
boundaries and mid-write, damaged, missing and foreign part files, a lost parts/sweep.json, a resume
in another precision, a second process on the same folder, SIGINT and SIGKILL of a real process.
Every case either resumes to the byte-identical table or is refused with a message, and
results.csv is never replaced by a worse one."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from strict_json import loads as strict_loads
from test_sweep import TINY as SWEEP_TINY

import masctl.engine.runner
from masctl.cli import main
from masctl.experiments.sweep import SweepError, SweepInterrupted, merge_sweep, run_sweep
from masctl.files.store import WorkError

#: test_sweep.py's tiny sweep (6 points x 2 seeds, 20 Euler steps) with more seeds: every chunk
#: size used here (2 .. 64) runs as one compiled call of 64 runs on 2 devices, compiled once.
TINY = SWEEP_TINY.replace("seeds = 2", "seeds = SEEDS")


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("file") / "tiny.toml"
    path.write_text(TINY.replace("SEEDS", "2"))
    return path


@pytest.fixture(scope="module")
def reference(tiny_file, tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp("reference")
    run_sweep(tiny_file, out, chunk_size=4, progress=False)
    return (out / "results.csv").read_text()


def _sweep(tiny_file, out, **kw):
    kw.setdefault("chunk_size", 2)
    return run_sweep(tiny_file, out, progress=False, **kw)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kills_at_random_chunk_boundaries_resume_to_the_same_table(
    tiny_file, reference, tmp_path, seed
):
    rng = np.random.default_rng(seed)
    stops = sorted(rng.choice(np.arange(1, 6), size=2, replace=False))
    first = _sweep(tiny_file, tmp_path, max_chunks=int(stops[0]))
    assert first.results is None and not (tmp_path / "results.csv").exists()
    second = _sweep(tiny_file, tmp_path, resume=True, max_chunks=int(stops[1] - stops[0]))
    assert second.chunks_skipped == stops[0] and second.results is None
    last = _sweep(tiny_file, tmp_path, resume=True, chunk_size=int(rng.integers(3, 9)))
    assert last.chunks_run == 6 - stops[1] and last.note.startswith("resuming with the sweep's")
    assert (tmp_path / "results.csv").read_text() == reference


@pytest.mark.parametrize("fail_at", [0, 3])
def test_a_crash_while_writing_a_part_loses_only_that_chunk(
    tiny_file, reference, tmp_path, monkeypatch, fail_at
):
    """The rename of part ``fail_at`` fails (a crash between write and rename): no part file
    and no temporary file of it are left; a temporary file a kill leaves is ignored."""
    import masctl.base.atomic

    real, calls = os.replace, []

    def replace(src, dst):
        if Path(dst).name.startswith("part-"):
            calls.append(dst)
            if len(calls) == fail_at + 1:
                raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(masctl.base.atomic.os, "replace", replace)
    with pytest.raises(WorkError, match=f"No space left.*{fail_at} of 6 chunks are kept.*--resume"):
        _sweep(tiny_file, tmp_path)
    monkeypatch.setattr(masctl.base.atomic.os, "replace", real)
    parts = sorted(p.name for p in (tmp_path / "parts").iterdir() if p.name.startswith("part-"))
    assert parts == [f"part-{c:06d}.csv" for c in range(fail_at)]
    assert not list((tmp_path / "parts").glob(".part-*"))
    (tmp_path / "parts" / f".part-{fail_at:06d}.csv.99.ab.tmp").write_text("run,point\n0,")
    assert not (tmp_path / "parts" / "process-0.lock").exists()  # released on the error
    _sweep(tiny_file, tmp_path, resume=True)
    assert (tmp_path / "results.csv").read_text() == reference


def _truncate(path: Path) -> None:
    text = path.read_text()
    path.write_text(text[: text.index("\n", text.index("\n") + 1) + 9])  # mid-row


def _edit(path: Path) -> None:
    lines = path.read_text().split("\n")
    cells = lines[1].split(",")
    cells[5] = "0.5"  # mae_1 of the first run, by hand
    lines[1] = ",".join(cells)
    path.write_text("\n".join(lines))


DAMAGES = {
    "truncated": (_truncate, "no end line: the file is incomplete"),
    "empty": (lambda p: p.write_text(""), "empty file"),
    "edited": (_edit, "checksum mismatch: changed after it was written"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_part_is_refused_by_name_and_results_csv_is_kept(
    tiny_file, reference, tmp_path, damage
):
    _sweep(tiny_file, tmp_path)
    part = tmp_path / "parts" / "part-000002.csv"
    apply, problem = DAMAGES[damage]
    apply(part)
    with pytest.raises(SweepError) as info:
        merge_sweep(tmp_path)
    assert str(info.value) == (
        f"1 damaged part file(s): {part}: damaged ({problem}); {tmp_path / 'results.csv'} was "
        f"not changed. Delete the damaged part file(s), recompute them with masctl sweep "
        f"{tmp_path / 'sweep.toml'} --out {tmp_path} --resume, then merge"
    )
    assert (tmp_path / "results.csv").read_text() == reference  # the last good table
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".results")]
    with pytest.raises(SweepError) as info:
        _sweep(tiny_file, tmp_path, resume=True)
    assert str(info.value) == (
        f"1 damaged part file(s): {part}: damaged ({problem}); delete the damaged part file(s) "
        f"and resume again: their chunks are then recomputed (a run's results depend only on "
        f"the sweep and its seed)"
    )
    part.unlink()
    assert _sweep(tiny_file, tmp_path, resume=True).chunks_run == 1
    assert (tmp_path / "results.csv").read_text() == reference


def test_a_deleted_or_foreign_part(tiny_file, reference, tmp_path):
    _sweep(tiny_file, tmp_path)
    parts = tmp_path / "parts"
    (parts / "part-000004.csv").unlink()
    with pytest.raises(SweepError, match=r"cannot merge: 1 of 6 chunks missing \(4\)"):
        merge_sweep(tmp_path)
    (parts / "part-000004.csv").write_bytes((parts / "part-000001.csv").read_bytes())  # copied
    with pytest.raises(SweepError, match=r"part-000004.csv: damaged \(it holds chunk 1, not 4\)"):
        merge_sweep(tmp_path)
    assert (tmp_path / "results.csv").read_text() == reference
    (parts / "part-000004.csv").unlink()
    _sweep(tiny_file, tmp_path, resume=True)
    assert (tmp_path / "results.csv").read_text() == reference


def test_a_sound_part_of_the_wrong_shape_is_refused():
    """`verified` checks what a chunk must hold beyond the checksum: a self-consistent part
    (its end line matches its text) with other columns, another row count or other run ids
    than the chunk's is refused, each with its own reason; the part as written is accepted."""
    from masctl.files.store.parts import part_text, verified

    head = ["run", "c1", "mae_1"]
    rows = [["4", "15", "0.02"], ["5", "16", "0.03"]]
    store = "ab" * 32
    sound = part_text(2, head, rows, store).encode()
    assert verified(sound, 2, head, range(4, 6), store) == ("4,15,0.02\n5,16,0.03\n", None)
    cases = {
        "its columns differ from the run's": (sound, ["run", "c2", "mae_1"], range(4, 6)),
        "2 rows, expected 3": (sound, head, range(4, 7)),
        "row of run 6 malformed": (sound, head, range(6, 8)),  # another chunk size's ids
        "1 rows, expected 2": (part_text(2, head, rows[:1], store).encode(), head, range(4, 6)),
        "row of run 5 malformed": (
            part_text(2, head, [rows[0], ["5", "16"]], store).encode(),
            head,
            range(4, 6),
        ),
    }
    for reason, (raw, want_head, runs) in cases.items():
        assert verified(raw, 2, want_head, runs, store) == ("", reason), reason
    other = "cd" * 32  # a sound part of another run (same columns, same chunk)
    assert verified(part_text(2, head, rows, other).encode(), 2, head, range(4, 6), store) == (
        "",
        f"it belongs to another run (store identity {other[:16]}, this folder's {store[:16]})",
    )


def test_a_lost_sweep_json_is_a_clear_error(tiny_file, tmp_path, capsys):
    _sweep(tiny_file, tmp_path, max_chunks=3)
    (tmp_path / "parts" / "sweep.json").unlink()
    code = main(["sweep", str(tiny_file), "--out", str(tmp_path), "--resume", "--quiet"])
    assert code == 2
    assert capsys.readouterr().err.endswith(
        f"{tmp_path}: cannot resume: 3 part file(s) but no {tmp_path / 'parts' / 'sweep.json'} "
        f"(it records the sweep's identity, so they cannot be verified); delete "
        f"{tmp_path / 'parts'} to start again, or choose another --out\n"
    )
    with pytest.raises(SweepError, match="no sweep here"):
        merge_sweep(tmp_path)


def test_resume_in_another_precision_is_refused(tiny_file, reference, tmp_path):
    _sweep(tiny_file, tmp_path, max_chunks=2)
    meta = strict_loads((tmp_path / "parts" / "sweep.json").read_text())
    environment = meta["identity"]["environment"]
    assert environment["precision"] == "float32"
    assert set(environment) == {
        "precision",
        "code",
        "jax",
        "jaxlib",
        "platform",
        "xla_flags",
        "plugins",
    }
    with pytest.raises(SweepError) as info:
        _sweep(tiny_file, tmp_path, resume=True, x64=True)
    assert str(info.value) == (
        f"{tmp_path}: refusing to resume: it holds another sweep ({tiny_file}); what differs: "
        f'environment.precision: "float32" then, "float64" now (resume with the precision '
        f"it was started with (--x64 is float64)); choose another --out, or run it as it was"
    )
    edited = json.loads(json.dumps(meta))
    edited["identity"]["environment"]["jax"] = "0.0.1"
    edited["identity_sha256"] = "0" * 64
    (tmp_path / "parts" / "sweep.json").write_text(json.dumps(edited))
    with pytest.raises(SweepError, match='environment.jax: "0.0.1" then, "'):
        _sweep(tiny_file, tmp_path, resume=True)
    edited["identity"]["environment"]["code"] = "f" * 64
    (tmp_path / "parts" / "sweep.json").write_text(json.dumps(edited))
    with pytest.raises(SweepError, match='environment.code: "f{64}" then.*sources changed'):
        _sweep(tiny_file, tmp_path, resume=True)
    (tmp_path / "parts" / "sweep.json").write_text(json.dumps(meta))
    _sweep(tiny_file, tmp_path, resume=True)
    assert (tmp_path / "results.csv").read_text() == reference


def test_the_code_fingerprint_covers_the_model_and_engine_not_the_presentation():
    """The identity keys on the sources a run's numbers pass through, not on the version."""
    from masctl.files.store import identity

    root = Path(identity.__file__).resolve().parents[2]
    files = {p.relative_to(root).as_posix() for p in identity.fingerprint_files()}
    for name in (
        "engine/simulation.py",
        "model/metrics.py",
        "mechanisms/event.py",
        "files/store/parts.py",
    ):
        assert name in files
    assert not any(f.startswith(("analysis/plots/", "cli/")) for f in files)
    assert all((root / name).exists() for name in identity.PRESENTATION)
    assert identity.environment(False)["code"] == identity.code_fingerprint()
    assert "masctl" not in identity.environment(False)


def test_a_second_process_on_the_folder_is_refused_and_a_dead_ones_lock_taken_over(
    tiny_file, reference, tmp_path
):
    _sweep(tiny_file, tmp_path, max_chunks=1)
    lock = tmp_path / "parts" / "process-0.lock"
    assert not lock.exists()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        host = socket.gethostname()
        lock.write_text(json.dumps({"pid": holder.pid, "host": host, "since": "now"}))
        with pytest.raises(SweepError) as info:
            _sweep(tiny_file, tmp_path, resume=True)
        assert str(info.value) == (
            f"{tmp_path}: another masctl process (pid {holder.pid} on this host) is working on "
            f"this folder: its lock file is {lock}; wait for it to finish or stop it; if that "
            f"process is gone (e.g. after a restart), delete {lock} and run again"
        )
    finally:
        holder.kill()
        holder.wait()
    lock.write_text(json.dumps({"pid": holder.pid, "host": "node17", "since": "now"}))
    with pytest.raises(SweepError, match=f"pid {holder.pid} on host node17.*delete {lock}"):
        _sweep(tiny_file, tmp_path, resume=True)
    lock.write_text(json.dumps({"pid": holder.pid, "host": host, "since": "now"}))  # dead
    assert _sweep(tiny_file, tmp_path, resume=True).chunks_run == 5
    assert not lock.exists() and (tmp_path / "results.csv").read_text() == reference


def test_ctrl_c_says_what_was_kept_and_how_to_resume(tiny_file, reference, tmp_path, capsys):
    real, calls = masctl.engine.runner.simulate_batch, []

    def interrupted(*args, **kw):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kw)

    masctl.engine.runner.simulate_batch = interrupted
    try:
        argv = ["sweep", str(tiny_file), "--out", str(tmp_path), "--chunk-size", "2", "--quiet"]
        assert main(argv) == 130
    finally:
        masctl.engine.runner.simulate_batch = real
    assert capsys.readouterr().err == (
        f"masctl sweep: interrupted: 2 of 6 chunks kept in {tmp_path}; resume with masctl "
        f"sweep {tiny_file} --out {tmp_path} --resume\n"
    )
    with pytest.raises(SweepInterrupted):  # the library raises a KeyboardInterrupt
        masctl.engine.runner.simulate_batch = lambda *a, **k: (_ for _ in ()).throw(
            KeyboardInterrupt
        )
        try:
            _sweep(tiny_file, tmp_path, resume=True)
        finally:
            masctl.engine.runner.simulate_batch = real
    _sweep(tiny_file, tmp_path, resume=True)
    assert (tmp_path / "results.csv").read_text() == reference


def test_a_real_process_interrupted_mid_sweep_resumes_to_the_same_table(tmp_path):
    """A `masctl sweep` process gets SIGINT after some parts are written (chunks of 2 runs, 60
    chunks): one line, exit status 130, its lock released; resumed here, the table equals an
    uninterrupted run's. (A SIGKILL leaves its lock, taken over as in the lock test above.)"""
    sig, parts_first = signal.SIGINT, 2
    path = tmp_path / "long.toml"
    path.write_text(TINY.replace("SEEDS", "20"))
    whole = tmp_path / "whole"
    run_sweep(path, whole, chunk_size=64, progress=False)
    out = tmp_path / "out"
    env = dict(os.environ, MASCTL_CACHE_DIR="off")
    cmd = [sys.executable, "-m", "masctl.cli", "sweep", str(path), "--out", str(out)]
    proc = subprocess.Popen(
        cmd + ["--chunk-size", "2", "--quiet"], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while len(list(out.glob("parts/part-*.csv"))) < parts_first:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.002)
        proc.send_signal(sig)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    kept = len(list(out.glob("parts/part-*.csv")))
    assert 0 < kept < 60, "the sweep finished before the signal"
    assert proc.returncode == 130 and err == (
        f"masctl sweep: interrupted: {kept} of 60 chunks kept in {out}; resume with "
        f"masctl sweep {path} --out {out} --resume\n"
    )
    assert not (out / "parts" / "process-0.lock").exists()
    outcome = run_sweep(path, out, resume=True, progress=False)
    assert outcome.chunks_skipped == kept
    assert (out / "results.csv").read_text() == (whole / "results.csv").read_text()
