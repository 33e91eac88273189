"""Which agent's sensor fault hurts most? A sensor fault on each agent of
scenarios/ring20_camps.toml in turn, from 5 s, every placement on the same gain points and
seeds, in one compiled program (`masctl.simulate_structures`); the figure shows the network's
mean MAE and its summed updates per faulty agent (docs/studies.md).

    python examples/fault_study.py --out docs/figures/fault_study.png
    python examples/fault_study.py --horizon 2 --points 8 --out /tmp/quick.png   # a smoke run
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def study(horizon: float, points: int, seeds: int) -> dict:
    """Per faulty agent (1-based), the mean over the runs that did not diverge of the
    network's mean MAE and of its summed update count, the spread (min, max) of the MAE, and
    the runs that diverged."""
    import masctl

    base = masctl.load_scenario("scenarios/ring20_camps.toml").replace(horizon=horizon)
    placements = masctl.fault_placements(base, 5.0, kind="sensor")
    k, s = np.meshgrid(np.arange(points), np.arange(seeds), indexing="ij")
    batched = {"c1": np.linspace(10.0, 30.0, points)[k.ravel()]}
    start = time.perf_counter()
    results = masctl.simulate_structures(placements, batched, seeds=s.ravel())
    seconds = time.perf_counter() - start
    mae = np.stack([r.metrics["mae"].mean(axis=1) for r in results])  # (agents, runs), NaN:
    updates = np.stack([r.metrics["triggers"].sum(axis=1) for r in results])  # diverged
    return {
        "horizon": horizon,
        "runs_per_placement": points * seeds,
        "seconds": seconds,
        "mae": np.nanmean(mae, axis=1).tolist(),
        "mae_min": np.nanmin(mae, axis=1).tolist(),
        "mae_max": np.nanmax(mae, axis=1).tolist(),
        "updates": np.nanmean(updates, axis=1).tolist(),
        "diverged": [int(r.diverged.sum()) for r in results],
    }


def figure(out: dict, path: str) -> None:
    from masctl.analysis.plots.canvas import DPI, new_figure

    fig = new_figure(figsize=(8.0, 4.2))
    ax_mae, ax_up = fig.subplots(1, 2)
    agents = np.arange(1, len(out["mae"]) + 1)
    low = np.asarray(out["mae"]) - np.asarray(out["mae_min"])
    high = np.asarray(out["mae_max"]) - np.asarray(out["mae"])
    ax_mae.bar(agents, out["mae"], yerr=[low, high], color="tab:blue", capsize=2)
    ax_mae.set(xlabel="agent with the sensor fault", ylabel="network's mean MAE")
    ax_up.bar(agents, out["updates"], color="tab:orange")
    for agent, count in zip(agents, out["diverged"]):
        if count:
            ax_mae.annotate(f"{count}\ndiverged", (agent, out["mae_max"][agent - 1]), ha="center",
                            va="bottom", fontsize=7)  # fmt: skip
    ax_up.set(xlabel="agent with the sensor fault", ylabel="network's updates (sum)")
    for ax in (ax_mae, ax_up):
        ax.set_xticks(agents[::2])
    fig.suptitle(
        f"ring20_camps, sensor fault (Γ = 0.34, ϕ = 0.28 sin t) from 5 s, T = "
        f"{out['horizon']:g} s, {out['runs_per_placement']} runs per placement"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=30.0)
    parser.add_argument("--points", type=int, default=16, help="values of c1 in [10, 30]")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--out", default="docs/figures/fault_study.png")
    args = parser.parse_args()
    import masctl

    masctl.configure_cpu()
    out = study(args.horizon, args.points, args.seeds)
    figure(out, args.out)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
