"""float32 vs float64 and RK4 vs Euler: speed and metric differences on the paper scenario.

Four configurations (float32/float64 x rk4/euler), each in a fresh child process (JAX's x64 mode
is global). Each child simulates the paper scenario (noise on) for --seeds seeds at the paper's
parameters and times a batch of --batch distinct parameter sets. Differences are taken against
float64 RK4 on the same seeds (same noise draws): the largest relative MAE difference over agents
and seeds, and the largest relative difference of update counts::

    python benchmarks/precision.py            # T = 30 s, 4 seeds, batch 512
    python benchmarks/precision.py --quick    # smoke test
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

CONFIGS = (("float64", "rk4"), ("float32", "rk4"), ("float64", "euler"), ("float32", "euler"))


def worker(
    x64: bool, integrator: str, seeds: int, horizon: float, batch: int, repeats: int
) -> dict:
    import masctl
    from masctl.experiments.bench import measure_throughput

    scenario = masctl.paper_scenario(horizon=horizon, integrator=integrator)
    result = masctl.simulate_batch(scenario, {}, seeds=np.arange(seeds), x64=x64)
    speed = measure_throughput(batch, horizon, x64=x64, repeats=repeats, integrator=integrator)
    return {
        "metrics": {k: np.asarray(v, dtype=float).tolist() for k, v in result.metrics.items()},
        "runs_per_second": speed["runs_per_second"],
        "compile_seconds": speed["compile_seconds"],
    }


def _child(dtype: str, integrator: str, args) -> dict:
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        "--integrator",
        integrator,
        "--seeds",
        str(args.seeds),
        "--horizon",
        str(args.horizon),
        "--batch",
        str(args.batch),
        "--repeats",
        str(args.repeats),
    ] + (["--x64"] if dtype == "float64" else [])
    out = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def differences(metrics: dict, reference: dict) -> dict:
    """Largest relative differences against the reference (over agents and seeds)."""
    out = {}
    for name in ("mae", "mae_true", "triggers"):
        a, b = np.asarray(metrics[name]), np.asarray(reference[name])
        out[name] = float(np.nanmax(np.abs(a - b) / np.abs(b)))
    a1, b1 = np.asarray(metrics["triggers"])[:, 0], np.asarray(reference["triggers"])[:, 0]
    out["triggers_agent1"] = float(np.max(np.abs(a1 - b1)))
    out["diverged"] = int(np.sum(metrics["diverged"]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Speed and metric differences of float32/float64 x RK4/Euler on the paper "
        "scenario, against float64 RK4."
    )
    parser.add_argument("--horizon", type=float, default=30.0, help="seconds (default 30)")
    parser.add_argument("--seeds", type=int, default=4, help="noise seeds compared (default 4)")
    parser.add_argument("--batch", type=int, default=512, help="batch of the timing (default 512)")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls (median)")
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: T = 0.5 s, 2 seeds, batch 16, 1 repeat"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--x64", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--integrator", default="rk4", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    if args.quick:
        args.horizon, args.seeds, args.batch, args.repeats = 0.5, 2, 16, 1

    if args.worker:
        print(
            json.dumps(
                worker(
                    args.x64, args.integrator, args.seeds, args.horizon, args.batch, args.repeats
                )
            )
        )
        return 0

    results = {}
    for dtype, integrator in CONFIGS:
        results[(dtype, integrator)] = _child(dtype, integrator, args)
        print(
            f"  {dtype} {integrator}: {results[(dtype, integrator)]['runs_per_second']:.1f} runs/s",
            file=sys.stderr,
        )
    reference = results[("float64", "rk4")]
    base_speed = reference["runs_per_second"]
    rows = []
    for (dtype, integrator), r in results.items():
        rows.append(
            {
                "dtype": dtype,
                "integrator": integrator,
                "runs_per_second": r["runs_per_second"],
                "speed_vs_f64_rk4": r["runs_per_second"] / base_speed,
                "compile_seconds": r["compile_seconds"],
                **differences(r["metrics"], reference["metrics"]),
                "mae_agent1": float(np.mean(np.asarray(r["metrics"]["mae"])[:, 0])),
                "triggers_agent1_mean": float(np.mean(np.asarray(r["metrics"]["triggers"])[:, 0])),
            }
        )
    if args.json:
        print(
            json.dumps(
                {"horizon": args.horizon, "seeds": args.seeds, "batch": args.batch, "rows": rows}
            )
        )
        return 0
    print(
        f"paper scenario, T = {args.horizon:g} s, dt = 1e-3, noise on, {args.seeds} seeds; "
        f"speed at batch {args.batch}; differences vs float64 RK4 (max over agents and seeds)"
    )
    header = (
        f"{'dtype':>8} {'integ.':>6} {'runs/s':>9} {'speed':>6} {'MAE rel':>9} "
        f"{'MAE_true rel':>12} {'upd. rel':>9} {'|d upd. 1|':>10} {'MAE 1':>9} "
        f"{'upd. 1':>8} {'div':>4}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['dtype']:>8} {r['integrator']:>6} {r['runs_per_second']:>9.1f} "
            f"{r['speed_vs_f64_rk4']:>5.2f}x {r['mae']:>9.2e} {r['mae_true']:>12.2e} "
            f"{r['triggers']:>9.2e} {r['triggers_agent1']:>10.0f} {r['mae_agent1']:>9.6f} "
            f"{r['triggers_agent1_mean']:>8.1f} {r['diverged']:>4}"
        )
    print("MAE 1 / upd. 1: follower 1's mean MAE and update count over the seeds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
