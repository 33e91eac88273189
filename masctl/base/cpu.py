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
  runtime loop (`masctl.engine.simulation._loop_fence`), which keeps results independent of the
  device count.

The settings change the generated code, hence the rounding: results are reproducible for the
same settings, and the command line always uses these. Flags already in ``XLA_FLAGS`` are kept.
Measured effects are in docs/performance.md.

XLA aborts the process on a flag it does not know, and older jaxlibs lack some of these (the
fusion-emitter flag is newer than jaxlib 0.4.35). So a setting is applied only where the
installed jaxlib knows it: its name must occur in jaxlib's shared libraries, where XLA registers
its flags (`known_flags`). A setting left out gives one `RuntimeWarning` naming it: the runs
work, with XLA's default code generation for it (slower, other rounding).
"""

from __future__ import annotations

import functools
import importlib.util
import mmap
import os
import sys
import warnings
from pathlib import Path

#: XLA CPU option: while loops whose cost analysis reads and writes fewer bytes than this are
#: compiled into one function. The paper case's step loop at 32-64 runs per device qualifies;
#: from 96 runs per device a reduction fusion in the loop makes it ineligible (see
#: `masctl.engine.runner.RUNS_PER_DEVICE`).
SMALL_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold=1000000000"

#: ``XLA_FLAGS`` entries of `configure_cpu` as (the name it is known by, the entry); each is
#: skipped where the user set that flag already, or where jaxlib does not know it.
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
    unknown = [name for name, _ in applicable() if name not in known_flags()]
    for name, flag in applicable():
        if name not in flags and name not in unknown:
            flags += f" {flag}"
    os.environ["XLA_FLAGS"] = flags.strip()
    if unknown:
        warnings.warn(
            f"masctl: the installed jaxlib ({_jaxlib_version()}) does not know "
            + ", ".join(f"--{name}" for name in unknown)
            + ": running without (XLA's default code generation: slower, and rounding that "
            "differs from a newer jaxlib's)",
            RuntimeWarning,
            stacklevel=2,
        )
    return True


def applicable() -> tuple[tuple[str, str], ...]:
    """The `SETTINGS` as (the name jaxlib must know, the entry): the small-loop option is
    known by its own name inside ``--xla_backend_extra_options``."""
    own = SMALL_LOOP_OPTION.partition("=")[0]
    return tuple(
        (own if name == "xla_backend_extra_options" else name, flag) for name, flag in SETTINGS
    )


def configured() -> bool:
    """Whether ``XLA_FLAGS`` holds every setting of `configure_cpu` that the installed jaxlib
    knows (or the user opted out)."""
    flags = os.environ.get("XLA_FLAGS", "")
    known = known_flags()
    return bool(os.environ.get(OPT_OUT)) or all(
        name in flags for name, _ in applicable() if name in known
    )


@functools.cache
def known_flags() -> frozenset[str]:
    """The names of `applicable` that the installed jaxlib knows: those that occur in its
    shared libraries (without importing it). All of them where no jaxlib is found (then no
    flag reaches XLA anyway)."""
    wanted = [name for name, _ in applicable()]
    spec = importlib.util.find_spec("jaxlib")
    if spec is None or not spec.submodule_search_locations:
        return frozenset(wanted)
    found: set[str] = set()
    for folder in spec.submodule_search_locations:
        for library in sorted(Path(folder).glob("*.so*")):
            found |= _names_in(library, [n for n in wanted if n not in found])
    return frozenset(found)


def _names_in(path: Path, names: list[str]) -> set[str]:
    if not names:
        return set()
    try:
        with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return {name for name in names if data.find(name.encode()) >= 0}
    except (OSError, ValueError):  # unreadable, or empty (mmap refuses a zero-length file)
        return set()


def _jaxlib_version() -> str:
    try:
        from importlib.metadata import version

        return f"jaxlib {version('jaxlib')}"
    except Exception:  # pragma: no cover - metadata missing
        return "jaxlib of unknown version"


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
