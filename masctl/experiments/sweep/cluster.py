"""The multi-process runtime of a sweep (`jax.distributed`): start-up and barriers.

Process 0 of a distributed sweep runs JAX's coordination service, which accepts any connection
that reaches its port. For a coordinator on a loopback address (one machine) the service is
bound to that address, so nothing outside the machine can connect; a coordinator on any other
address is refused unless ``allow_remote`` (``--allow-remote-coordinator``): a cluster run must
use a trusted network (docs/sweeps.md, "Multi-process and cluster runs"). With the scheduler's
auto-detection (``--distributed``, no address) JAX binds every interface, likewise for trusted
cluster networks only.
"""

from __future__ import annotations

import ipaddress
import os
import socket

from masctl.experiments.sweep.spec import SweepError


def coordinator_bind_address(coordinator: str, allow_remote: bool = False) -> str | None:
    """Where process 0's coordination service listens for ``coordinator`` (``HOST:PORT``): the
    address itself for a loopback host; None (JAX's default, every interface) for another host
    when ``allow_remote``; otherwise `SweepError`."""
    host, sep, port = coordinator.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SweepError(f"--coordinator {coordinator!r}: allowed: HOST:PORT, e.g. 127.0.0.1:12355")
    if is_loopback(host):
        return coordinator
    if allow_remote:
        return None
    raise SweepError(
        f"--coordinator {coordinator}: {host} is not a loopback address, and the coordinator "
        f"accepts any connection that reaches its port; on one machine use 127.0.0.1, for a "
        f"cluster on a trusted network pass --allow-remote-coordinator"
    )


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address."""
    try:
        infos = socket.getaddrinfo(host.strip("[]"), None)
    except (socket.gaierror, UnicodeError):
        return False
    addresses = {str(info[4][0]).split("%")[0] for info in infos}
    return bool(addresses) and all(ipaddress.ip_address(a).is_loopback for a in addresses)


def distributed_initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    allow_remote: bool = False,
) -> None:
    """Start JAX's multi-process runtime; arguments default to ``MASCTL_COORDINATOR``,
    ``MASCTL_NUM_PROCESSES``, ``MASCTL_PROCESS_ID``, then to JAX's cluster auto-detection
    (SLURM, Open MPI, ...). A coordinator that is not a loopback address needs
    ``allow_remote`` (`coordinator_bind_address`). Call it before anything else uses JAX."""
    import jax

    coordinator = coordinator or os.environ.get("MASCTL_COORDINATOR")
    if num_processes is None and os.environ.get("MASCTL_NUM_PROCESSES"):
        num_processes = int(os.environ["MASCTL_NUM_PROCESSES"])
    if process_id is None and os.environ.get("MASCTL_PROCESS_ID"):
        process_id = int(os.environ["MASCTL_PROCESS_ID"])
    bind = coordinator_bind_address(coordinator, allow_remote) if coordinator else None
    jax.distributed.initialize(
        coordinator_address=coordinator,
        num_processes=num_processes,
        process_id=process_id,
        coordinator_bind_address=bind,
    )


def barrier(name: str) -> None:
    """Wait until every process of the distributed runtime reaches ``name``."""
    from jax._src import distributed

    client = distributed.global_state.client
    if client is not None:
        client.wait_at_barrier(name, timeout_in_ms=24 * 3600 * 1000)
        return
    from jax.experimental import multihost_utils

    multihost_utils.sync_global_devices(name)
