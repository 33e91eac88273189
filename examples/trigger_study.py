"""ST against Girard's dynamic trigger across random signed networks: each trigger's design of
sweeps/mechanisms_front.toml (ST over its thresholds, the dynamic trigger over (beta, theta)) on
every network of a family (`masctl.network_family`: random signed 20-agent trees in two camps,
the faults and initial state of scenarios/ring20_camps.toml), one seed, in one compiled program
(`masctl.simulate_structures`). The figure shows, per trigger, each design point's mean over
the networks (updates per agent, MAE) with the networks' spread, and marks the point whose
worst network is best (docs/studies.md).

    python examples/trigger_study.py --out docs/figures/trigger_study.png
    python examples/trigger_study.py --networks 4 --horizon 1 --out /tmp/quick.png   # a smoke run
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np

#: Each trigger's design: the parameters it sets, and the grid of its own thresholds.
DESIGNS = {
    "ST": ({"mechanism": 0.0, "H": 0.6}, {"varpi1": [0.02, 0.04, 0.08, 0.16],
                                          "varpi2": [0.075, 0.15, 0.3, 0.6]}),
    "dynamic": ({"mechanism": 2.0}, {"trigger_beta": [1.0, 10.0, 100.0],
                                     "trigger_theta": [0.002, 0.01, 0.05, 0.25]}),
}  # fmt: skip


def design_points(base) -> tuple[dict[str, np.ndarray], list[str], list[dict]]:
    """The batched parameters of every design point (the base's defaults elsewhere), each
    point's trigger and its own values."""
    defaults = base.default_params()
    rows, labels, values = [], [], []
    for trigger, (fixed, grid) in DESIGNS.items():
        for combo in itertools.product(*grid.values()):
            own = dict(zip(grid, combo))
            rows.append({**fixed, **own})
            labels.append(trigger)
            values.append(own)
    names = sorted({name for row in rows for name in row})
    batched = {
        name: np.asarray([row.get(name, np.mean(defaults[name])) for row in rows]) for name in names
    }
    return batched, labels, values


def study(n_networks: int, horizon: float) -> dict:
    import masctl

    base = masctl.load_scenario("scenarios/ring20_camps.toml").replace(horizon=horizon)
    camps = [list(range(1, 11)), list(range(11, 21))]
    family = masctl.network_family(base, n_networks, seed=0, camps=camps)
    batched, labels, values = design_points(base)
    start = time.perf_counter()
    results = masctl.simulate_structures(family, batched, seeds=0)
    seconds = time.perf_counter() - start
    mae = np.stack([r.metrics["mae"].mean(axis=1) for r in results])  # (networks, points)
    updates = np.stack([r.metrics["triggers"].mean(axis=1) for r in results])
    diverged = np.stack([r.diverged for r in results])
    worst = np.where(diverged, np.inf, mae).max(axis=0)  # a diverged network is the worst
    points = []
    for k, (trigger, own) in enumerate(zip(labels, values)):
        ok = ~diverged[:, k]
        points.append(
            {
                "trigger": trigger,
                **own,
                "mae_mean": float(mae[ok, k].mean()) if ok.any() else None,
                "mae_min": float(mae[ok, k].min()) if ok.any() else None,
                "mae_max": float(mae[ok, k].max()) if ok.any() else None,
                "updates_mean": float(updates[ok, k].mean()) if ok.any() else None,
                "diverged_networks": int(diverged[:, k].sum()),
                "worst_mae": float(worst[k]),
            }
        )
    robust = {
        trigger: min((p for p in points if p["trigger"] == trigger), key=lambda p: p["worst_mae"])
        for trigger in DESIGNS
    }
    return {
        "networks": n_networks,
        "horizon": horizon,
        "runs": int(mae.size),
        "seconds": seconds,
        "points": points,
        "robust": robust,
    }


def figure(out: dict, path: str) -> None:
    from masctl.analysis.plots.canvas import DPI, new_figure

    fig = new_figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    for trigger, color in zip(DESIGNS, ("tab:blue", "tab:red")):
        pts = [p for p in out["points"] if p["trigger"] == trigger and p["mae_mean"] is not None]
        x = np.asarray([p["updates_mean"] for p in pts])
        y = np.asarray([p["mae_mean"] for p in pts])
        low = y - np.asarray([p["mae_min"] for p in pts])
        high = np.asarray([p["mae_max"] for p in pts]) - y
        ax.errorbar(x, y, yerr=[low, high], fmt="o", color=color, ms=4, capsize=2, alpha=0.8,
                    label=f"{trigger}: mean over the networks, bars: least to largest")  # fmt: skip
        best = out["robust"][trigger]
        ax.plot(best["updates_mean"], best["mae_mean"], "*", color=color, ms=14, mec="black",
                label=f"{trigger}: best worst-case network")  # fmt: skip
    ax.set(xlabel="updates per agent", ylabel="MAE (mean over the agents)", yscale="log")
    ax.set_title(
        f"{out['networks']} random signed 20-agent trees in two camps, T = {out['horizon']:g} s, "
        f"1 seed", fontsize=10,
    )  # fmt: skip
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--networks", type=int, default=100)
    parser.add_argument("--horizon", type=float, default=10.0)
    parser.add_argument("--out", default="docs/figures/trigger_study.png")
    args = parser.parse_args()
    import masctl

    masctl.configure_cpu()
    out = study(args.networks, args.horizon)
    figure(out, args.out)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
