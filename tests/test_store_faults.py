"""Fault injection on the one run-folder store (masctl.files.store) under sweep, search and tune:
damaged, foreign and planted parts, lost or damaged records and session logs, a resume in
another environment, a foreign output folder, two processes claiming a folder together, lock
files, file-system errors and disk full. Where a case applies to more than one kind, one test
is parametrised over them. Every case is refused naming the file and the reason, or rebuilt
from sound parts to the same bytes; none exits 0 over missing rows.

The folders are computed once per module (tiny runs: 20 Euler steps for sweep and search, a
0.1 s tune of 4 steps) and copied for each test; the damage is done on the host."""

from __future__ import annotations

import errno
import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_sweep import TINY as SWEEP_TINY
from test_tune import SMOOTHED, _toml

import masctl
import masctl.base.atomic
import masctl.experiments.tune.checkpoint
import masctl.files.store
from masctl.cli import main
from masctl.experiments import tune
from masctl.experiments.search import SearchError, run_search
from masctl.experiments.sweep import SweepError, run_sweep
from masctl.files.store import WorkError
from masctl.files.store.parts import part_text
from masctl.params import ParameterError

KINDS = ("sweep", "search", "tune")
TABLE_KINDS = ("sweep", "search")

#: 3 generations of 8 points x 2 seeds = 16 runs of 20 Euler steps (the sweep's compiled shape).
SEARCH_TINY = """\
[scenario]
horizon = 0.02
integrator = "euler"

[search]
budget = 48
batch = 16
seed = 7
agent = 1

[search.axes]
c1 = { low = 5.0, high = 40.0, log = true }
H = { low = 0.0, high = 1.5 }

[run]
seeds = 2
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("files")
    out = {"sweep": root / "tiny.toml", "search": root / "tiny.search.toml"}
    out["sweep"].write_text(SWEEP_TINY)
    out["search"].write_text(SEARCH_TINY)
    out["tune"] = root / "tiny.tune.toml"
    out["tune"].write_text(_toml(SMOOTHED))
    return out


def _run(kind: str, files, out: Path, **kw):
    if kind == "sweep":
        kw.setdefault("chunk_size", 4)
        return run_sweep(files["sweep"], out, progress=False, **kw)
    if kind == "search":
        return run_search(files["search"], out, progress=False, plot=False, **kw)
    return tune.tune(tune.load_spec(files["tune"]), out, progress=False, **kw)


@pytest.fixture(scope="module")
def finished(files, tmp_path_factory) -> dict[str, Path]:
    """A finished sweep and search, and a tune killed after 2 of 4 steps."""
    root = tmp_path_factory.mktemp("finished")
    out = {kind: root / kind for kind in KINDS}
    _run("sweep", files, out["sweep"])
    _run("search", files, out["search"])
    assert _run("tune", files, out["tune"], max_steps=2) is None
    return out


@pytest.fixture
def copy(finished, tmp_path):
    """A fresh copy of a kind's module folder."""

    def make(kind: str) -> Path:
        dst = tmp_path / kind
        shutil.copytree(finished[kind], dst)
        return dst

    return make


def _part(kind: str, out: Path, index: int = 1) -> Path:
    if kind == "tune":
        return out / "checkpoint.npz"
    return out / "parts" / f"{'part' if kind == 'sweep' else 'gen'}-{index:06d}.csv"


def _tables(out: Path) -> dict[str, bytes]:
    return {n: (out / n).read_bytes() for n in ("results.csv", "search.csv") if (out / n).exists()}


def _error(kind: str):
    return {"sweep": SweepError, "search": SearchError, "tune": tune.TuneError}[kind]


def _truncate(path: Path) -> None:
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])


def _edit(path: Path) -> None:
    raw = bytearray(path.read_bytes())
    if path.suffix == ".csv":  # a metric cell of the first row, by hand
        lines = raw.decode().split("\n")
        cells = lines[1].split(",")
        cells[-3] = "0.5"
        lines[1] = ",".join(cells)
        path.write_text("\n".join(lines))
    else:  # a byte inside the archive's first member
        raw[80] ^= 0xFF
        path.write_bytes(bytes(raw))


DAMAGES = {"truncated": _truncate, "empty": lambda p: p.write_bytes(b""), "edited": _edit}


