"""The XLA CPU settings masctl's compiled programs are built for, applied by one explicit call.

Importing masctl changes nothing in the process. `configure_cpu` (which the ``masctl`` command
line calls for you) sets ``XLA_FLAGS`` before JAX creates its CPU backend:

* one XLA device per core (``--xla_force_host_platform_device_count``), so that a batch is
  sharded over every core (`masctl.simulate_batch`); XLA's own intra-op threading gives little
  on this loop;
* 512-bit vectors (``--xla_cpu_prefer_vector_width=512``);
* the classic fusion emitter (``--xla_cpu_use_fusion_emitters=false``): the newer emitters call
  scalar sin/cos/exp inside the elementwise loops, which keeps LLVM from vectorising most of
  the step's kernels;
* region-based copy insertion, which inserts fewer copies of loop-carried buffers;
* small while loops compiled as one function (`SMALL_LOOP_OPTION`): the step loop becomes one
  function instead of ~60 runtime kernel calls per step; the block loop around it stays a
  runtime loop (`masctl.simulation._loop_fence`), which keeps results independent of the
  device count.

The settings change the generated code, hence the rounding: results are reproducible for the
same settings, and the command line always uses these. Flags already in ``XLA_FLAGS`` are kept.
Measured effects are in docs/performance.md.
"""

from __future__ import annotations

import os
import sys
import warnings

#: XLA CPU option: while loops whose cost analysis reads and writes fewer bytes than this are
#: compiled into one function. The paper case's step loop at 32-64 runs per device qualifies;
#: from 96 runs per device a reduction fusion in the loop makes it ineligible (see
#: `masctl.runner.RUNS_PER_DEVICE`).
SMALL_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold=1000000000"

#: ``XLA_FLAGS`` entries of `configure_cpu`, each skipped where the user set that flag already.
SETTINGS = (
    ("xla_cpu_prefer_vector_width", "--xla_cpu_prefer_vector_width=512"),
    ("xla_cpu_use_fusion_emitters", "--xla_cpu_use_fusion_emitters=false"),
    (
        "xla_cpu_copy_insertion_use_region_analysis",
        "--xla_cpu_copy_insertion_use_region_analysis=true",
    ),
    ("xla_backend_extra_options", f"--xla_backend_extra_options={SMALL_LOOP_OPTION}"),
)

#: Environment variable that makes `configure_cpu` leave ``XLA_FLAGS`` alone.
OPT_OUT = "MASCTL_NO_XLA_FLAGS"


def backend_started() -> bool:
    """Whether JAX has created its backends (XLA reads XLA_FLAGS then, not at ``import jax``)."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without this module: be conservative
        return True
    started = getattr(xla_bridge, "backends_are_initialized", None)
    return True if started is None else bool(started())


def configure_cpu(devices: int | None = None) -> bool:
    """Set masctl's XLA CPU flags (module docstring) for this process; call it before the
    first JAX computation (``import jax`` before it is fine).

    Arguments:
        devices: CPU devices to create (default: ``MASCTL_CPU_DEVICES``, else one per core).

    Returns True when the flags are in place, False when nothing was changed:
    ``MASCTL_NO_XLA_FLAGS`` is set, or JAX's backend already exists (then a `RuntimeWarning`
    says so).
    """
    if os.environ.get(OPT_OUT):
        return False
    if backend_started():
        if not configured():
            warnings.warn(
                "masctl.configure_cpu: JAX's backend is already running, so XLA_FLAGS can no "
                "longer change; call it before the first JAX computation",
                RuntimeWarning,
                stacklevel=2,
            )
        return configured()
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        count = devices or int(os.environ.get("MASCTL_CPU_DEVICES", os.cpu_count() or 1))
        flags += f" --xla_force_host_platform_device_count={max(count, 1)}"
    for name, flag in SETTINGS:
        if name not in flags:
            flags += f" {flag}"
    os.environ["XLA_FLAGS"] = flags.strip()
    return True


def configured() -> bool:
    """Whether ``XLA_FLAGS`` holds every setting of `configure_cpu` (or the user opted out)."""
    flags = os.environ.get("XLA_FLAGS", "")
    return bool(os.environ.get(OPT_OUT)) or all(name in flags for name, _ in SETTINGS)


_warned = False


def warn_if_unconfigured() -> None:
    """Once per process: say that the CPU settings are missing (slower, other rounding)."""
    global _warned
    if _warned or configured():
        return
    import jax

    if jax.default_backend() != "cpu":
        return
    _warned = True
    warnings.warn(
        "masctl: XLA's CPU settings are not applied (call masctl.configure_cpu() before the "
        "first JAX computation): runs use "
        f"{len(jax.local_devices())} CPU device(s) and XLA's default code generation, which is "
        "slower and rounds differently from the masctl command line. Set "
        f"{OPT_OUT}=1 to silence this.",
        RuntimeWarning,
        stacklevel=3,
    )
