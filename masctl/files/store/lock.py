"""The lock of one process's share of a run folder (``parts/process-I.lock`` of a sweep,
``parts/claim.lock`` while a folder is claimed): created with ``O_EXCL``, holding the pid, the
host and the start time of the process that works on it.

A second process on the same share is refused with a message naming the lock file, the
holder's pid and host, and how to take it over once that process is gone. The lock of a process
that died on this host (a kill, a crash) is taken over, and so is one whose pid now belongs to
another process (its recorded start time differs, e.g. after a container restart) and one whose
content is malformed; a lock from another host is refused, since its process cannot be checked
from here.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from masctl.base.config import ConfigError
from masctl.base.jsonutil import timestamp


@contextlib.contextmanager
def held(
    path: Path, root: Path, error: type[Exception] = ConfigError, wait: float = 0.0
) -> Iterator[None]:
    """Hold the lock file ``path`` (of the folder ``root``) for the block; ``error`` is the
    exception raised for a refusal; a live holder is waited for up to ``wait`` seconds."""
    created = []  # the folders this lock creates, deepest first: removed again if left empty
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        created.append(folder)
        folder = folder.parent
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(
            f"{root}: cannot write there ({err.strerror}: {err.filename or path.parent}); "
            f"choose another --out, or make it writable"
        ) from None
    try:
        _acquire(path, root, error, time.monotonic() + wait)
        try:
            yield
        finally:
            if _read_lock(path) == _lock_owner():
                path.unlink(missing_ok=True)
    finally:
        for folder in created:  # a refusal leaves no empty folder behind
            try:
                folder.rmdir()
            except OSError:
                break


def _started(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot) with the boot id, or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None
    fields = stat.rpartition(")")[2].split()
    return f"{boot}:{fields[19]}" if len(fields) > 19 else None


def _lock_owner() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "started": _started(os.getpid())}


def _read_lock(path: Path) -> dict | None:
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(holder, dict):
        return None
    return {k: holder.get(k) for k in ("pid", "host", "started")}


def _alive(pid: int, started: str | None) -> bool:
    """Whether process ``pid`` of this host exists, is not a zombie, and (when the lock
    recorded it) is the process that started at ``started``."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except (OverflowError, ValueError):
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    if stat.rpartition(")")[2].split()[:1] == ["Z"]:
        return False
    return started is None or _started(pid) in (None, started)


def _acquire(path: Path, root: Path, error: type[Exception], until: float) -> None:
    """Create ``path`` exclusively with this process's pid and host; take over the lock of a
    dead process on this host (or a malformed one); refuse a live (or unverifiable) holder."""
    tries = 0
    while tries < 50:
        tries += 1
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _read_lock(path)
            if holder is None:  # being written by its creator, or left empty by a crash
                try:
                    age = time.time() - path.stat().st_mtime
                except FileNotFoundError:
                    continue
                if age < 10:
                    time.sleep(0.1)
                    continue
            else:
                pid, host = holder["pid"], holder["host"]
                here = host == socket.gethostname()
                malformed = not isinstance(pid, int) or isinstance(pid, bool) or pid < 1
                if not malformed and (not here or _alive(pid, holder["started"])):
                    if time.monotonic() < until:  # a short hold (a claim): wait for it
                        tries = 0
                        time.sleep(0.05)
                        continue
                    where = "this host" if here else f"host {host}"
                    raise error(
                        f"{root}: another masctl process (pid {pid} on {where}) is working on "
                        f"this folder: its lock file is {path}; wait for it to finish or stop "
                        f"it; if that process is gone (e.g. after a restart), delete {path} "
                        f"and run again"
                    ) from None
            path.unlink(missing_ok=True)  # a stale or malformed lock: its process is gone
            continue
        except OSError as err:
            raise error(
                f"{root}: cannot create the lock file {path} ({err.strerror}); choose another "
                f"--out, or make it writable"
            ) from None
        with os.fdopen(fd, "w") as f:
            json.dump({**_lock_owner(), "since": timestamp()}, f)
        return
    raise error(f"{root}: could not take the lock {path}; try again")