# --- parts ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("damage", list(DAMAGES))
@pytest.mark.parametrize("kind", KINDS)
def test_a_damaged_part_is_refused_by_name_and_the_table_kept(kind, damage, copy, files):
    """Case 1 (search), the sweep's own case, and tune's empty checkpoint: a truncated, empty or
    edited part is refused on --resume, naming the file, and no table is replaced."""
    out = copy(kind)
    tables = _tables(out)
    part = _part(kind, out)
    DAMAGES[damage](part)
    with pytest.raises(_error(kind)) as info:
        _run(kind, files, out, resume=True)
    assert str(part) in str(info.value) and "damaged" in str(info.value)
    assert _tables(out) == tables


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_a_damaged_part_with_the_table_deleted_is_rebuilt_once_removed(kind, copy, files):
    """Case 1: a truncated part with results.csv deleted is refused (never "done" over
    missing rows); once the part is deleted, --resume recomputes exactly it and the tables
    come back byte for byte (search.csv too)."""
    out = copy(kind)
    tables = _tables(out)
    part = _part(kind, out)
    _truncate(part)
    for name in tables:
        (out / name).unlink()
    with pytest.raises(_error(kind), match="damaged"):
        _run(kind, files, out, resume=True)
    assert not (out / "results.csv").exists()
    part.unlink()
    _run(kind, files, out, resume=True)
    assert _tables(out) == tables


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_a_part_of_another_run_or_chunk_is_refused(kind, copy, files):
    """Cases 1 and 3: a sound part of another run with the same columns (its end line carries
    another store identity) and a part copied over another (duplicate run ids) are refused."""
    out = copy(kind)
    part, other = _part(kind, out, 1), _part(kind, out, 0)
    head, *rows = [line.split(",") for line in part.read_text().splitlines()[:-1]]
    part.write_text(part_text(1, head, rows, "f" * 64))  # planted from another run
    with pytest.raises(_error(kind), match="belongs to another run"):
        _run(kind, files, out, resume=True)
    part.write_bytes(other.read_bytes())  # copied over
    with pytest.raises(_error(kind), match="it holds chunk 0, not 1"):
        _run(kind, files, out, resume=True)


# --- the folder's record, sessions, identity ------------------------------------------------------


@pytest.mark.parametrize("damage", ["lost", "empty", "garbage"])
@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_a_lost_or_damaged_record_is_refused(kind, damage, copy, files):
    """Cases 1 and 6: with parts/<kind>.json lost (and results.csv absent) another file never
    continues the old parts; an empty or garbled record is refused naming it."""
    out = copy(kind)
    record = out / "parts" / f"{kind}.json"
    (out / "results.csv").unlink()
    if damage == "lost":
        record.unlink()
    else:
        record.write_text("" if damage == "empty" else '{"format": 2, "budget"')
    sweep_toml = (out / "sweep.toml").read_text()
    with pytest.raises(_error(kind)) as info:
        _run(kind, files, out, resume=True)
    assert str(record) in str(info.value)
    assert (out / "sweep.toml").read_text() == sweep_toml


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_a_damaged_session_log_is_started_again(kind, copy, files):
    """Case 6 and case 10 (a deleted search.csv): an emptied session log does not stop a
    resume, which rebuilds the deleted tables from the sound parts."""
    out = copy(kind)
    tables = _tables(out)
    log = out / "parts" / ("process-0.json" if kind == "sweep" else "sessions.json")
    log.write_text("")
    for name in tables:
        (out / name).unlink()
    _run(kind, files, out, resume=True)
    assert _tables(out) == tables
    assert isinstance(json.loads(log.read_text()), list)


