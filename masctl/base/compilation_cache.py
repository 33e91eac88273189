"""A persistent XLA compilation cache, so that a shape compiled once is read back from disk by
every later process (the ``masctl`` command line turns it on; library users may call
`enable_compilation_cache` themselves).

A compiled program of the paper scenario takes seconds to build and is the same program every
time, so a warm cache saves most of a short command's wall time (docs/performance.md). JAX
keys each entry on the program, the XLA flags, the devices and the JAX version, and the
executable read back is the one that was written, so results are bit-identical with or
without the cache.

Where: ``MASCTL_CACHE_DIR`` if set (``off``: masctl does not turn the cache on; a
``JAX_COMPILATION_CACHE_DIR`` of your own still applies, as JAX reads it itself), else
``JAX_COMPILATION_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/masctl/xla`` (``~/.cache/...``).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path

#: Values of ``MASCTL_CACHE_DIR`` that turn the cache off.
OFF = ("off", "0", "no", "false", "none")


def cache_dir(environ: Mapping[str, str] | None = None) -> Path | None:
    """The directory the cache would use for this environment, or None where it is off."""
    env = os.environ if environ is None else environ
    chosen = env.get("MASCTL_CACHE_DIR")
    if chosen is not None:
        return None if chosen.strip().lower() in OFF + ("",) else Path(chosen).expanduser()
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return Path(env["JAX_COMPILATION_CACHE_DIR"]).expanduser()
    base = env.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base) / "masctl" / "xla"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache at ``path`` (default: `cache_dir`).

    Call it before the first compile of the process (later calls do not move a cache JAX has
    already opened). Returns the directory, or None where the cache is off or the directory
    cannot be created (then a note goes to stderr and everything still works, uncached).
    """
    import jax

    directory = Path(path).expanduser() if path is not None else cache_dir()
    if directory is None:
        return None
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f"masctl: compilation cache off: cannot create {directory}: {err}", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", str(directory))
    return directory
