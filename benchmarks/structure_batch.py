"""Runs across structures against runs on one structure: does a study over many networks cost
what the same number of runs on one network costs?

Workload (float32, RK4, dt = 1e-3, T = 2 s, one seed, in one process with the persistent
compilation cache off, so each side pays its own compile):

- *structures*: ``--networks`` random signed trees of 20 agents in two camps
  (`masctl.model.networks.tree` re-signed by `masctl.model.networks.with_camps`) x ``--points`` gain
  points (c1, c2), through `masctl.simulate_structures` (one structure per device of a call);
- *one network*: the first of those networks x networks x points gain points, through
  `masctl.simulate_batch`.

It prints both wall times (compile included), their ratio (target 1.5, moonshot 1.1), how many
programs each side compiled (JAX's backend compile events: once per precision is the target),
and, for the structures side, the first call on two new networks against a warm call on them.

    python benchmarks/structure_batch.py            # the workload above
    python benchmarks/structure_batch.py --quick    # smoke test (4 networks x 8 points, 0.2 s)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

AGENTS = 20


def networks_of(count: int, seed: int = 0) -> list:
    """``count`` scenarios on random signed 20-agent trees in two camps (agents 1-10, 11-20),
    the paper's initial state pattern and fault schedule."""
    import masctl
    from masctl.model import networks

    signs = networks.camp_signs(
        [list(range(1, AGENTS // 2 + 1)), list(range(AGENTS // 2 + 1, AGENTS + 1))], AGENTS
    )
    initial = masctl.paper_scenario().initial_state * (AGENTS // 4)
    return [
        masctl.Scenario(
            topology=(networks.with_camps(networks.tree(AGENTS, seed + k), signs),),
            initial_state=initial,
            faults=masctl.Faults.paper(AGENTS),
            name=f"tree-{seed + k}",
        ).validated()
        for k in range(count)
    ]


def gain_points(count: int, seed: int = 1) -> dict[str, np.ndarray]:
    """``count`` points of (c1, c2), uniform in [5, 30] x [5, 30]."""
    rng = np.random.default_rng(seed)
    return {"c1": rng.uniform(5.0, 30.0, count), "c2": rng.uniform(5.0, 30.0, count)}


class Compiles:
    """Counts JAX's backend compiles (one per compiled program) while active; one listener for
    the process, registered on first use."""

    _active: list[Compiles] = []
    _registered = False

    def __init__(self) -> None:
        self.count = 0

    @classmethod
    def _listener(cls, event: str, duration: float, **_: object) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            for counter in cls._active:
                counter.count += 1

    def __enter__(self) -> Compiles:
        import jax

        if not Compiles._registered:
            jax.monitoring.register_event_duration_secs_listener(Compiles._listener)
            Compiles._registered = True
        Compiles._active.append(self)
        return self

    def __exit__(self, *exc: object) -> None:
        Compiles._active.remove(self)


def run(n_networks: int, n_points: int, horizon: float) -> dict:
    import jax

    import masctl
    from masctl.engine.runner import _compiled
    from masctl.engine.structures import simulate_structures

    scenarios = [s.replace(horizon=horizon) for s in networks_of(n_networks)]
    points = gain_points(n_points)
    with Compiles() as many_compiles:
        start = time.perf_counter()
        many = simulate_structures(scenarios, points, seeds=0)
        many_seconds = time.perf_counter() - start
    many_programs = _compiled._cache_size()
    # the first call on networks the process has not seen, against a warm call on them
    fresh = [s.replace(horizon=horizon) for s in networks_of(2, seed=10_000)]
    start = time.perf_counter()
    simulate_structures(fresh, points, seeds=0)
    first = time.perf_counter() - start
    start = time.perf_counter()
    simulate_structures(fresh, points, seeds=0)
    warm = time.perf_counter() - start
    jax.clear_caches()  # the one-network side compiles its own program, as in a fresh process
    tiled = {name: np.tile(value, n_networks) for name, value in points.items()}
    with Compiles() as one_compiles:
        start = time.perf_counter()
        one = masctl.simulate_batch(scenarios[0], tiled, seeds=0)
        one_seconds = time.perf_counter() - start
    same = np.array_equal(many[0].metrics["mae"], one.metrics["mae"][:n_points])
    return {
        "networks": n_networks,
        "points": n_points,
        "runs": n_networks * n_points,
        "horizon": horizon,
        "structures_seconds": many_seconds,
        "one_network_seconds": one_seconds,
        "ratio": many_seconds / one_seconds,
        "structures_programs": many_programs,
        "one_network_programs": _compiled._cache_size(),
        "structures_compiles": many_compiles.count,
        "one_network_compiles": one_compiles.count,
        "first_call_on_new_networks_seconds": first,
        "warm_call_seconds": warm,
        "first_over_warm": first / warm,
        "first_network_same_bits": bool(same),
    }


def gather_rates(n_agents: int, batch: int, steps: int = 2000, repeats: int = 3) -> dict:
    """Agent-steps/s of a loop whose step copies each agent's parent row (the reference
    ρ_{i,0}, `masctl.model.dynamics.parent_rows`) and does a few elementwise operations on it, with
    the parents *shared* by the batch (``(M,)`` indices, a structure per call or device) and
    *per run* (``(M, B)`` indices, per-run structure leaves, `jnp.take_along_axis`)."""
    import jax
    import jax.numpy as jnp

    from masctl.model.dynamics import parent_rows

    rng = np.random.default_rng(0)
    shared = np.asarray([rng.integers(0, i + 1) if i else 0 for i in range(n_agents)], np.int32)
    shared = np.where(shared == 0, n_agents, shared - 1).astype(np.int32)  # leader = M
    per_run = np.stack([np.roll(shared, k % 3) for k in range(batch)], 1).astype(np.int32)
    gains = jnp.asarray(rng.choice([-1.0, 1.0], (n_agents, 1)), jnp.float32)
    x0 = jnp.asarray(rng.uniform(0.1, 0.3, (n_agents, batch)), jnp.float32)

    def loop(copy):
        def run(x, index):  # the parents are traced data, as a structure is
            def step(x, _):
                rows = jnp.concatenate([jnp.tanh(x), jnp.ones((1, batch), x.dtype)], axis=0)
                ref = gains * copy(rows, index)
                return x + 1e-3 * (ref - x) * (1.0 + 0.1 * x * x), None

            return jax.lax.scan(step, x, None, length=steps)[0]

        return jax.jit(run)

    def per_run_copy(rows, index):
        return jnp.take_along_axis(rows, index, axis=0)

    out = {}
    for label, fn, index in (
        ("shared", loop(parent_rows), jnp.asarray(shared)),
        ("per_run", loop(per_run_copy), jnp.asarray(per_run)),
    ):
        fn(x0, index).block_until_ready()
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn(x0, index).block_until_ready()
            times.append(time.perf_counter() - start)
        out[label] = steps * n_agents * batch / float(np.median(times))
    out["per_run_over_shared"] = out["per_run"] / out["shared"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--networks", type=int, default=100)
    parser.add_argument("--points", type=int, default=64)
    parser.add_argument("--horizon", type=float, default=2.0)
    parser.add_argument("--quick", action="store_true", help="4 networks x 8 points, T = 0.2 s")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--gather",
        default="",
        help="instead: agent-steps/s of the parents' copy, shared against per run, at these "
        "M (comma-separated), 64 runs",
    )
    args = parser.parse_args()
    import masctl

    masctl.configure_cpu()
    if args.gather:
        for m in (int(v) for v in args.gather.split(",")):
            rates = gather_rates(m, 64)
            print(
                f"M = {m:5d}: shared {rates['shared']:.3e}, per run {rates['per_run']:.3e} "
                f"agent-steps/s: per run / shared = {rates['per_run_over_shared']:.2f}"
            )
        return
    if args.quick:
        args.networks, args.points, args.horizon = 4, 8, 0.2
    out = run(args.networks, args.points, args.horizon)
    if args.json:
        print(json.dumps(out))
        return
    print(
        f"{out['runs']:,} runs of {out['horizon']:g} s ({out['networks']} networks x "
        f"{out['points']} points, 1 seed), float32, compile cache off\n"
        f"  across networks: {out['structures_seconds']:8.2f} s, "
        f"{out['structures_programs']} simulation program(s) compiled "
        f"({out['structures_compiles']} XLA compiles in all)\n"
        f"  one network:     {out['one_network_seconds']:8.2f} s, "
        f"{out['one_network_programs']} simulation program(s) compiled "
        f"({out['one_network_compiles']} XLA compiles in all)\n"
        f"  ratio:           {out['ratio']:8.3f} (target 1.5, moonshot 1.1)\n"
        f"  two new networks' first call {out['first_call_on_new_networks_seconds']:.3f} s "
        f"against a warm call {out['warm_call_seconds']:.3f} s: {out['first_over_warm']:.2f}x\n"
        f"  network 1 gives the same bits both ways: {out['first_network_same_bits']}"
    )


if __name__ == "__main__":
    main()
