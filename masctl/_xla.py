"""XLA flags for the CPU, set before JAX initialises its backend."""

from __future__ import annotations

import os
import sys

#: XLA CPU option: while loops whose cost analysis reads and writes fewer bytes than this are
#: compiled into one function. The paper case's step loop at 32 runs per device measures
#: 0.6-0.8 MB by it (bisected); from 96 runs per device on it stays a runtime loop even so
#: (a YNNPACK reduction fusion in the loop makes it ineligible; see `runner.RUNS_PER_DEVICE`).
SMALL_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold=1000000000"


def _backend_started() -> bool:
    """Whether JAX has created its backends (XLA reads XLA_FLAGS then, not at ``import jax``)."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without this module: be conservative
        return True
    started = getattr(xla_bridge, "backends_are_initialized", None)
    return True if started is None else bool(started())


def configure_xla() -> None:
    """One host device per core, 512-bit vectors, the classic fusion emitter, region-based copy
    insertion and small loops compiled as one function, unless the user opted out or JAX's
    backend already exists (``import jax`` before masctl is fine).

    XLA's own intra-op threading gives little on this loop; separate devices that each run a
    shard of the batch use every core. Set ``MASCTL_NO_XLA_FLAGS=1`` to keep your own flags.
    """
    if os.environ.get("MASCTL_NO_XLA_FLAGS") or _backend_started():
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        cores = int(os.environ.get("MASCTL_CPU_DEVICES", os.cpu_count() or 1))
        flags += f" --xla_force_host_platform_device_count={max(cores, 1)}"
    if "xla_cpu_prefer_vector_width" not in flags:
        flags += " --xla_cpu_prefer_vector_width=512"  # measured ~12% faster on AVX-512
    if "xla_cpu_use_fusion_emitters" not in flags:
        # The new fusion emitters call scalar llvm.sin/cos/exp inside the elementwise loops,
        # which keeps LLVM from vectorising most of the step's kernels (seen in the IR dump);
        # the classic emitter vectorises them: measured 22% less CPU time per run-step.
        flags += " --xla_cpu_use_fusion_emitters=false"
    if "xla_cpu_copy_insertion_use_region_analysis" not in flags:
        # Finer aliasing analysis when XLA inserts copies of loop-carried buffers: 86 instead
        # of 98 copies in the paper program with JAX's Threefry loop (74 instead of 81 with
        # the written-out hash), 3-4% less time per run-step, same bits.
        flags += " --xla_cpu_copy_insertion_use_region_analysis=true"
    if "xla_backend_extra_options" not in flags:
        # Compile small while loops (the step loop at `runner.RUNS_PER_DEVICE` runs per device)
        # as one function instead of ~60 runtime kernel calls per step: measured 774-793 vs
        # 1071-1093 ns per run-step on one core. The block loop around it is kept a runtime
        # loop (`simulation._loop_fence`), which keeps results independent of the device count.
        flags += f" --xla_backend_extra_options={SMALL_LOOP_OPTION}"
    os.environ["XLA_FLAGS"] = flags.strip()
