"""What a Dask cluster costs: a sweep's runs/s on a local cluster of N workers against the
plain sweep's, on the same sweep in the same process, and the overhead per chunk.

1. **Throughput.** The paper scenario at ``--horizon`` seconds, ``--runs`` runs over a grid of
   c1 in chunks of ``--chunk-size``: `masctl.experiments.sweep.run_sweep` in this process (every
   core one XLA device), then on ``--dask local:N`` (each worker its share of the cores), each after
   one warm-up chunk, so that compilation is excluded; ``--repeats`` alternations, medians. The
   ratio is the cluster's runs/s over the plain sweep's.
2. **Overhead per chunk.** A sweep of ``--tiny-chunks`` chunks that compute almost nothing
   (0.02 s of Euler steps, 2 runs each): the wall time per chunk on the cluster minus the
   plain sweep's, i.e. what a task costs the driver beyond its simulation (submission,
   pickling, scheduling, the result's transfer), with the part file written as locally.

Both paths write the same results.csv; the script checks it.

    python benchmarks/dask_overhead.py            # 2 workers, horizon 5 s, 2048 runs
    python benchmarks/dask_overhead.py --quick    # smoke test (the numbers are not results)
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

SWEEP = """\
[scenario]
horizon = {horizon}

[grid]
c1 = {{ values = {c1} }}

[run]
seeds = {seeds}
"""

TINY = """\
[scenario]
horizon = 0.02
integrator = "euler"

[grid]
c1 = {{ values = {c1} }}

[run]
seeds = 2
"""


def timed_sweep(path: Path, out: Path, chunk_size: int, dask=None) -> tuple[float, int]:
    """Seconds of one sweep into a fresh ``out`` (the merge included) and its runs."""
    from masctl.experiments.sweep import run_sweep

    start = time.perf_counter()
    outcome = run_sweep(path, out, chunk_size=chunk_size, progress=False, dask=dask)
    return time.perf_counter() - start, outcome.runs_run


def write_file(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--horizon", type=float, default=5.0)
    parser.add_argument("--runs", type=int, default=2048)
    parser.add_argument("--chunk-size", type=int, default=256)
    parser.add_argument("--tiny-chunks", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="horizon 0.5 s, 512 runs, 40 tiny")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.quick:
        args.horizon, args.runs, args.tiny_chunks, args.repeats = 0.5, 512, 40, 1

    import masctl

    masctl.configure_cpu()
    from masctl.experiments.sweep.dask_pool import connect

    seeds = 8
    points = max(2 * args.workers * args.chunk_size // seeds, args.runs // seeds)
    c1 = [round(10 + 10 * i / points, 6) for i in range(points)]
    with tempfile.TemporaryDirectory() as tmp, connect(f"local:{args.workers}") as pool:
        root = Path(tmp)
        big = write_file(root, "big.toml", SWEEP.format(horizon=args.horizon, c1=c1, seeds=seeds))
        warm_points = 2 * args.workers * args.chunk_size // seeds  # a chunk for every worker
        warm = write_file(
            root, "warm.toml", SWEEP.format(horizon=args.horizon, c1=c1[:warm_points], seeds=seeds)
        )
        tiny_c1 = [round(10 + i / args.tiny_chunks, 6) for i in range(args.tiny_chunks)]
        tiny = write_file(root, "tiny.toml", TINY.format(c1=tiny_c1))
        for dask in (None, pool):  # compile each path's shapes once (chunks of the same size)
            name = "d" if dask else "l"
            timed_sweep(warm, root / f"warm-{name}", args.chunk_size, dask)
            timed_sweep(tiny, root / f"tinywarm-{name}", 2, dask)
        rates: dict[str, list[float]] = {"plain": [], "dask": []}
        per_chunk: dict[str, list[float]] = {"plain": [], "dask": []}
        for r in range(args.repeats):
            for label, dask in (("plain", None), ("dask", pool)):
                seconds, runs = timed_sweep(big, root / f"{label}-{r}", args.chunk_size, dask)
                rates[label].append(runs / seconds)
                seconds, _ = timed_sweep(tiny, root / f"tiny-{label}-{r}", 2, dask)
                per_chunk[label].append(seconds / args.tiny_chunks)
            same = (root / f"plain-{r}" / "results.csv").read_bytes() == (
                root / f"dask-{r}" / "results.csv"
            ).read_bytes()
            assert same, "the cluster's results.csv differs from the plain sweep's"
    plain, cluster = statistics.median(rates["plain"]), statistics.median(rates["dask"])
    overhead = statistics.median(per_chunk["dask"]) - statistics.median(per_chunk["plain"])
    result = {
        "workers": args.workers,
        "horizon": args.horizon,
        "runs": points * seeds,
        "chunk_size": args.chunk_size,
        "plain_runs_per_second": plain,
        "dask_runs_per_second": cluster,
        "ratio": cluster / plain,
        "tiny_chunk_ms_plain": 1e3 * statistics.median(per_chunk["plain"]),
        "tiny_chunk_ms_dask": 1e3 * statistics.median(per_chunk["dask"]),
        "overhead_ms_per_chunk": 1e3 * overhead,
        "same_results": True,
    }
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"{result['runs']} runs, T = {args.horizon:g} s, chunks of {args.chunk_size}: plain "
        f"{plain:.1f} runs/s, local:{args.workers} {cluster:.1f} runs/s "
        f"(ratio {result['ratio']:.3f}); same results.csv"
    )
    print(
        f"per chunk ({args.tiny_chunks} tiny chunks): plain {result['tiny_chunk_ms_plain']:.1f} "
        f"ms, dask {result['tiny_chunk_ms_dask']:.1f} ms, overhead "
        f"{result['overhead_ms_per_chunk']:.1f} ms"
    )


if __name__ == "__main__":
    main()
