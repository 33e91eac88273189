"""``masctl sweep``: run a TOML sweep file into a results directory (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import os

from masctl.cli.common import (
    add_devices_argument,
    add_override_arguments,
    overrides_from_args,
    positive_int,
    target_gains,
)


def register(sub) -> None:
    parser = sub.add_parser(
        "sweep",
        help="run a sweep file (grid / Sobol designs) into a results directory",
        description="Run every point x seed of a TOML sweep file in fixed-size chunks sharded "
        "over the local devices, writing DIR/results.csv and DIR/manifest.json. "
        "Finished chunks are saved as they complete; --resume continues a killed "
        "sweep. Multi-process: give --coordinator/--num-processes/--process-id "
        "(or MASCTL_COORDINATOR, MASCTL_NUM_PROCESSES, MASCTL_PROCESS_ID), or "
        "--distributed to let JAX detect the cluster (SLURM).",
    )
    parser.add_argument(
        "file", nargs="?", help="sweep file (TOML), e.g. sweeps/paper_mechanisms.toml"
    )
    parser.add_argument("--out", metavar="DIR", help="results directory")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in DIR, skipping its finished chunks",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an existing non-empty folder that holds no sweep"
        ", and run a scenario whose target gains |kappa_i| lie outside the band "
        "(docs/scenarios.md)",
    )
    parser.add_argument(
        "--chunk-size",
        type=positive_int,
        default=None,
        metavar="N",
        help="runs per compiled batch (default 256; one compilation serves all)",
    )
    add_devices_argument(parser)
    add_override_arguments(parser)
    parser.add_argument(
        "--merge",
        metavar="DIR",
        default=None,
        help="only merge the part files in DIR into results.csv (after a "
        "multi-process sweep run with explicit process ids)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="validate the sweep file, run the size and memory checks (with --chunk-size, "
        "--devices, --x64 and, if given, --out), print the sizes and exit",
    )
    group = parser.add_argument_group("multi-process (jax.distributed)")
    group.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() (auto-detects SLURM etc.)",
    )
    group.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        default=None,
        help="coordinator address of process 0 (implies --distributed)",
    )
    group.add_argument(
        "--allow-remote-coordinator",
        action="store_true",
        help="accept a --coordinator that is not a loopback address: its port then accepts "
        "connections from the network, so use a trusted network only",
    )
    group.add_argument("--num-processes", type=positive_int, default=None, metavar="P")
    group.add_argument("--process-id", type=int, default=None, metavar="I")
    group.add_argument(
        "--no-runtime",
        action="store_true",
        help="split by --process-id/--num-processes without the distributed "
        "runtime (independent processes; merge with --merge DIR)",
    )
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Errors are SweepError (a ValueError), reported by masctl.cli.main with exit status 2."""
    from masctl.engine.limits import format_size
    from masctl.experiments.sweep import (
        DEFAULT_CHUNK_SIZE,
        SweepError,
        check_sweep,
        load_sweep,
        merge_sweep,
        run_sweep,
    )

    if args.merge:
        path = merge_sweep(args.merge)
        print(f"merged: {path}")
        return 0
    if not args.file:
        raise SweepError("give a sweep FILE (or --merge DIR)")
    spec = load_sweep(args.file, overrides_from_args(args))  # validated before anything runs
    kappa = target_gains(spec.scenario, args.force)
    print(
        f"{spec.source}: {spec.n_points} points x {spec.seeds} seeds = {spec.n_runs} runs, "
        f"T = {spec.scenario.horizon:g} s, dt = {spec.scenario.dt:g} s, {kappa}"
    )
    chunk_size = args.chunk_size or DEFAULT_CHUNK_SIZE
    if args.check:
        sizes = check_sweep(spec, chunk_size, args.devices, args.x64, args.out)
        print(
            f"checks passed: about {format_size(sizes['chunk_memory'])} of memory per chunk, "
            f"{format_size(sizes['disk'])} on disk for the results"
        )
        return 0
    if not args.out:
        raise SweepError("--out DIR is required")
    env = os.environ
    coordinator = args.coordinator or env.get("MASCTL_COORDINATOR")
    num = args.num_processes if args.num_processes is not None else _env_int("MASCTL_NUM_PROCESSES")
    pid = args.process_id if args.process_id is not None else _env_int("MASCTL_PROCESS_ID")
    process_id = num_processes = None
    if args.no_runtime:
        if num is None or pid is None:
            raise SweepError("--no-runtime needs --num-processes and --process-id")
        process_id, num_processes = pid, num
    elif args.distributed or coordinator:
        from masctl.experiments.sweep import distributed_initialize

        # Before any process connects; the runtime must start before JAX touches a device, so
        # one device here: run_sweep checks again with the real count.
        check_sweep(spec, chunk_size, args.devices or 1, args.x64)
        distributed_initialize(coordinator, num, pid, allow_remote=args.allow_remote_coordinator)
    elif num not in (None, 1):
        raise SweepError(
            "--num-processes > 1 needs --coordinator HOST:PORT (or --distributed, "
            "or --no-runtime for independent processes)"
        )
    out = run_sweep(
        spec,
        args.out,
        chunk_size=chunk_size,
        resume=args.resume,
        force=args.force,
        devices=args.devices,
        x64=args.x64,
        process_id=process_id,
        num_processes=num_processes,
        progress=not args.quiet,
    )
    if out.note:
        print(out.note)
    print(
        f"{out.chunks_run} chunks run, {out.chunks_skipped} already done, "
        f"{out.runs_run} runs in {out.seconds:.1f} s ({out.runs_per_second:.1f} runs/s)"
    )
    if out.results is not None:
        print(f"results: {out.results}\nmanifest: {out.out_dir / 'manifest.json'}")
    elif num_processes not in (None, 1):
        print(f"part files written; when every process is done: masctl sweep --merge {out.out_dir}")
    return 0


def _env_int(name: str) -> int | None:
    from masctl.experiments.sweep import SweepError

    value = os.environ.get(name)
    try:
        return int(value) if value else None
    except ValueError:
        raise SweepError(f"{name}={value!r}: allowed: an integer") from None
