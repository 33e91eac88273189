"""Resource limits, checked before any work: the steps of a run, the memory of a compiled call
and of the host arrays around it, and the disk a sweep's results need.

Every check raises `LimitError` (a `ConfigError`: exit status 2 from the command line) with the
size, the limit and the flag that changes it. The step and memory limits are process-wide
settings: the command line sets them from ``--max-steps`` and ``--memory-limit``; Python code
calls `set_limits`. The default memory limit is what the machine has available
(``MemAvailable`` of /proc/meminfo plus this process's resident memory, which a later call of
the same shape reuses).

The estimates are upper bounds of the arrays a call holds at once: XLA's own memory analysis
of the paper scenario's calls stays below them (tests/test_limits.py, ``-m slow``). None of them
allocates anything.
"""

from __future__ import annotations

import functools
import math
import os
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from masctl.base.config import ConfigError


class LimitError(ConfigError):
    """A run, batch or sweep larger than the limits allow (the message says which flag)."""


#: Steps per run above which a run is refused unless ``--max-steps`` allows it (333 times the
#: paper's 30 000).
DEFAULT_MAX_STEPS = 10**7
#: The compiled loop counts steps and update instants in int32: no run may go past this.
STEP_INDEX_LIMIT = 2**31 - 1
#: In float32 the step instant ``t = s·dt`` is computed from ``float32(s)``, exact up to 2**24.
FLOAT32_STEP_LIMIT = 2**24
#: Runs in one sweep, and values on one grid axis (refused when the sweep file is read).
MAX_RUNS = 10**9
MAX_AXIS_VALUES = 10**6

#: Copies of the carry and the parameters one step keeps alive (RK4 stages, signals).
_WORKING_COPIES = 4
#: Metric values per agent a batch keeps on the host (`masctl.model.metrics.finalize`'s, rounded
#: up).
_METRIC_VALUES = 16

_settings: dict[str, int | None] = {"max_steps": None, "memory_limit": None}


def set_limits(max_steps: int | None = None, memory_limit: int | None = None) -> dict:
    """Set the process-wide limits (None: the defaults); returns the previous settings."""
    previous = dict(_settings)
    _settings.update(max_steps=max_steps, memory_limit=memory_limit)
    return previous


_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def parse_size(text: str) -> int:
    """Bytes from ``"64G"``, ``"512MiB"``, ``"1.5T"`` or ``"2000000000"`` (powers of 1024)."""
    match = re.fullmatch(r"\s*([0-9.]+(?:[eE][0-9]+)?)\s*([KMGT]?)(?:i?B)?\s*", str(text))
    value = float(match[1]) if match else math.nan
    if not match or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{text!r}: allowed: a size such as 64G, 512M or a number of bytes")
    return int(value * _UNITS[match[2].upper()])


