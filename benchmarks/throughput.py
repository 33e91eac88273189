"""Simulations per second of the paper scenario at batch 1, 64, 512, 2048, float32 and float64.

Each batch holds distinct parameter sets (`masctl.experiments.bench.sweep_params`) and seeds; RK4,
dt = 1e-3, T = 30 s unless --horizon says otherwise. runs/s is the median over --repeats steady
calls; compile time (what JAX reports compiling in the first call,
`masctl.experiments.bench.compile_timer`) is reported separately. float64 runs in a child process
(JAX's x64 mode is a global switch)::

    python benchmarks/throughput.py                  # the full table (minutes)
    python benchmarks/throughput.py --quick          # smoke test
    python benchmarks/throughput.py --json           # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

BATCHES = "1,64,512,2048"


def measure(
    batches: list[int], horizon: float, x64: bool, repeats: int, integrator: str
) -> list[dict]:
    from masctl.experiments.bench import measure_throughput

    rows = []
    for batch in batches:
        r = measure_throughput(batch, horizon, x64=x64, repeats=repeats, integrator=integrator)
        r.pop("times")
        rows.append(r)
        print(f"  {r['dtype']} batch {batch}: {r['runs_per_second']:.1f} runs/s", file=sys.stderr)
    return rows


def _child(batches: list[int], horizon: float, repeats: int, integrator: str) -> list[dict]:
    """float64 rows measured in a fresh interpreter."""
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        "--x64",
        "--batches",
        ",".join(map(str, batches)),
        "--horizon",
        str(horizon),
        "--repeats",
        str(repeats),
        "--integrator",
        integrator,
    ]
    out = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def print_table(rows: list[dict], machine: dict) -> None:
    print(
        f"machine: {machine['cpu']}, {machine['cores']} cores, jax {machine['jax']}, "
        f"{machine['devices']} device(s)"
    )
    first = rows[0]
    print(
        f"paper scenario, T = {first['horizon']:g} s ({first['steps']} steps), dt = 1e-3, "
        f"{first['integrator']}; runs/s = median of steady calls, compile excluded"
    )
    header = (
        f"{'dtype':>8} {'batch':>6} {'runs/s':>10} {'s/batch':>9} {'agent-steps/s':>14} "
        f"{'compile [s]':>12}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['dtype']:>8} {r['batch']:>6} {r['runs_per_second']:>10.1f} "
            f"{r['seconds_per_call']:>9.3f} {r['agent_steps_per_second']:>14.3e} "
            f"{r['compile_seconds']:>12.2f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Runs per second of the paper scenario vs batch size, float32 and float64."
    )
    parser.add_argument("--batches", default=BATCHES, help=f"batch sizes (default {BATCHES})")
    parser.add_argument(
        "--horizon", type=float, default=30.0, help="simulated seconds per run (default 30)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed calls (median), default 3")
    parser.add_argument("--integrator", choices=("rk4", "euler"), default="rk4")
    parser.add_argument(
        "--dtypes",
        default="float32,float64",
        help="which precisions to run (default float32,float64)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: batches 1,64, horizon 0.5 s, 1 repeat"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--x64", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    if args.quick:
        args.batches, args.horizon, args.repeats = "1,64", 0.5, 1
    batches = [int(b) for b in args.batches.split(",")]

    if args.worker:
        rows = measure(batches, args.horizon, args.x64, args.repeats, args.integrator)
        print(json.dumps(rows))
        return 0

    from masctl.experiments.bench import machine_description

    dtypes = args.dtypes.split(",")
    rows = []
    if "float32" in dtypes:
        rows += measure(batches, args.horizon, False, args.repeats, args.integrator)
    if "float64" in dtypes:
        rows += _child(batches, args.horizon, args.repeats, args.integrator)
    machine = machine_description()
    if args.json:
        print(json.dumps({"machine": machine, "rows": rows}))
    else:
        print_table(rows, machine)
    return 0


if __name__ == "__main__":
    sys.exit(main())
