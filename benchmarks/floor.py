"""How far from the hardware limit: flops per run-step, achieved flop rate, machine peak.

1. Flops and transcendentals of one run-step from XLA's cost analysis of the program that
   `masctl.simulate_batch` compiles (one device, ``--analysis-batch`` runs, full horizon).
   XLA's ``cost_analysis()`` counts every while-loop body *once*, whatever its trip count, so the
   raw number of a scanned program is not the work done. This script walks the program's jaxpr
   and multiplies each loop (the scan over noise blocks, the scan over steps, the RK4 stage
   loop, ...) by its trip count: ``true(P) = xla(P) + Σ_loops [trip · true(body) - xla(body)]``
   with every loop body compiled on its own. Divided by steps × batch.
2. Achieved rate = flops per run-step × steps × measured runs/s (``--batch``, every device).
3. Peak: a large float32 matmul timed with NumPy (BLAS) and with JAX, and a nominal figure from
   the CPU's vector width and clock (assuming 2 FMA units per core).

    python benchmarks/floor.py                # batch 2048, T = 30 s for the rate
    python benchmarks/floor.py --quick
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


# --------------------------------------------------------------------------- cost analysis
def _xla_cost(closed) -> tuple[float, float]:
    """(flops, transcendentals) of a closed jaxpr compiled on its own, loops counted once."""
    import jax
    from jax.extend.core import jaxpr_as_fun

    args = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in closed.in_avals]
    cost = jax.jit(jaxpr_as_fun(closed)).lower(*args).compile().cost_analysis()
    if isinstance(cost, (list, tuple)):
        cost = cost[0]
    return float(cost.get("flops", 0.0)), float(cost.get("transcendentals", 0.0))


def _loops(jaxpr):
    """(closed body, trip count) of every loop reached from ``jaxpr`` without crossing another
    loop (through jit / custom_jvp / checkpoint / cond containers)."""
    from jax.extend.core import ClosedJaxpr, jaxprs_in_params

    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name == "scan":
            yield eqn.params["jaxpr"], int(eqn.params["length"])
        elif name == "while":  # trip count unknown statically: counted once (reported)
            body = eqn.params["body_jaxpr"]
            print("  note: a while loop of unknown trip count is counted once", file=sys.stderr)
            yield body, 1
        else:
            for sub in jaxprs_in_params(eqn.params):
                inner = sub.jaxpr if isinstance(sub, ClosedJaxpr) else sub
                yield from _loops(inner)


def true_cost(closed, cache=None) -> tuple[float, float]:
    """Loop-aware (flops, transcendentals): each loop body times its trip count."""
    cache = {} if cache is None else cache
    flops, trans = _xla_cost(closed)
    for body, trips in _loops(closed.jaxpr):
        key = id(body)
        if key not in cache:
            cache[key] = (_xla_cost(body), true_cost(body, cache))
        (once_f, once_t), (body_f, body_t) = cache[key]
        flops += trips * body_f - once_f
        trans += trips * body_t - once_t
    return flops, trans


def step_cost(horizon: float, batch: int, x64: bool = False) -> dict:
    """Flops and transcendentals per run-step of the simulate_batch program (one device)."""
    import jax
    import jax.numpy as jnp

    import masctl
    from masctl.engine import runner
    from masctl.engine.noise import seed_keys
    from masctl.engine.simulation import LoopOptions
    from masctl.params import expand_params

    if x64:
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if x64 else jnp.float32
    scenario = masctl.paper_scenario(horizon=horizon)
    leaves = expand_params(scenario, scenario.default_params(), batch, dtype)
    keys = seed_keys(np.arange(batch))
    args = runner.compiled_args(scenario, leaves, keys, LoopOptions(), 1)
    closed = runner._compiled.trace(*args).jaxpr
    raw_f, raw_t = _xla_cost(closed)
    flops, trans = true_cost(closed)
    run_steps = scenario.n_steps * batch
    return {
        "flops_per_run_step": flops / run_steps,
        "transcendentals_per_run_step": trans / run_steps,
        "raw_xla_flops_per_run_step": raw_f / run_steps,
        "raw_xla_transcendentals_per_run_step": raw_t / run_steps,
        "analysis_batch": batch,
        "analysis_horizon": horizon,
        "steps": scenario.n_steps,
    }


# --------------------------------------------------------------------------- peak
def matmul_peak(n: int, repeats: int = 3) -> dict:
    """Flop rate of an n x n float32 matmul with NumPy (BLAS) and with JAX (jit, one device)."""
    import jax
    import jax.numpy as jnp

    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n), dtype=np.float32)
    b = rng.standard_normal((n, n), dtype=np.float32)
    flops = 2.0 * n**3

    def best(fn):
        fn()
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return flops / min(times)

    matmul = jax.jit(jnp.matmul)
    ja, jb = jnp.asarray(a), jnp.asarray(b)
    return {
        "numpy_flops": best(lambda: a @ b),
        "jax_flops": best(lambda: matmul(ja, jb).block_until_ready()),
        "n": n,
    }


def nominal_peak() -> dict:
    """cores x clock x float32 lanes x 2 (FMA) x 2 FMA units, from /proc/cpuinfo."""
    flags, mhz = "", None
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags") and not flags:
                    flags = line
                elif line.startswith("cpu MHz") and mhz is None:
                    mhz = float(line.split(":")[1])
    except OSError:
        pass
    lanes = 16 if "avx512f" in flags else 8 if "avx2" in flags else 4
    cores = os.cpu_count() or 1
    flops = cores * (mhz or 0.0) * 1e6 * lanes * 2 * 2
    return {"nominal_flops": flops, "lanes_f32": lanes, "mhz": mhz, "cores": cores}


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Flops per run-step (loop-aware XLA cost analysis), achieved flop rate at "
        "the measured runs/s, and the machine's peak."
    )
    parser.add_argument("--batch", type=int, default=2048, help="batch of the rate (2048)")
    parser.add_argument(
        "--horizon", type=float, default=30.0, help="horizon of the rate measurement (default 30 s)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--analysis-batch",
        type=int,
        default=64,
        help="batch of the program given to the cost analysis (default 64)",
    )
    parser.add_argument("--matmul", type=int, default=2048, help="matmul size for the peak")
    parser.add_argument("--x64", action="store_true", help="float64 (peak stays float32)")
    parser.add_argument(
        "--flops-per-transcendental",
        type=float,
        default=20.0,
        help="flop equivalent of one exp/tanh/sin for the effective count "
        "(polynomial evaluation; default 20)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: batch 64, T = 0.5 s, matmul 512, 1 repeat"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    if args.quick:
        args.batch, args.horizon, args.matmul, args.repeats = 64, 0.5, 512, 1

    from masctl.experiments.bench import machine_description, measure_throughput

    cost = step_cost(args.horizon, args.analysis_batch, args.x64)
    speed = measure_throughput(args.batch, args.horizon, x64=args.x64, repeats=args.repeats)
    peak = {**matmul_peak(args.matmul), **nominal_peak()}
    run_steps_per_s = speed["runs_per_second"] * cost["steps"]
    achieved = cost["flops_per_run_step"] * run_steps_per_s
    measured_peak = max(peak["numpy_flops"], peak["jax_flops"])
    ceiling = measured_peak / (cost["flops_per_run_step"] * cost["steps"])
    effective = (
        cost["flops_per_run_step"]
        + args.flops_per_transcendental * cost["transcendentals_per_run_step"]
    )
    out = {
        **cost,
        "effective_flops_per_run_step": effective,
        "runs_per_second": speed["runs_per_second"],
        "batch": args.batch,
        "horizon": args.horizon,
        "dtype": speed["dtype"],
        "achieved_flops": achieved,
        "transcendentals_per_s": cost["transcendentals_per_run_step"] * run_steps_per_s,
        **peak,
        "fraction_of_matmul_peak": achieved / measured_peak,
        "fraction_of_nominal_peak": (
            achieved / peak["nominal_flops"] if peak["nominal_flops"] else None
        ),
        "runs_per_second_at_matmul_peak": ceiling,
        "machine": machine_description(),
    }
    if args.json:
        print(json.dumps(out))
        return 0

    m = out["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, jax {m['jax']}; {out['dtype']}, RK4")
    rows = [
        ("flops / run-step (loop-aware XLA cost analysis)", f"{cost['flops_per_run_step']:,.0f}"),
        ("transcendentals / run-step", f"{cost['transcendentals_per_run_step']:,.0f}"),
        (
            f"effective flops / run-step ({args.flops_per_transcendental:g} per transcendental)",
            f"{effective:,.0f}",
        ),
        (
            "raw XLA cost_analysis / run-step (loops once)",
            f"{cost['raw_xla_flops_per_run_step']:,.1f} flops, "
            f"{cost['raw_xla_transcendentals_per_run_step']:,.1f} transc.",
        ),
        (
            f"measured runs/s (batch {args.batch}, T = {args.horizon:g} s)",
            f"{speed['runs_per_second']:,.1f}",
        ),
        ("achieved flop rate", f"{achieved / 1e9:,.2f} GFLOP/s"),
        ("achieved transcendental rate", f"{out['transcendentals_per_s'] / 1e9:,.3f} G/s"),
        (
            f"peak: NumPy float32 matmul n = {args.matmul}",
            f"{peak['numpy_flops'] / 1e9:,.1f} GFLOP/s",
        ),
        (f"peak: JAX float32 matmul n = {args.matmul}", f"{peak['jax_flops'] / 1e9:,.1f} GFLOP/s"),
        (
            f"peak: nominal ({peak['cores']} cores x {peak['mhz'] or 0:.0f} MHz x "
            f"{peak['lanes_f32']} lanes x 4)",
            f"{peak['nominal_flops'] / 1e9:,.1f} GFLOP/s",
        ),
        ("achieved / matmul peak", f"{out['fraction_of_matmul_peak']:.2%}"),
        ("achieved / nominal peak", f"{out['fraction_of_nominal_peak'] or 0:.2%}"),
        ("runs/s at matmul peak, same flops", f"{ceiling:,.0f}"),
    ]
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"{label:<{width}}  {value:>s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