def format_size(n: float) -> str:
    """``1.2 GiB`` style."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def _meminfo(key: str, path: str = "/proc/meminfo") -> int | None:
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def available_memory() -> int | None:
    """Memory this process may still use: available memory plus its own resident set."""
    free = _meminfo("MemAvailable")
    if free is None:
        try:
            free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return None
    return free + (_meminfo("VmRSS", "/proc/self/status") or 0)


def device_memory(devices: Any) -> int | None:
    """Bytes each of ``devices`` can still allocate for a call: the least ``bytes_limit`` less
    ``bytes_in_use`` of their allocators (`jax.Device.memory_stats`). None on a CPU, whose calls
    live in host memory (`available_memory`), or where a device reports no limit."""
    free = []
    for device in devices:
        if device.platform == "cpu":
            return None
        try:
            stats = device.memory_stats() or {}
        except Exception:  # a backend without allocator statistics
            return None
        if "bytes_limit" not in stats:
            return None
        free.append(int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0)))
    return min(free) if free else None


def memory_limit() -> tuple[int | None, str]:
    """The memory limit in bytes (None: unknown, no check) and where it comes from."""
    if _settings["memory_limit"] is not None:
        return _settings["memory_limit"], "--memory-limit"
    return available_memory(), "the memory available on this machine"


def _count(n: int) -> str:
    return f"{n:,}" if n < 10**15 else f"{float(n):.3g}"


def check_steps(scenario: Any, x64: bool) -> int:
    """Refuse a run with more steps than the limits; returns the steps the loop computes
    (whole noise blocks)."""
    K = scenario.noise_block
    computed = -(-scenario.n_steps // K) * K
    blocks = (
        f", {_count(computed)} in whole noise blocks of {K:,}"
        if computed != scenario.n_steps
        else ""
    )
    what = (
        f"{_count(scenario.n_steps)} steps per run (horizon {scenario.horizon:g} s / dt "
        f"{scenario.dt:g} s{blocks})"
    )
    if computed + K + 1 > STEP_INDEX_LIMIT:
        raise LimitError(
            f"{what}: more than {STEP_INDEX_LIMIT - K - 1:,}, the most the simulator can count "
            f"(int32 step indices); shorten the horizon or raise dt"
        )
    limit = _settings["max_steps"] or DEFAULT_MAX_STEPS
    if computed > limit:
        fewer = (
            "lower noise_block"
            if computed > 2 * scenario.n_steps
            else "shorten the horizon, raise dt"
        )
        raise LimitError(
            f"{what}: more than the limit of {limit:,} steps; {fewer}, or pass --max-steps N "
            f"to allow longer runs"
        )
    if not x64 and scenario.n_steps > FLOAT32_STEP_LIMIT:
        raise LimitError(
            f"{what}: in float32 the step instants t = s·dt are exact only up to "
            f"{FLOAT32_STEP_LIMIT:,} steps; use --x64 (float64) or fewer steps"
        )
    return computed


@functools.lru_cache(maxsize=64)
def run_values(scenario: Any) -> dict[str, int]:
    """Values one run holds in the scan carry (``carry``: the continuous state, the trigger's
    state with every registered mechanism's and the metric accumulators) and in the loop's
    parameters (``params``: the ``(B, M)`` leaves and their batch-last copy), from
    `jax.eval_shape` of the real initial carry (`masctl.engine.simulation.initial_carry`; nothing is
    computed)."""
    import jax
    import jax.numpy as jnp

    from masctl.engine.simulation import initial_carry
    from masctl.params import parameter_names

    leaves = {
        name: jax.ShapeDtypeStruct((1, scenario.n_agents), jnp.float32)
        for name in parameter_names(scenario.n_states)
    }
    p, carry = jax.eval_shape(lambda values: initial_carry(scenario, values), leaves)

    def size(tree: Any) -> int:
        return sum(math.prod(leaf.shape) for leaf in jax.tree_util.tree_leaves(tree))

    return {"carry": size(carry), "params": size(leaves) + size(p)}


def call_bytes(
    scenario: Any, runs: int, dtype_bytes: int, record: tuple[str, ...] = ()
) -> dict[str, int]:
    """What one compiled call of ``runs`` runs holds at once, by item (bytes); recorded signals
    are held for every step inside the call (decimation by ``every`` happens after it)."""
    M, n = scenario.n_agents, scenario.n_states
    K = scenario.noise_block
    steps = -(-scenario.n_steps // K) * K
    from masctl.model.structure import shape_of

    per_run = run_values(shape_of(scenario))  # the same for every structure of one shape
    draw = dtype_bytes + (4 if scenario.noise_amplitude else 0)  # normals and their hash bits
    from masctl.engine.simulation import signal_values  # JAX: imported when a run is planned

    values = sum(signal_values(name, M, n) for name in record)
    return {
        "state": runs * _WORKING_COPIES * (per_run["carry"] + per_run["params"]) * dtype_bytes,
        f"noise block ({K:,} steps)": runs * K * n * M * draw,
        "clock tables": K * 3 * (5 + n + M * (6 + _weighted_parents(scenario))) * dtype_bytes,
        f"recorded signals ({steps:,} steps)": 2 * runs * steps * values * dtype_bytes,
    }


def _weighted_parents(scenario: Any) -> int:
    """Rows of the clock's per-parent weight table (`masctl.model.clock.parent_agents`, 0 when the
    tree is read by a gather): it holds M values per parent, not M² per agent."""
    from masctl.model.clock import MAX_WEIGHTED_PARENTS, parent_agents

    count = len(parent_agents(scenario))
    return count if count <= MAX_WEIGHTED_PARENTS else 0


def host_bytes(
    scenario: Any, batch: int, dtype_bytes: int, record: tuple[str, ...] = (), every: int = 1
) -> dict[str, int]:
    """Host arrays of a batch of ``batch`` runs: parameter leaves, metrics, trajectories."""
    M, n = scenario.n_agents, scenario.n_states
    kept = -(-scenario.n_steps // every)
    from masctl.engine.simulation import signal_values  # JAX: imported when a run is planned

    values = sum(signal_values(name, M, n) for name in record)
    params = run_values(scenario)["params"]
    return {
        "parameters and metrics": batch * (params + M * _METRIC_VALUES) * 8,
        f"trajectories on the host ({kept:,} steps)": 2 * batch * kept * values * dtype_bytes
        + (kept * 8 if record else 0),
    }


def check_memory(
    items: Mapping[str, int], what: str, hint: str, limit: tuple[int | None, str] | None = None
) -> None:
    """Refuse when ``items`` (bytes by item) exceed ``limit`` (bytes and where it comes from;
    default: `memory_limit`)."""
    size, source = memory_limit() if limit is None else limit
    total = sum(items.values())
    if size is None or total <= size:
        return
    largest = max(items, key=lambda k: items[k])
    raise LimitError(
        f"{what} needs about {format_size(total)} of memory (largest: {largest}, "
        f"{format_size(items[largest])}), more than the limit of {format_size(size)} "
        f"({source}); {hint}, or pass --memory-limit SIZE if the machine has more"
    )


def check_run(
    scenario: Any,
    batch: int,
    call: int,
    x64: bool,
    record: tuple[str, ...] = (),
    every: int = 1,
    what: str = "this batch",
    devices: int = 1,
    device_memory: int | None = None,
) -> None:
    """Steps and memory of a batch of ``batch`` runs computed in calls of ``call`` runs over
    ``devices`` devices. On a CPU (``device_memory`` None) a call lives in host memory; on an
    accelerator each device holds its share of a call, checked against ``device_memory`` (or
    ``--memory-limit``)."""
    check_steps(scenario, x64)
    b = 8 if x64 else 4
    on_device = call_bytes(scenario, call, b, record)
    host = host_bytes(scenario, batch, b, record, every)
    hint = "shorten the horizon or record fewer signals" if record else "use fewer runs per call"
    if scenario.noise_block > 10_000:
        hint = f"lower noise_block ({scenario.noise_block:,})"
    if device_memory is None:
        check_memory({**on_device, **host}, what, hint)
        return
    check_memory(host, what, hint)
    share = {k: -(-v // devices) for k, v in on_device.items()}
    given = _settings["memory_limit"]
    limit = (
        (given, "--memory-limit") if given is not None else (device_memory, "one device's memory")
    )
    check_memory(share, f"{what} (on each device)", hint, limit)


def check_representable(name: str, values: Any, x64: bool) -> None:
    """Refuse a finite value that float32 turns into inf or 0 (no check in float64)."""
    if x64:
        return
    import numpy as np  # here, not at the top: the CLI's parser imports this module

    arr = np.asarray(values, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        cast = arr.astype(np.float32)
    bad = (np.isfinite(arr) & ~np.isfinite(cast)) | ((arr != 0) & (cast == 0))
    if bad.any():
        value = float(arr.flat[int(np.flatnonzero(bad.ravel())[0])])
        info = np.finfo(np.float32)
        raise LimitError(
            f"parameter {name!r} = {value:g} is not representable in float32 (magnitudes "
            f"{float(info.smallest_subnormal):g} .. {float(info.max):g}); use --x64 (float64) "
            f"or another value"
        )


def free_disk(path: str | Path) -> int | None:
    """Free bytes on the filesystem of ``path`` (its nearest existing parent)."""
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


#: The smallest space a file takes on disk (a block of the usual file systems), in bytes.
FILE_BLOCK = 4096

#: An upper bound of the end line of a run folder's part file (`masctl.files.store.parts`), in
#: bytes.
PART_END_LINE = 160


def on_disk(size: int) -> int:
    """The space a file of ``size`` bytes takes: whole blocks of `FILE_BLOCK`, at least one."""
    return max(1, -(-size // FILE_BLOCK)) * FILE_BLOCK


def check_disk(needed: int, path: str | Path, what: str) -> None:
    """Refuse when ``needed`` bytes exceed the free space at ``path``."""
    free = free_disk(path)
    if free is not None and needed > free:
        raise LimitError(
            f"{what} need about {format_size(needed)} on disk, more than the "
            f"{format_size(free)} free for {path}; choose another --out or a smaller design"
        )
