"""How the cost grows: runs/s and agent-steps/s vs batch, vs number of agents, vs horizon.

Three tables (float32, RK4, dt = 1e-3, compile excluded, medians of --repeats steady calls):

1. batch 1 ... 8192 on the paper scenario (stops at the first batch that runs out of memory);
2. M = 4, 16, ..., 4096 agents on random signed trees (`random_tree`, weights ±1 so every
   target is ±y_d; no faults), each call holding the same runs x agents (``--agent-runs``:
   batch = agent-runs / M), so that agent-steps/s compares the per-agent cost at equal work;
3. horizon 1 ... 30 s on the paper scenario, each horizon in a fresh child process that
   reports its peak resident memory (``ru_maxrss``): metrics-only runs keep no per-step
   storage, so the peak RSS must stay flat while the horizon grows.

    python benchmarks/scaling.py              # all three tables
    python benchmarks/scaling.py --quick      # smoke test
    python benchmarks/scaling.py --only horizon
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

import numpy as np


def random_tree(n_agents: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(A, l)`` of a random signed tree (weights ±1; κ_i multiplies the weights along the
    tree path, so every target stays ±y_d): agent k follows the leader or an agent < k."""
    rng = np.random.default_rng(seed)
    a, lw = np.zeros((n_agents, n_agents)), np.zeros(n_agents)
    signs = rng.choice([-1.0, 1.0], size=n_agents)
    for k in range(n_agents):
        r = int(rng.integers(0, k + 1))  # 0 = leader, r > 0 = agent r - 1
        if r == 0:
            lw[k] = signs[k]
        else:
            a[k, r - 1] = signs[k]
    return a, lw


def random_scenario(n_agents: int, seed: int = 0):
    """A no-fault scenario on `random_tree` (built from dense arrays: any masctl version)."""
    import masctl

    mode = masctl.TopologyMode.from_arrays(0.0, *random_tree(n_agents, seed))
    rng = np.random.default_rng(seed)
    initial = tuple((float(x1), float(x2)) for x1, x2 in rng.uniform(0.1, 0.3, (n_agents, 2)))
    return masctl.Scenario(
        topology=(mode,),
        initial_state=initial,
        faults=masctl.Faults.none(n_agents),
        name=f"random-{n_agents}",
    ).validated()


def _row_line(r: dict) -> str:
    return (
        f"{r['batch']:>6} {r['agents']:>6} {r['horizon']:>8g} "
        f"{r['runs_per_second']:>10.1f} {r['agent_steps_per_second']:>14.3e} "
        f"{r['seconds_per_call']:>9.3f} {r['compile_seconds']:>11.2f} {r['diverged']:>8}"
    )


def _header() -> str:
    return (
        f"{'batch':>6} {'agents':>6} {'T [s]':>8} {'runs/s':>10} {'agent-steps/s':>14} "
        f"{'s/batch':>9} {'compile s':>11} {'diverged':>8}"
    )


def _table(title: str, rows: list[tuple], extra=None) -> None:
    """One row per measured point; the swept quantity is one of the batch/agents/T columns."""
    print(title)
    header = _header() + (f" {extra[0]:>12}" if extra else "")
    print(header)
    print("-" * len(header))
    for _, r in rows:
        line = _row_line(r)
        if extra:
            line += f" {extra[1](r):>12}"
        print(line)
    print()


def vs_batch(batches, horizon, repeats):
    from masctl.experiments.bench import measure_throughput

    rows = []
    for batch in batches:
        try:
            r = measure_throughput(batch, horizon, repeats=repeats)
        except (MemoryError, RuntimeError) as err:  # XLA reports allocation failures as such
            print(
                f"  batch {batch}: stopped ({type(err).__name__}: {str(err)[:120]})",
                file=sys.stderr,
            )
            break
        rows.append((batch, r))
        print(f"  batch {batch}: {r['runs_per_second']:.1f} runs/s", file=sys.stderr)
    return rows


