"""Atomic file writes: every file masctl writes goes through `atomic_open` (a reader sees the
old file or the whole new one, never a part). Text is always UTF-8, whatever the locale, so any
Unicode name round-trips."""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

#: The encoding of every text file masctl writes and reads.
ENCODING = "utf-8"


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, binary: bool = False) -> Iterator[IO[Any]]:
    """A file (UTF-8 text, or bytes with ``binary``) that replaces ``path`` when the block ends
    without an exception (readers see the old file or the whole new one); on an exception
    ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        f: IO[Any] = open(tmp, "wb") if binary else open(tmp, "w", newline="", encoding=ENCODING)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path: str | os.PathLike, text: str | bytes) -> None:
    """Write ``text`` (or bytes) to ``path`` so that readers see the old file or the whole new
    one."""
    with atomic_open(path, binary=isinstance(text, bytes)) as f:
        f.write(text)