@pytest.mark.parametrize("kind", KINDS)
def test_a_resume_in_another_environment_is_refused(kind, copy, files, monkeypatch):
    """Case 4: other XLA flags (or versions) change the compiled code's rounding: a resume is
    refused, naming the entry and how to match it."""
    out = copy(kind)
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=true")
    with pytest.raises(_error(kind), match="environment.xla_flags: .*XLA_FLAGS"):
        _run(kind, files, out, resume=True)


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_the_identity_is_the_resolved_run_not_the_file_bytes(kind, copy, files, tmp_path):
    """A file that differs only in comments and key order resumes; another horizon is refused
    naming it."""
    out = copy(kind)
    text = files[kind].read_text()
    same = tmp_path / f"same.{kind}.toml"
    same.write_text(
        "# a comment\n"
        + text.replace(
            'horizon = 0.02\nintegrator = "euler"', 'integrator = "euler"   # note\nhorizon = 0.02'
        )
    )
    other = tmp_path / f"other.{kind}.toml"
    other.write_text(text.replace("horizon = 0.02", "horizon = 0.03"))
    runner = run_sweep if kind == "sweep" else run_search
    kw = {"chunk_size": 4} if kind == "sweep" else {"plot": False}
    tables = _tables(out)
    runner(same, out, resume=True, progress=False, **kw)
    assert _tables(out) == tables
    with pytest.raises(_error(kind), match=r"scenario\.horizon: 0.02 then, 0.03 now"):
        runner(other, out, resume=True, progress=False, **kw)


@pytest.mark.parametrize("kind", KINDS)
def test_a_foreign_folder_is_never_overwritten(kind, files, tmp_path, capsys):
    """Case 2: a folder holding someone's manifest.json, search.csv and sweep.toml is refused
    (exit 2) and left exactly as it was; with --force sweep and search write into it."""
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("manifest.json", "search.csv", "sweep.toml"):
        (out / name).write_text("mine")
    code = main([kind, str(files[kind]), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "not empty" in err and "--force" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "search.csv", "sweep.toml"]
    assert all((out / n).read_text() == "mine" for n in ("manifest.json", "search.csv"))
    if kind == "sweep":
        run_sweep(files[kind], out, force=True, max_chunks=0, progress=False)
    elif kind == "search":
        run_search(files[kind], out, force=True, max_generations=0, progress=False)
    if kind != "tune":
        assert (out / "parts" / f"{kind}.json").exists()


# --- claims and locks -----------------------------------------------------------------------------


def _sleeper():
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])


def test_two_processes_claiming_together_do_not_race(files, tmp_path):
    """Case 8: a folder whose parts/ holds only another process's lock is not foreign, and a
    claim held by a live process is waited for, not refused."""
    out = tmp_path / "two"
    (out / "parts").mkdir(parents=True)
    (out / "parts" / "process-1.lock").write_text("{}")  # the other process got there first
    claim = out / "parts" / "claim.lock"
    holder = _sleeper()
    try:
        claim.write_text(json.dumps({"pid": holder.pid, "host": socket.gethostname()}))
        threading.Timer(0.3, claim.unlink).start()
        t0 = time.monotonic()
        run_sweep(files["sweep"], out, process_id=0, num_processes=2, max_chunks=0, progress=False)
        assert time.monotonic() - t0 >= 0.3
    finally:
        holder.kill()
        holder.wait()
    assert (out / "parts" / "sweep.json").exists()


@pytest.mark.parametrize("content", ["abc", "reused"])
def test_a_malformed_or_reused_lock_is_taken_over(content, copy, files):
    """Case 10: a lock with a malformed pid, and one whose pid now belongs to an unrelated live
    process (another start time, e.g. after a container restart), are taken over."""
    out = copy("sweep")
    lock = out / "parts" / "process-0.lock"
    holder = _sleeper()
    try:
        pid = "abc" if content == "abc" else holder.pid
        lock.write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "started": "x:1"}))
        _run("sweep", files, out, resume=True)
    finally:
        holder.kill()
        holder.wait()
    assert not lock.exists()