def vs_agents(agents, agent_runs, horizon, repeats):
    from masctl.experiments.bench import measure_throughput

    rows = []
    for m in agents:
        batch = max(1, agent_runs // m)
        scenario = random_scenario(m)
        params = scenario.default_params()
        params["Gamma_bar"] = np.ones(m)  # no sensor fault: the known gain bound is 1
        r = measure_throughput(batch, horizon, repeats=repeats, scenario=scenario, params=params)
        rows.append((m, r))
        print(f"  M = {m}: {r['agent_steps_per_second']:.3e} agent-steps/s", file=sys.stderr)
    return rows


def _horizon_child(horizon: float, batch: int, repeats: int) -> dict:
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        "--horizon",
        str(horizon),
        "--batch",
        str(batch),
        "--repeats",
        str(repeats),
    ]
    out = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def vs_horizon(horizons, batch, repeats):
    rows = []
    for horizon in horizons:
        r = _horizon_child(horizon, batch, repeats)
        rows.append((horizon, r))
        print(
            f"  T = {horizon:g} s: {r['runs_per_second']:.1f} runs/s, peak RSS "
            f"{r['peak_rss_mib']:.0f} MiB",
            file=sys.stderr,
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Runs/s and agent-steps/s vs batch, agents and horizon; peak RSS vs horizon."
    )
    parser.add_argument(
        "--only",
        choices=("batch", "agents", "horizon"),
        action="append",
        help="run only this table (repeatable; default all three)",
    )
    parser.add_argument("--batches", default="1,16,64,256,1024,2048,4096,8192")
    parser.add_argument("--agents", default="4,16,64,256,1024,4096")
    parser.add_argument(
        "--agent-runs",
        type=int,
        default=65536,
        help="runs x agents per call of the agents table (batch = this / M; default 65536)",
    )
    parser.add_argument("--horizons", default="1,2,4,8,16,30")
    parser.add_argument(
        "--horizon",
        type=float,
        default=5.0,
        help="horizon of the batch and agents tables (default 5 s)",
    )
    parser.add_argument(
        "--batch",
        type=int,
        default=256,
        help="batch of the horizon table (default 256)",
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smoke test: tiny batches, agents 4,16, horizons 0.2,0.8",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    if args.quick:
        args.batches, args.agents, args.horizons = "1,16,64", "4,16", "0.2,0.8"
        args.agent_runs = 64
        args.horizon, args.batch, args.repeats = 0.2, 16, 1

    if args.worker:  # one horizon: metrics-only run, then this process's peak RSS
        from masctl.experiments.bench import measure_throughput

        r = measure_throughput(args.batch, args.horizon, repeats=args.repeats)
        r.pop("times")
        r["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print(json.dumps(r))
        return 0

    only = set(args.only or ("batch", "agents", "horizon"))
    ints = lambda text: [int(x) for x in text.split(",")]
    results = {}
    if "batch" in only:
        results["batch"] = vs_batch(ints(args.batches), args.horizon, args.repeats)
    if "agents" in only:
        results["agents"] = vs_agents(
            ints(args.agents), args.agent_runs, args.horizon, args.repeats
        )
    if "horizon" in only:
        horizons = [float(x) for x in args.horizons.split(",")]
        results["horizon"] = vs_horizon(horizons, args.batch, args.repeats)

    from masctl.experiments.bench import machine_description

    machine = machine_description()
    if args.json:
        print(
            json.dumps(
                {
                    "machine": machine,
                    **{k: [dict(r, value=v) for v, r in rows] for k, rows in results.items()},
                }
            )
        )
        return 0
    print(
        f"machine: {machine['cpu']}, {machine['cores']} cores, jax {machine['jax']}, "
        f"{machine['devices']} device(s); float32, RK4, dt = 1e-3, compile excluded\n"
    )
    if "batch" in results:
        _table(f"vs batch (paper scenario, T = {args.horizon:g} s)", results["batch"])
    if "agents" in results:
        _table(
            f"vs agents (random signed trees, {args.agent_runs} runs x agents per call, "
            f"T = {args.horizon:g} s)",
            results["agents"],
        )
    if "horizon" in results:
        _table(
            f"vs horizon (paper scenario, batch {args.batch}, one fresh process each)",
            results["horizon"],
            extra=("peak RSS MiB", lambda r: f"{r['peak_rss_mib']:.0f}"),
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
