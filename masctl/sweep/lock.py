"""The lock of one process's share of a sweep folder: ``parts/process-I.lock``, created with
``O_EXCL`` and holding the pid and the host of the process that works on it.

A second process on the same share is refused with the holder's pid; the lock of a process that
died on this host (a kill, a crash) is taken over; a lock from another host is refused, since
its process cannot be checked from here (the message says which file to delete once it is gone).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from masctl.jsonutil import timestamp
from masctl.sweep.spec import SweepError


@contextlib.contextmanager
def held(path: Path, root: Path) -> Iterator[None]:
    """Hold the lock file ``path`` (of the folder ``root``) for the block."""
    path.parent.mkdir(parents=True, exist_ok=True)
    _acquire(path, root)
    try:
        yield
    finally:
        if _read_lock(path) == _lock_owner():
            path.unlink(missing_ok=True)


def _lock_owner() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname()}


def _read_lock(path: Path) -> dict | None:
    try:
        holder = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(holder, dict):
        return None
    return {"pid": holder.get("pid"), "host": holder.get("host")}


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rpartition(")")[2].split()[:1] != ["Z"]


def _acquire(path: Path, root: Path) -> None:
    """Create ``path`` exclusively with this process's pid and host; take over the lock of a
    dead process on this host; refuse a live (or unverifiable) holder."""
    for _ in range(3):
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
                if not (here and isinstance(pid, int) and not _alive(pid)):
                    where = "this host" if here else f"host {host}"
                    gone = "" if here else f"; if that process is gone, delete {path}"
                    raise SweepError(
                        f"{root}: another masctl process (pid {pid} on {where}) is working on "
                        f"this folder ({path.name}); wait for it to finish or stop it{gone}"
                    ) from None
            path.unlink(missing_ok=True)  # a stale lock: its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            json.dump({**_lock_owner(), "since": timestamp()}, f)
        return
    raise SweepError(f"{root}: could not take the lock {path}; try again")