# --- file-system errors ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_file_system_errors_are_one_line(kind, files, tmp_path, capsys, monkeypatch):
    """Case 9: --out naming a file, a dangling link or an unwritable place: exit 2, one line
    naming the path, no traceback, nothing written."""
    target = tmp_path / "a-file"
    target.write_text("x")
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere" / "deeper")
    for out in (target, link):
        code = main([kind, str(files[kind]), "--out", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
        assert str(out) in err
    assert target.read_text() == "x"
    real = os.open

    def read_only(path, *args, **kw):
        if str(path).startswith(str(tmp_path / "ro")):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real(path, *args, **kw)

    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(masctl.files.store.lock.os, "open", read_only)
    code = main([kind, str(files[kind]), "--out", str(tmp_path / "ro"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Read-only file system" in err and "Traceback" not in err, err
    assert err.count("\n") == 1


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_disk_full_keeps_the_work_and_says_how_to_resume(kind, copy, files, monkeypatch):
    """Case 9: the disk fills while part 1 is written: the work so far is kept, the message
    says how to resume (exit 1 from the command), and --resume ends with the same tables."""
    out = copy(kind)
    tables = _tables(out)
    _part(kind, out, 1).unlink()
    _part(kind, out, 2).unlink()
    (out / "results.csv").unlink()
    real = os.replace

    def full(src, dst):
        if Path(dst).name == _part(kind, out, 2).name:
            raise OSError(errno.ENOSPC, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(masctl.base.atomic.os, "replace", full)
    with pytest.raises(WorkError, match="No space left on device.*kept.*resume with masctl"):
        _run(kind, files, out, resume=True)
    monkeypatch.setattr(masctl.base.atomic.os, "replace", real)
    assert _part(kind, out, 1).exists() and not _part(kind, out, 2).exists()
    _run(kind, files, out, resume=True)
    assert _tables(out) == tables


def test_a_results_csv_that_is_a_folder(copy, capsys):
    """Case 9: results.csv being a folder: the merge says so (exit 2) and removes nothing."""
    out = copy("sweep")
    (out / "results.csv").unlink()
    (out / "results.csv").mkdir()
    code = main(["sweep", "--merge", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "results.csv: is a folder" in err and "Traceback" not in err


def test_an_os_error_anywhere_is_one_line(monkeypatch, capsys):
    """Case 9: an OSError that no store turned into a message still ends in one line naming
    the path (exit 2; exit 1 for disk full)."""
    import masctl.cli.sweep as sweep_command

    def fail(err):
        def main(args):
            raise err

        return main

    for err, status in (
        (OSError(errno.EACCES, "Permission denied", "/x/y"), 2),
        (OSError(errno.ENOSPC, "No space left on device", "/x/z"), 1),
    ):
        monkeypatch.setattr(sweep_command, "main", fail(err))
        code = main(["sweep", "--merge", "/x"])
        out = capsys.readouterr().err
        assert code == status and out.count("\n") == 1 and err.filename in out


# --- pareto ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("cell", ["abc", ""])
def test_pareto_refuses_a_damaged_table(cell, copy, capsys):
    """Case 7: a metric cell edited to text or emptied, and an edited swept cell: exit 2 naming
    the file (the table no longer matches the sha256 its merge recorded)."""
    out = copy("sweep")
    lines = (out / "results.csv").read_text().split("\n")
    head = lines[0].split(",")
    cells = lines[1].split(",")
    cells[head.index("mae_1")] = cell
    (out / "results.csv").write_text("\n".join([lines[0], ",".join(cells), *lines[2:]]))
    code = main(["pareto", str(out), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2 and "results.csv: changed since it was merged" in err
    (out / "manifest.json").unlink()  # checked against the verified parts instead
    code = main(["pareto", str(out), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2 and "changed since it was merged" in err and "verified parts" in err
    shutil.rmtree(out / "parts")  # a table of unknown origin: its numbers are checked
    code = main(["pareto", str(out), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2 and "line 2, column mae_1" in err and "Traceback" not in err


def test_pareto_only_reads_dir_when_out_is_elsewhere(copy, tmp_path, monkeypatch, capsys):
    """Case 9: with --out elsewhere pareto writes nothing into DIR (here any write into it
    fails as on a read-only folder) and puts front.csv beside the figure."""
    out = copy("sweep")
    before = sorted(p.name for p in out.iterdir())
    real = os.replace

    def read_only(src, dst):
        if str(dst).startswith(str(out)):
            raise OSError(errno.EROFS, "Read-only file system", str(dst))
        return real(src, dst)

    monkeypatch.setattr(masctl.base.atomic.os, "replace", read_only)
    figure = tmp_path / "elsewhere" / "f.png"
    figure.parent.mkdir()
    assert main(["pareto", str(out), "--out", str(figure)]) == 0
    assert figure.exists() and (tmp_path / "elsewhere" / "f.csv").exists()
    assert sorted(p.name for p in out.iterdir()) == before
    capsys.readouterr()


def test_pareto_on_an_unfinished_search_points_at_search_resume(copy, capsys):
    """Case 10: not at sweep --merge, which cannot merge a search."""
    out = copy("search")
    (out / "results.csv").unlink()
    assert main(["pareto", str(out)]) == 2
    assert "masctl search" in capsys.readouterr().err


# --- search limits and interruptions ------------------------------------------------------------


def test_search_interrupted_says_what_was_kept(files, tmp_path, monkeypatch, capsys):
    """Case 10: Ctrl-C prints what was kept and how to resume (exit 130)."""
    import masctl.experiments.search.execute as execute

    real, calls = execute.evaluate, []

    def interrupt(*args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(execute, "evaluate", interrupt)
    code = main(["search", str(files["search"]), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 130 and "1 of 3 generations kept" in err and "--resume" in err


def test_search_limits_before_any_folder(files, tmp_path, capsys):
    """Case 10: a budget over the design limit, a box outside float32 (checked by --check)
    and a refused memory limit: exit 2, and no folder is claimed."""
    big = tmp_path / "big.search.toml"
    big.write_text(SEARCH_TINY.replace("budget = 48", "budget = 1000000000000"))
    assert main(["search", str(big), "--check"]) == 2
    assert "at most 1,000,000,000 runs" in capsys.readouterr().err
    wide = tmp_path / "wide.search.toml"
    wide.write_text(SEARCH_TINY.replace("high = 40.0", "high = 1e39"))
    assert main(["search", str(wide), "--check"]) == 2
    assert "float32" in capsys.readouterr().err
    out = tmp_path / "never"
    argv = ["search", str(files["search"]), "--out", str(out), "--memory-limit", "1K"]
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err and not out.exists()


def test_tune_front_truncated_is_refused(files, tmp_path, capsys):
    """Case 9: a truncated --front file is refused (exit 2) before any work."""
    front = tmp_path / "front"
    front.mkdir()
    (front / "front.csv").write_text("point,c1,triggers,mae,runs\n0,15,3\n")
    argv = ["tune", str(files["tune"]), "--out", str(tmp_path / "o"), "--front", str(front)]
    assert main(argv) == 2
    assert "truncated" in capsys.readouterr().err


# --- params= ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params, batched, seeds, fragment",
    [
        ({"varpi2": float("nan")}, None, 0, "'varpi2' = nan"),
        ({"H": float("nan")}, None, 0, "'H' = nan"),
        ({"g": float("nan")}, None, 0, "'g' = nan"),
        ({"cc1": 3.0}, None, 0, "Did you mean 'c1'"),
        ({"c1": [1.0, 2.0]}, None, 0, "shape (2,); allowed: a scalar or one value per agent"),
        (None, {"c1": np.zeros(0)}, 0, "an empty batch"),
        (None, {"c1": np.full(4, 15.0)}, np.arange(6), "6 values for a batch of 4 runs"),
        (None, {"c1": np.full((4, 3), 15.0)}, 0, "allowed: (batch,) or (batch, 4)"),
    ],
)
def test_simulate_batch_checks_params(params, batched, seeds, fragment):
    """Case 5: params= is checked as overrides= are, and every shape error names the argument
    and the expected shape, before anything is compiled."""
    from masctl import paper_scenario, simulate_batch

    scn = paper_scenario(horizon=0.02, integrator="euler")
    if params is not None:
        params = {**scn.default_params(), **params}
    with pytest.raises(ParameterError) as info:
        simulate_batch(scn, batched, params=params, seeds=seeds)
    assert fragment in str(info.value)


def test_run_names_missing_params():
    """Case 5: run() with a missing key names it (no raw KeyError)."""
    import jax

    from masctl import paper_scenario
    from masctl import run as run_one

    scn = paper_scenario(horizon=0.02, integrator="euler")
    params = {k: v for k, v in scn.default_params().items() if k != "mechanism"}
    with pytest.raises(ParameterError, match="params: missing mechanism"):
        run_one(scn, params, jax.random.key(0))


def test_a_failing_search_figure_keeps_the_tables(copy, files, monkeypatch, capsys):
    """Case 9: disk full at search.png: the tables and the manifest are written, the command
    says what failed and exits 1."""
    import masctl.experiments.search.report as report

    def full(*args):
        raise OSError(errno.ENOSPC, "No space left on device", "search.png")

    out = copy("search")
    tables = _tables(out)
    monkeypatch.setattr(report, "plot_search_dir", full)
    code = main(["search", str(files["search"]), "--out", str(out), "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "could not draw" in err and "No space left" in err
    assert _tables(out) == tables and (out / "manifest.json").exists()


def test_a_resume_with_other_plug_ins_is_refused(copy, files, monkeypatch):
    """The plug-ins loaded (by name and file sha256) are part of the identity: a resume with
    another set is refused naming them."""
    import masctl.plugins

    out = copy("sweep")
    loaded = [{"name": "dwell", "source": "/x/dwell.py", "sha256": "ab" * 32, "registers": "dwell"}]
    monkeypatch.setattr(masctl.plugins, "_LOADED", loaded)
    with pytest.raises(SweepError, match=r"environment.plugins: \[\] then, \[\{.*dwell"):
        _run("sweep", files, out, resume=True)


# --- readers check what they read -----------------------------------------------------------------


def _rows(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


#: Damage to a merged results.csv: truncated to some rows, a row duplicated, a cell edited.
TABLE_DAMAGES = {
    "truncated": lambda lines: lines[: len(lines) // 2],
    "duplicated": lambda lines: lines + lines[1:],
    "edited": lambda lines: [lines[0], lines[1].replace(",0.", ",1.", 1), *lines[2:]],
}


@pytest.mark.parametrize("manifest", ["kept", "deleted"])
@pytest.mark.parametrize("damage", list(TABLE_DAMAGES))
@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_load_results_and_pareto_refuse_a_changed_table(kind, damage, manifest, copy, capsys):
    """A truncated, duplicated or edited results.csv is refused by masctl.load_results and by
    pareto in one line, against the manifest's sha256 or, with the manifest deleted, against
    the table the verified parts merge to; the sound table reads as it was written."""
    pytest.importorskip("pandas")
    out = copy(kind)
    sound = masctl.load_results(out)
    if manifest == "deleted":
        (out / "manifest.json").unlink()
        assert masctl.load_results(out).equals(sound)
    table = out / "results.csv"
    table.write_text("".join(TABLE_DAMAGES[damage](_rows(table))))
    with pytest.raises(
        masctl.files.store.StoreError, match="results.csv: changed since it was merged"
    ):
        masctl.load_results(out)
    with pytest.raises(masctl.files.store.StoreError, match="changed since it was merged"):
        masctl.load_results(table)
    code = main(["pareto", str(out), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "changed since it was merged" in err


def test_without_a_manifest_a_damaged_part_cannot_vouch_for_the_table(copy, capsys):
    out = copy("sweep")
    (out / "manifest.json").unlink()
    _truncate(_part("sweep", out))
    code = main(["pareto", str(out), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot be verified" in err
    assert str(_part("sweep", out)) in err


def test_a_folder_written_before_the_code_fingerprint_reads_the_same(copy, capsys):
    """A folder whose identity keys on masctl's version (before the code fingerprint) is read
    by pareto and load_results to the same front and table, with and without its manifest."""
    pytest.importorskip("pandas")
    out = copy("sweep")
    assert main(["pareto", str(out), "--no-plot"]) == 0
    front = capsys.readouterr().out
    sound = masctl.load_results(out)
    record = out / "parts" / "sweep.json"
    meta = json.loads(record.read_text())
    environment = meta["identity"]["environment"]
    environment["masctl"] = "0.1.0"
    del environment["code"]
    record.write_text(json.dumps(meta))  # its digest, in every part, is the old one's
    for _ in range(2):
        assert main(["pareto", str(out), "--no-plot"]) == 0
        assert capsys.readouterr().out == front
        assert masctl.load_results(out).equals(sound)
        (out / "manifest.json").unlink(missing_ok=True)


def test_tune_resume_without_a_checkpoint_advises_what_is_accepted(copy, files):
    """--resume after checkpoint.npz was deleted advises --force, which is then accepted."""
    out = copy("tune")
    (out / "checkpoint.npz").unlink()
    spec = tune.load_spec(files["tune"])
    with pytest.raises(tune.TuneError, match="run without --resume with --force") as info:
        tune.checkpoint.prepare_directory(out, spec, resume=True, force=False)
    assert str(out) in str(info.value)
    assert tune.checkpoint.prepare_directory(out, spec, resume=False, force=True) is None


def _damage_folder(out: Path, data) -> None:
    """One to three random damages of a finished folder: results.csv truncated at a byte,
    a row duplicated or a byte changed; manifest.json deleted or garbled; a part truncated,
    edited or deleted."""
    from hypothesis import strategies as st

    table, manifest = out / "results.csv", out / "manifest.json"
    parts = sorted((out / "parts").glob("*-0*.csv"))
    for _ in range(data.draw(st.integers(1, 3))):
        what = data.draw(st.sampled_from(["cut", "dup", "byte", "manifest", "garble", "part"]))
        raw = table.read_bytes()
        if what == "cut":
            table.write_bytes(raw[: data.draw(st.integers(0, len(raw)))])
        elif what == "dup" and raw.count(b"\n") > 1:
            lines = raw.splitlines(keepends=True)
            row = data.draw(st.integers(1, len(lines) - 1))
            table.write_bytes(b"".join(lines[: row + 1] + lines[row:]))
        elif what == "byte" and raw:
            at = data.draw(st.integers(0, len(raw) - 1))
            new = data.draw(st.sampled_from(b"0123456789.,-en\n"))
            table.write_bytes(raw[:at] + bytes([new]) + raw[at + 1 :])
        elif what == "manifest":
            manifest.unlink(missing_ok=True)
        elif what == "garble":
            manifest.write_text('{"results_sha256": ')
        elif what == "part" and any(p.exists() for p in parts):
            part = data.draw(st.sampled_from([p for p in parts if p.exists()]))
            damage = data.draw(st.sampled_from(["truncated", "edited", "deleted"]))
            part.unlink() if damage == "deleted" else DAMAGES[damage](part)


@pytest.mark.parametrize("kind", TABLE_KINDS)
def test_a_damaged_folder_reads_as_it_was_or_is_refused_in_one_line(kind, finished, tmp_path):
    """Property: whatever is done to a finished folder's table, manifest and parts, the table
    masctl.load_results and pareto read is the one its run merged, or a refusal of one line;
    never a silently different table, never a traceback."""
    import tempfile

    from hypothesis import given, settings
    from hypothesis import strategies as st

    pd = pytest.importorskip("pandas")
    sound = masctl.load_results(finished[kind])

    @settings(max_examples=25, deadline=None)
    @given(data=st.data())
    def check(data):
        out = Path(tempfile.mkdtemp(dir=tmp_path)) / kind
        shutil.copytree(finished[kind], out)
        _damage_folder(out, data)
        try:
            frame = masctl.load_results(out)
        except masctl.files.store.StoreError as err:
            assert "\n" not in str(err) and "results.csv" in str(err)
        except (ValueError, FileNotFoundError, pd.errors.ParserError) as err:
            raise AssertionError(f"not a store refusal: {type(err).__name__}: {err}") from None
        else:
            pd.testing.assert_frame_equal(frame, sound)

    check()


@pytest.mark.parametrize("stand_in", ["device", "folder"])
def test_a_results_csv_that_is_not_a_file_is_refused_at_once(stand_in, copy, capsys):
    """A device (a link to /dev/zero) or a folder in results.csv's place is refused in one
    line by load_results, not read without end."""
    pytest.importorskip("pandas")
    out = copy("sweep")
    (out / "results.csv").unlink()
    if stand_in == "device":
        (out / "results.csv").symlink_to("/dev/zero")
    else:
        (out / "results.csv").mkdir()
    with pytest.raises(masctl.files.store.StoreError, match="results.csv: not a regular file"):
        masctl.load_results(out)


def test_a_run_folder_without_its_records_is_read_with_a_note(copy, capsys):
    """With both manifest.json and parts/ deleted nothing is left to verify the table against:
    pareto says so beside the front, load_results warns."""
    pytest.importorskip("pandas")
    out = copy("sweep")
    (out / "manifest.json").unlink()
    shutil.rmtree(out / "parts")
    assert main(["pareto", str(out), "--no-plot"]) == 0
    out_text = capsys.readouterr().out
    assert (
        "results.csv is not verified: its folder holds neither manifest.json nor a run" in out_text
    )
    with pytest.warns(UserWarning, match="not verified"):
        masctl.load_results(out)
