"""XLA flags for the CPU, set before JAX initialises its backend."""

from __future__ import annotations

import os
import sys


def configure_xla() -> None:
    """One host device per core and 512-bit vectors, unless the user opted out or JAX is up.

    XLA's own intra-op threading gives little on this loop; separate devices that each run a
    shard of the batch use every core. Set ``MASCTL_NO_XLA_FLAGS=1`` to keep your own flags.
    """
    if os.environ.get("MASCTL_NO_XLA_FLAGS") or "jax" in sys.modules:
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        cores = int(os.environ.get("MASCTL_CPU_DEVICES", os.cpu_count() or 1))
        flags += f" --xla_force_host_platform_device_count={max(cores, 1)}"
    if "xla_cpu_prefer_vector_width" not in flags:
        flags += " --xla_cpu_prefer_vector_width=512"  # measured ~12% faster on AVX-512
    os.environ["XLA_FLAGS"] = flags.strip()
