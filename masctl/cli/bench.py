"""``masctl bench``: runs per second of the batched simulator on the paper scenario."""

from __future__ import annotations

import argparse
import math


def register(sub) -> None:
    parser = sub.add_parser(
        "bench",
        help="measure simulations per second of the batched simulator",
        description="Simulate a batch of distinct parameter sets of the paper scenario (RK4, "
        "dt = 1e-3) and print runs per second (median of the repeats) with the "
        "compile time reported separately.",
    )
    parser.add_argument(
        "--batch",
        type=int,
        default=2048,
        help="runs per batch, each a distinct parameter set (default 2048)",
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=None,
        metavar="T",
        help="simulated seconds per run (default: the paper's horizon)",
    )
    parser.add_argument("--x64", action="store_true", help="simulate in float64")
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="timed calls after the compiling one; the median is reported (default 3)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help='print {"runs_per_second", "compile_seconds", "batch", "horizon", '
        '"dtype", "device"} as one JSON object',
    )
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from masctl.base.jsonutil import dumps
    from masctl.engine.runner import check_batch
    from masctl.experiments.bench import measure_throughput
    from masctl.model.scenario import paper_scenario
    from masctl.params import ParameterError

    if args.batch < 1:
        raise ParameterError(f"--batch {args.batch}: allowed: an integer >= 1")
    if args.repeats < 1:
        raise ParameterError(f"--repeats {args.repeats}: allowed: an integer >= 1")
    if args.horizon is None:
        from masctl.model.scenario import PAPER_HORIZON

        args.horizon = PAPER_HORIZON
    if not (math.isfinite(args.horizon) and args.horizon > 0):
        raise ParameterError(f"--horizon {args.horizon}: allowed: a finite number > 0")
    check_batch(paper_scenario(horizon=args.horizon), args.batch, x64=args.x64)
    r = measure_throughput(args.batch, args.horizon, x64=args.x64, repeats=args.repeats)
    if args.json:
        keys = ("runs_per_second", "compile_seconds", "batch", "horizon", "dtype", "device")
        print(dumps({key: r[key] for key in keys}))
    else:
        print(
            f"masctl bench: {r['batch']} runs x {r['horizon']:g} s ({r['steps']} steps, "
            f"{r['integrator']}, {r['dtype']}) on {r['device']}: {r['runs_per_second']:.1f} runs/s "
            f"({r['seconds_per_call']:.3f} s per batch, median of {args.repeats}), "
            f"compile {r['compile_seconds']:.2f} s"
        )
    return 0
