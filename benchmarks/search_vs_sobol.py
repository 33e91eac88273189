"""Does `masctl search` find a better front than a Sobol sweep with far fewer runs, and does the
front hold on unseen noise seeds?

For one search file, measured in one process: the hypervolume of the front after 64, 128, ...
runs for the first N points of the unscrambled Sobol sequence on the same box (what a sweep file
with ``[random] method = "sobol"`` and the same axes runs; for sweeps/gains_box.search.toml
exactly sweeps/gains_sobol.toml's design) and for each search method and search seed; then the
front points of each seed-0 search and of the Sobol sweep re-simulated on 4 noise seeds the
search never saw. The reference point is the search's: 1.1 x the base design's objectives
(point 0; for the paper's gains and agent 1 this is the issue's reference). ``--long`` adds
the evidence on the front's ceiling: the default method at 10x the budget (the seed-0 search
resumed with a larger budget, which continues it exactly) and the union of the restarts::

    python benchmarks/search_vs_sobol.py                               # gains box, T = 10 s
    python benchmarks/search_vs_sobol.py --file sweeps/thresholds_box.search.toml
    python benchmarks/search_vs_sobol.py --long --plot docs/figures/search_vs_sobol.png
    python benchmarks/search_vs_sobol.py --quick                       # smoke test
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HELD_OUT = 4


def objectives(table: dict, spec) -> tuple[np.ndarray, np.ndarray, dict]:
    """Aggregated (x, y) per point of a results table, as masctl pareto computes them."""
    from masctl.analysis.fronts import aggregate

    points = aggregate(table, spec.agent, spec.x, spec.y)
    return points.x, points.y, points.columns


def prefix_curve(table: dict, spec, marks: list[int], reference) -> list[float]:
    """Hypervolume of the front of the first ``m`` runs, for each ``m`` of ``marks``."""
    from masctl.analysis.pareto import hypervolume

    out = []
    for m in marks:
        x, y, _ = objectives({k: v[:m] for k, v in table.items()}, spec)
        out.append(hypervolume(x, y, reference))
    return out


def sobol_table(spec, n: int) -> dict:
    """Results of the first ``n`` unscrambled Sobol points on the search's box (one seed each
    is the sweep's [run] seeds), through masctl's sweep runner."""
    from masctl.experiments.sweep import run_sweep
    from masctl.files.results import load_results

    sweep = dataclasses.replace(
        spec.sweep, samples=n // spec.sweep.seeds, method="sobol", skip=0, search=None
    )
    with tempfile.TemporaryDirectory() as tmp:
        run_sweep(sweep, Path(tmp) / "sobol", progress=False)
        return load_results(Path(tmp) / "sobol")


def held_out(spec, table: dict, reference) -> dict:
    """The front of ``table`` re-simulated on `HELD_OUT` unseen seeds: hypervolume of the
    seed-mean objectives, and the smallest over the single seeds, each / the searched one."""
    from masctl.analysis.fronts import aggregate
    from masctl.analysis.pareto import hypervolume, pareto_front
    from masctl.engine.runner import simulate_batch
    from masctl.files.results import result_rows, results_header, table_from_rows

    x, y, columns = objectives(table, spec)
    front = pareto_front(x, y)
    searched = hypervolume(x[front], y[front], reference)
    values = np.stack([columns[a.key][front] for a in spec.axes], axis=1)
    design = spec.sweep.design_values(values)
    first = spec.sweep.base_seed + spec.sweep.seeds  # the searched seeds are base_seed + 0..S-1
    seeds = np.tile(first + np.arange(HELD_OUT), len(values))
    out = simulate_batch(
        spec.sweep.scenario,
        {k: np.repeat(v, HELD_OUT, axis=0) for k, v in design.batched.items()},
        params=spec.sweep.base_params,
        seeds=seeds,
    )
    point = np.repeat(np.arange(len(values)), HELD_OUT)
    M = spec.sweep.scenario.n_agents
    rows = result_rows(point, point, seeds, [], {}, out.metrics, M)
    fresh = table_from_rows(results_header([], M), rows)
    singles = []
    for s in range(HELD_OUT):
        mask = fresh["seed"] == first + s
        p = aggregate({k: v[mask] for k, v in fresh.items()}, spec.agent, spec.x, spec.y)
        singles.append(hypervolume(p.x, p.y, reference) / searched)
    mean = aggregate(fresh, spec.agent, spec.x, spec.y)
    return {
        "front_points": len(front),
        "hypervolume": searched,
        "held_out_hypervolume": hypervolume(mean.x, mean.y, reference),
        "held_out_mean": hypervolume(mean.x, mean.y, reference) / searched,
        "held_out_worst_seed": min(singles),
        "seeds": [int(first), int(first + HELD_OUT - 1)],
    }


def jitter(spec, table: dict, n: int = 64, step: float = 0.002) -> dict:
    """The front point with the median update count, moved ``n`` times by a Gaussian step of
    ``step`` (unit-cube units) on every axis and simulated on the searched seed: how much the
    update count and the MAE change under changes too small to matter for design."""
    from masctl.analysis.pareto import pareto_front
    from masctl.engine.runner import simulate_batch

    x, y, columns = objectives(table, spec)
    front = pareto_front(x, y)
    centre = front[len(front) // 2]
    unit = np.array([a.unit(columns[a.key][centre]) for a in spec.axes])
    moved = np.clip(unit + step * np.random.default_rng(0).standard_normal((n, len(unit))), 0, 1)
    values = np.stack([a.scale(moved[:, j]) for j, a in enumerate(spec.axes)], axis=1)
    design = spec.sweep.design_values(values)
    out = simulate_batch(
        spec.sweep.scenario,
        design.batched,
        params=spec.sweep.base_params,
        seeds=spec.sweep.base_seed,
    )
    agent = slice(None) if spec.agent == "all" else int(spec.agent) - 1
    xs = out.metrics[spec.x][:, agent].reshape(n, -1)
    ys = out.metrics[spec.y][:, agent].reshape(n, -1)
    xs = xs.sum(axis=1) if spec.agent == "all" else xs[:, 0]
    ys = ys.mean(axis=1) if spec.agent == "all" else ys[:, 0]
    return {
        "point": (float(x[centre]), float(y[centre])),
        "x_spread": float(np.std(xs) / np.mean(xs)),
        "y_spread": float(np.std(ys) / np.mean(ys)),
        "x_range": (float(xs.min()), float(xs.max())),
        "y_range": (float(ys.min()), float(ys.max())),
        "n": n,
        "step": step,
    }


def search_once(spec, method: str, seed: int, budget: int, root: Path):
    from masctl.experiments.search import run_search
    from masctl.files.results import load_results

    s = dataclasses.replace(spec, method=method, seed=seed, budget=budget)
    out_dir = root / f"{method}-{seed}"
    t0 = time.perf_counter()
    outcome = run_search(s, out_dir, progress=False, plot=False)
    return s, outcome, load_results(out_dir), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--file", default="sweeps/gains_box.search.toml", help="search file")
    parser.add_argument("--horizon", type=float, default=None, help="override [scenario] horizon")
    parser.add_argument("--budget", type=int, default=4096, help="runs per search (4096)")
    parser.add_argument("--batch", type=int, default=None, help="override [search] batch")
    parser.add_argument("--agent", default=None, help="override [search] agent (N or 'all')")
    parser.add_argument("--sobol", type=int, default=4096, help="Sobol points (4096)")
    parser.add_argument("--methods", default=None, help="comma list (default: all)")
    parser.add_argument("--seeds", default="0,1,2", help="search seeds (default 0,1,2)")
    parser.add_argument("--long", action="store_true", help="10x budget and restarts")
    parser.add_argument("--plot", default=None, metavar="PNG", help="write the curves figure")
    parser.add_argument("--quick", action="store_true", help="smoke test: T = 0.5 s, 256 runs")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args(argv)
    import masctl

    masctl.configure_cpu()  # the command line's XLA CPU settings, before JAX starts
    from masctl.analysis.pareto import hypervolume
    from masctl.experiments.bench import machine_description
    from masctl.experiments.search import METHODS, load_search, run_search
    from masctl.experiments.search.report import format_bounds, front_at_bounds
    from masctl.files.results import load_results
    from masctl.model.scenario import preset

    spec = load_search(args.file)
    if args.quick:
        args.horizon, args.budget, args.sobol, args.seeds = 0.5, 256, 256, "0"
    if args.horizon is not None:
        sc = spec.sweep.scenario
        scenario = preset(sc.name, horizon=args.horizon, dt=sc.dt, integrator=sc.integrator)
        spec = dataclasses.replace(spec, sweep=dataclasses.replace(spec.sweep, scenario=scenario))
    if args.batch is not None:
        spec = dataclasses.replace(spec, batch=args.batch)
    if args.agent is not None:
        spec = dataclasses.replace(spec, agent="all" if args.agent == "all" else int(args.agent))
    methods = args.methods.split(",") if args.methods else list(METHODS)
    seeds = [int(s) for s in args.seeds.split(",")]
    marks = [m for m in 2 ** np.arange(20) if spec.batch <= m <= max(args.budget, args.sobol)]
    report: dict = {"machine": machine_description(), "file": args.file, "marks": marks}
    report["scenario"] = {"horizon": spec.sweep.scenario.horizon, "agent": spec.agent}

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        runs: dict = {}
        for method in methods:
            for seed in seeds:
                runs[method, seed] = search_once(spec, method, seed, args.budget, root)
                print(f"  {method} seed {seed}: {runs[method, seed][3]:.1f} s", file=sys.stderr)
        reference = runs[methods[0], seeds[0]][1].reference
        t0 = time.perf_counter()
        sobol = sobol_table(spec, args.sobol)
        print(f"  sobol: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        sobol_marks = [m for m in marks if m <= args.sobol]
        curves = {"sobol": prefix_curve(sobol, spec, sobol_marks, reference)}
        for (method, seed), (_, _, table, _) in runs.items():
            curves[f"{method}/{seed}"] = prefix_curve(
                table, spec, [m for m in marks if m <= args.budget], reference
            )
        report.update(reference=list(reference), curves=curves)
        target = curves["sobol"][-1]
        report["sobol_hypervolume"] = target
        reached = {}
        for key, curve in curves.items():
            hit = [m for m, h in zip(marks, curve) if h >= target]
            reached[key] = int(hit[0]) if hit else None
        report["runs_to_sobol"] = reached
        first = runs[methods[0], seeds[0]]
        report["front_at_bounds"] = format_bounds(
            front_at_bounds(first[0], first[2], reference), first[0]
        )
        report["held_out"] = {"sobol": held_out(spec, sobol, reference)}
        for method in methods:
            report["held_out"][method] = held_out(spec, runs[method, seeds[0]][2], reference)
        if args.long:
            best = methods[0]
            s0, _, _, _ = runs[best, seeds[0]]
            out = run_search(
                s0,
                root / f"{best}-{seeds[0]}",
                budget=10 * args.budget,
                resume=True,
                progress=False,
                plot=False,
            )
            long_table = load_results(out.out_dir)
            long_marks = [m for m in 2 ** np.arange(24) if spec.batch <= m <= 10 * args.budget]
            long_marks.append(10 * args.budget)
            union_x, union_y = [], []
            for seed in seeds:
                x, y, _ = objectives(runs[best, seed][2], spec)
                union_x.append(x)
                union_y.append(y)
            report["long"] = {
                "method": best,
                "budget": 10 * args.budget,
                "hypervolume": out.hypervolume,
                "marks": long_marks,
                "curve": prefix_curve(
                    long_table,
                    spec,
                    [m for m in 2 ** np.arange(24) if spec.batch <= m <= 10 * args.budget]
                    + [10 * args.budget],
                    reference,
                ),
                "union_of_restarts": hypervolume(
                    np.concatenate(union_x), np.concatenate(union_y), reference
                ),
                "restarts": len(seeds),
                "held_out": held_out(spec, long_table, reference),
                "jitter": jitter(s0, runs[best, seeds[0]][2]),
            }
    if args.json:
        print(json.dumps(report, default=float))
    else:
        print_report(report, methods, seeds, args)
    if args.plot:
        from masctl.analysis.plots import plot_search

        shown = {"Sobol (unscrambled)": (sobol_marks, curves["sobol"])}
        for method in methods:
            key = f"{method}/{seeds[0]}"
            shown[f"search: {method}, seed {seeds[0]}"] = (marks[: len(curves[key])], curves[key])
        if "long" in report:
            lo = report["long"]
            del shown[f"search: {lo['method']}, seed {seeds[0]}"]  # the prefix of this curve
            label = f"search: {lo['method']}, seed {seeds[0]} (resumed to {lo['budget']} runs)"
            shown = {label: (lo["marks"], lo["curve"]), **shown}
        plot_search(
            args.plot,
            shown,
            levels={
                f"Sobol's {args.sobol} runs": target,
                f"1.2 x Sobol's {args.sobol} runs": 1.2 * target,
            },
            title=f"{args.file}, agent {spec.agent}, T = {spec.sweep.scenario.horizon:g} s",
        )
    return 0


def print_report(report: dict, methods: list[str], seeds: list[int], args) -> None:
    m = report["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, jax {m['jax']}, {m['devices']}")
    sc = report["scenario"]
    rx, ry = report["reference"]
    print(
        f"{report['file']}: T = {sc['horizon']:g} s, agent {sc['agent']}, reference point "
        f"({rx:.6g}, {ry:.6g}); search seeds {','.join(map(str, seeds))}"
    )
    curves = report["curves"]
    target = report["sobol_hypervolume"]
    head = ["runs", "sobol"] + [f"{mt} mean [min, max]" for mt in methods]
    rows = []
    for i, mark in enumerate(report["marks"]):
        row = [str(mark), f"{curves['sobol'][i]:.3f}" if i < len(curves["sobol"]) else ""]
        for method in methods:
            vals = [curves[f"{method}/{s}"] for s in seeds]
            if i < len(vals[0]):
                v = np.array([c[i] for c in vals])
                row.append(f"{v.mean():.3f} [{v.min():.3f}, {v.max():.3f}]")
            else:
                row.append("")
        rows.append(row)
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(head)]
    print("hypervolume of the front after N runs:")
    print("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))
    print(f"Sobol's {args.sobol}-run hypervolume: {target:.4f}")
    for method in methods:
        hits = [report["runs_to_sobol"][f"{method}/{s}"] for s in seeds]
        finals = [curves[f"{method}/{s}"][-1] / target for s in seeds]
        print(
            f"  {method}: reaches it after {hits} runs (per seed); at {args.budget} runs "
            f"{min(finals):.3f}x-{max(finals):.3f}x it"
        )
    if report["front_at_bounds"]:
        print(f"{methods[0]} seed {seeds[0]}: {report['front_at_bounds']}")
    print(f"front re-simulated on {HELD_OUT} unseen seeds (hypervolume kept):")
    for name, h in report["held_out"].items():
        print(
            f"  {name:>10}: {h['front_points']} front points, hypervolume {h['hypervolume']:.4f};"
            f" seed-mean {h['held_out_hypervolume']:.4f} = {h['held_out_mean']:.3f} of it, worst"
            f" single seed {h['held_out_worst_seed']:.3f} (seeds {h['seeds'][0]}-{h['seeds'][1]})"
        )
    if "long" in report:
        lo = report["long"]
        base = curves[f"{lo['method']}/{seeds[0]}"][-1]
        print(
            f"{lo['method']} seed {seeds[0]} at {lo['budget']} runs: {lo['hypervolume']:.4f} "
            f"({100 * (lo['hypervolume'] / base - 1):+.2f}% over {args.budget} runs, "
            f"{lo['hypervolume'] / target:.3f}x Sobol); curve "
            + ", ".join(f"{h:.3f}" for h in lo["curve"])
        )
        print(
            f"union of the {lo['restarts']} restarts at {args.budget} runs each: "
            f"{lo['union_of_restarts']:.4f} ({100 * (lo['union_of_restarts'] / base - 1):+.2f}% "
            f"over seed {seeds[0]} alone)"
        )
        j = lo["jitter"]
        print(
            f"jitter at the median front point ({j['point'][0]:.6g}, {j['point'][1]:.6g}) moved "
            f"{j['n']} times by {j['step']:g} of every axis: updates {100 * j['x_spread']:.2f}% "
            f"(std/mean; {j['x_range'][0]:.6g}-{j['x_range'][1]:.6g}), MAE "
            f"{100 * j['y_spread']:.3f}% ({j['y_range'][0]:.6g}-{j['y_range'][1]:.6g})"
        )
        h, h0 = lo["held_out"], report["held_out"][lo["method"]]
        print(
            f"  10x front on unseen seeds: seed-mean {h['held_out_hypervolume']:.4f} = "
            f"{h['held_out_mean']:.3f} of its hypervolume, worst single seed "
            f"{h['held_out_worst_seed']:.3f}; "
            f"{100 * (h['held_out_hypervolume'] / h0['held_out_hypervolume'] - 1):+.2f}% over "
            f"the {args.budget}-run front's {h0['held_out_hypervolume']:.4f}"
        )


if __name__ == "__main__":
    sys.exit(main())
