"""Re-create the paper's Section 4 (Table 2 and Figures 1, 3-18) with our reading of the model.

`reproduce(out_dir)` runs the paper scenario under the three trigger mechanisms (FT, RT, ST) and
ST without the disturbance observer, over K noise seeds each, and writes, into ``out_dir``:

* ``table2.csv``: one row per design and follower: updates, MAE and ``mae_true``, mean and
  standard deviation over the seeds, inter-event times, and for follower 1 the paper's reported
  values (docs/model.md §6, unchanged) and our relative difference to them;
* ``table2_ratios.csv``: the paper's headline ratios as it states them, as they follow from its
  own Table 2, and as we measure them (ratio of the seed means, and mean ± std of the per-seed
  paired ratios: runs with the same seed share their noise);
* ``table2.md``: the same tables in Markdown (follower 1, every follower, ratios);
* ``metrics.json``: every run's per-agent metrics, the scenario and the seeds;
* ``fig01_*.png`` ... ``fig18_*.png``: the paper's figures (see `FIGURES`).

Trajectories are recorded for seed 0 only (one extra batch of the four designs).
"""

from __future__ import annotations

import csv
import json
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masctl.jsonutil import json_list

#: The paper's Table 2 (follower 1) and its no-observer MAE (docs/model.md §6). ``None``: not reported.
PAPER_TABLE2: dict[str, dict[str, float | int | None]] = {
    "FT": {"updates": 1295, "mae": 0.012613},
    "RT": {"updates": 2339, "mae": 0.012056},
    "ST": {"updates": 1407, "mae": 0.011986},
    "ST-no-observer": {"updates": None, "mae": 0.014141},
}


@dataclass(frozen=True)
class Design:
    """One simulated design: trigger level H (0 = FT, inf = RT) and observer on/off."""

    name: str
    label: str
    H: float
    observer: float


DESIGNS = (
    Design("FT", "FT (fixed threshold, H = 0)", 0.0, 1.0),
    Design("RT", "RT (relative threshold, H = inf)", math.inf, 1.0),
    Design("ST", "ST (switching threshold, H = 0.6)", 0.6, 1.0),
    Design("ST-no-observer", "ST without observer", 0.6, 0.0),
)


@dataclass(frozen=True)
class Ratio:
    """A relative improvement ``100 (ref - new) / ref`` [%] of ``metric`` of follower 1."""

    key: str
    claim: str
    metric: str
    new: str
    ref: str
    paper_stated: float | None
    source: str


#: The three headline ratios (docs/model.md §6 reading: Section 4 and Table 2) and the abstract's
#: wording, which swaps FT and RT (and so contradicts the paper's own table).
RATIOS = (
    Ratio(
        "st_vs_rt_updates",
        "ST vs RT: fewer updates",
        "updates",
        "ST",
        "RT",
        39.8,
        "Section 4 / Table 2",
    ),
    Ratio("st_vs_ft_mae", "ST vs FT: lower MAE", "mae", "ST", "FT", 5.0, "Section 4 / Table 2"),
    Ratio(
        "observer_vs_none_mae",
        "observer vs none (ST): lower MAE",
        "mae",
        "ST",
        "ST-no-observer",
        15.2,
        "Section 4 / abstract",
    ),
    Ratio(
        "abstract_st_vs_ft_updates",
        "abstract's wording: ST vs FT, fewer updates",
        "updates",
        "ST",
        "FT",
        39.8,
        "abstract / contributions (names swapped)",
    ),
    Ratio(
        "abstract_st_vs_rt_mae",
        "abstract's wording: ST vs RT, lower MAE",
        "mae",
        "ST",
        "RT",
        5.0,
        "abstract / contributions (names swapped)",
    ),
)

#: Output files besides the figures.
TABLE_FILES = ("table2.csv", "table2_ratios.csv", "table2.md", "metrics.json")

#: Figure files, in the paper's numbering (Fig. 2, the block diagram, has no simulation
#: counterpart).
FIGURES = (
    "fig01_topology_example.png",
    "fig03_topology_paper.png",
    "fig04_outputs.png",
    "fig05_tracking_errors.png",
    "fig06_observer.png",
    "fig07_control_follower1.png",
    "fig08_control_follower2.png",
    "fig09_control_follower3.png",
    "fig10_control_follower4.png",
    "fig11_inter_event_follower1.png",
    "fig12_inter_event_follower2.png",
    "fig13_inter_event_follower3.png",
    "fig14_inter_event_follower4.png",
    "fig15_inter_event_follower1_RT.png",
    "fig16_inter_event_follower1_FT.png",
    "fig17_tau11_mechanisms.png",
    "fig18_tau11_observer.png",
)

#: Signals recorded (every step) for the seed-0 trajectories.
TRAJECTORY_SIGNALS = (
    "y",
    "y_measured",
    "target",
    "y_d",
    "tau1",
    "w",
    "v",
    "triggered",
    "D_hat",
    "D_true",
)

METRICS = ("updates", "mae", "mae_true", "min_inter_event", "mean_inter_event")


def reproduce(
    out_dir, seeds: int = 8, horizon: float | None = None, progress: bool = True, x64: bool = False
) -> dict[str, Any]:
    """Reproduce the paper's Table 2 and Figures 1, 3-18 into ``out_dir``; return a summary.

    Arguments:
        out_dir: folder for the tables and figures (created if missing).
        seeds: noise seeds per design (seeds 0 .. seeds-1; the same seeds for every design, so
            designs are compared on the same disturbance draws).
        horizon: simulated time [s]; default the paper scenario's 30 s (shorter only for tests:
            the fault onsets at 10 s / 15 s and the switch at 19 s need the full horizon).
        progress: draw progress bars on stderr.
        x64: simulate in float64.

    Returns a dict with ``out_dir``, ``files`` (every path written), ``rows`` (the
    ``table2.csv`` rows as dicts), ``ratios`` (the ``table2_ratios.csv`` rows), ``metrics``
    (design -> metric -> ``(seeds, M)`` array), ``scenario`` (its description), ``seeds``,
    ``trajectory_check`` (largest difference between the seed-0 metrics of the trajectory batch
    and of the metrics batch; 0 when batching does not change results) and ``wall_s``.
    """
    from masctl.progress import Progress
    from masctl.runner import simulate_batch
    from masctl.scenario import paper_scenario

    seeds = int(seeds)
    if seeds < 1:
        raise ValueError(f"seeds = {seeds}: need at least one seed")
    start = _time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario = paper_scenario() if horizon is None else paper_scenario(horizon=float(horizon))
    base = scenario.default_params()
    seed_list = np.arange(seeds)

    metrics: dict[str, dict[str, np.ndarray]] = {}
    total = len(DESIGNS) * seeds + len(DESIGNS)
    with Progress(total, "runs", label="simulate ", enabled=progress) as bar:
        for design in DESIGNS:
            bar.update(0, extra=design.name)
            res = simulate_batch(
                scenario,
                {"H": np.full(seeds, design.H), "observer": np.full(seeds, design.observer)},
                params=base,
                seeds=seed_list,
                x64=x64,
            )
            metrics[design.name] = _metrics_of(res.metrics)
            bar.update(seeds, extra=design.name)
        bar.update(0, extra="trajectories (seed 0)")
        traj = simulate_batch(
            scenario,
            {
                "H": np.array([d.H for d in DESIGNS]),
                "observer": np.array([d.observer for d in DESIGNS]),
            },
            params=base,
            seeds=0,
            x64=x64,
            record=TRAJECTORY_SIGNALS,
        )
        bar.update(len(DESIGNS), extra="done")
    check = _trajectory_check(metrics, _metrics_of(traj.metrics))

    rows = table_rows(metrics, seeds)
    ratios = ratio_rows(metrics)
    files = [
        write_csv(out / "table2.csv", rows),
        write_csv(out / "table2_ratios.csv", ratios),
        _write_text(out / "table2.md", markdown(rows, ratios, scenario, seeds)),
        _write_text(
            out / "metrics.json",
            json.dumps(_metrics_json(metrics, scenario, seeds), indent=1) + "\n",
        ),
    ]
    with Progress(len(FIGURES), "figures", label="plot     ", enabled=progress) as bar:
        for path in figures(out, scenario, traj, metrics, bar.update):
            files.append(path)
    return {
        "out_dir": out,
        "files": files,
        "rows": rows,
        "ratios": ratios,
        "metrics": metrics,
        "scenario": scenario.describe(),
        "seeds": seeds,
        "trajectory_check": check,
        "wall_s": _time.perf_counter() - start,
    }


# ---------------------------------------------------------------------------------------------
# tables


def _metrics_of(batch_metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {
        name: np.asarray(batch_metrics[src], dtype=np.float64)
        for name, src in (
            ("updates", "triggers"),
            ("mae", "mae"),
            ("mae_true", "mae_true"),
            ("min_inter_event", "min_inter_event"),
            ("mean_inter_event", "mean_inter_event"),
        )
    }
    out["diverged"] = np.asarray(batch_metrics["diverged"], dtype=bool)
    return out


def _trajectory_check(metrics, traj_metrics) -> float:
    worst = 0.0
    for d, design in enumerate(DESIGNS):
        for name in ("updates", "mae"):
            a, b = metrics[design.name][name][0], traj_metrics[name][d]
            scale = np.maximum(np.abs(a), 1e-12)
            diff = np.nanmax(np.abs(a - b) / scale) if np.isfinite(a).any() else 0.0
            worst = max(worst, float(diff))
    return worst


def _stats(values: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation over the runs that did not diverge."""
    v = values[ok]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def _rel(ours: float, paper) -> float | None:
    if paper is None or not math.isfinite(ours):
        return None
    return 100.0 * (ours - float(paper)) / float(paper)


def table_rows(metrics: dict[str, dict[str, np.ndarray]], seeds: int) -> list[dict[str, Any]]:
    """One row per design and follower (the ``table2.csv`` rows)."""
    rows = []
    for design in DESIGNS:
        m = metrics[design.name]
        ok = ~m["diverged"]
        n_agents = m["mae"].shape[1]
        for i in range(n_agents):
            row: dict[str, Any] = {
                "design": design.name,
                "follower": i + 1,
                "seeds": seeds,
                "diverged_runs": int((~ok).sum()),
            }
            for name in METRICS:
                mean, std = _stats(m[name][:, i], ok)
                row[f"{name}_mean"], row[f"{name}_std"] = mean, std
            paper = PAPER_TABLE2.get(design.name, {}) if i == 0 else {}
            row["paper_updates"] = paper.get("updates")
            row["paper_mae"] = paper.get("mae")
            row["updates_rel_diff_pct"] = _rel(row["updates_mean"], paper.get("updates"))
            row["mae_rel_diff_pct"] = _rel(row["mae_mean"], paper.get("mae"))
            rows.append(row)
    return rows


def _improvement(new: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return 100.0 * (ref - new) / ref


def ratio_rows(metrics: dict[str, dict[str, np.ndarray]]) -> list[dict[str, Any]]:
    """The headline ratios (`RATIOS`) of follower 1: stated, from the paper's table, ours."""
    rows = []
    for r in RATIOS:
        new, ref = metrics[r.new], metrics[r.ref]
        ok = ~(new["diverged"] | ref["diverged"])
        a, b = new[r.metric][ok, 0], ref[r.metric][ok, 0]
        p_new, p_ref = PAPER_TABLE2[r.new][r.metric], PAPER_TABLE2[r.ref][r.metric]
        from_table = (
            float(_improvement(np.float64(p_new), np.float64(p_ref)))
            if p_new is not None and p_ref is not None
            else None
        )
        ours = float(_improvement(a.mean(), b.mean())) if a.size else math.nan
        per_seed = _improvement(a, b)
        rows.append(
            {
                "ratio": r.key,
                "claim": r.claim,
                "source": r.source,
                "paper_stated_pct": r.paper_stated,
                "from_paper_table2_pct": from_table,
                "ours_pct": ours,
                "ours_per_seed_mean_pct": float(per_seed.mean()) if a.size else math.nan,
                "ours_per_seed_std_pct": (float(per_seed.std(ddof=1)) if a.size > 1 else 0.0),
                "same_direction_as_paper": (
                    bool(np.sign(ours) == np.sign(r.paper_stated)) if math.isfinite(ours) else None
                ),
            }
        )
    return rows


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    """Rows of dicts (same keys) as CSV; None -> empty cell, floats in full precision."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(rows[0]))
        for row in rows:
            writer.writerow([_csv_value(v) for v in row.values()])
    return path


def _write_text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _pm(mean: float, std: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _pct(v: float | None) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:+.1f}%"


def _md_table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines)


def markdown(rows, ratios, scenario, seeds: int) -> str:
    """``table2.md``: follower 1 beside the paper, every follower, the headline ratios."""
    label = {d.name: d.label for d in DESIGNS}
    setup = (
        f"{seeds} noise seed{'s' if seeds > 1 else ''} per design (0..{seeds - 1}), "
        f"T = {scenario.horizon:g} s, dt = {scenario.dt:g} s, {scenario.integrator}, "
        f"noise amplitude {scenario.noise_amplitude:g}; mean ± sample std over seeds; "
        f"Δ = (ours − paper) / paper."
    )
    first = [r for r in rows if r["follower"] == 1]
    body = []
    for r in first:
        paper_u = "—" if r["paper_updates"] is None else str(r["paper_updates"])
        body.append(
            [
                label[r["design"]],
                _pm(r["updates_mean"], r["updates_std"], 1),
                paper_u,
                _pct(r["updates_rel_diff_pct"]),
                _pm(r["mae_mean"], r["mae_std"], 6),
                str(r["paper_mae"]),
                _pct(r["mae_rel_diff_pct"]),
                _pm(r["mae_true_mean"], r["mae_true_std"], 6),
            ]
        )
    diverged = sum(r["diverged_runs"] for r in first)
    parts = [
        "# Table 2: follower 1, ours beside the paper",
        "",
        setup,
        "",
        _md_table(
            [
                "design",
                "updates (ours)",
                "updates (paper)",
                "Δ updates",
                "MAE (ours)",
                "MAE (paper)",
                "Δ MAE",
                "mae_true (ours; not in the paper)",
            ],
            body,
        ),
        "",
        f"Diverged runs: {diverged} (excluded from the statistics)."
        if diverged
        else "No run diverged.",
        "",
        "## Every follower",
        "",
    ]
    body = []
    for r in rows:
        body.append(
            [
                label[r["design"]],
                str(r["follower"]),
                _pm(r["updates_mean"], r["updates_std"], 1),
                _pm(r["mae_mean"], r["mae_std"], 6),
                _pm(r["mae_true_mean"], r["mae_true_std"], 6),
                _pm(r["min_inter_event_mean"], r["min_inter_event_std"], 4),
                _pm(r["mean_inter_event_mean"], r["mean_inter_event_std"], 4),
            ]
        )
    parts += [
        _md_table(
            [
                "design",
                "follower",
                "updates",
                "MAE",
                "mae_true",
                "min inter-event [s]",
                "mean inter-event [s]",
            ],
            body,
        ),
        "",
    ]
    parts += [
        "## Headline ratios (follower 1)",
        "",
        'Improvement = 100 (reference − ST) / reference. "ours" uses the seed means; '
        '"per seed" is the mean ± std of the paired per-seed ratios.',
        "",
    ]
    body = []
    for r in ratios:
        body.append(
            [
                r["claim"],
                r["source"],
                f"{r['paper_stated_pct']}%",
                _pct(r["from_paper_table2_pct"]),
                _pct(r["ours_pct"]),
                _pm(r["ours_per_seed_mean_pct"], r["ours_per_seed_std_pct"], 1) + "%",
                {True: "yes", False: "no", None: "n/a"}[r["same_direction_as_paper"]],
            ]
        )
    parts += [
        _md_table(
            [
                "claim",
                "where",
                "paper states",
                "from paper's Table 2",
                "ours (seed means)",
                "ours (per seed)",
                "same sign",
            ],
            body,
        ),
        "",
    ]
    return "\n".join(parts)


def _metrics_json(metrics, scenario, seeds: int) -> dict:
    def clean(a):
        return [json_list(row) for row in np.asarray(a)]

    return {
        "scenario": scenario.describe(),
        "seeds": list(range(seeds)),
        "designs": {
            d.name: {
                "H": None if math.isinf(d.H) else d.H,
                "observer": d.observer,
                "label": d.label,
            }
            for d in DESIGNS
        },
        "paper_table2": PAPER_TABLE2,
        "metrics": {
            name: {k: (clean(v) if k != "diverged" else v.tolist()) for k, v in m.items()}
            for name, m in metrics.items()
        },
        "note": "metrics[design][metric][seed][agent]; agents 1-based in order",
    }


# ---------------------------------------------------------------------------------------------
# figures


def figures(out: Path, scenario, traj, metrics, tick=lambda n=1: None) -> list[Path]:
    """Write `FIGURES` from the seed-0 trajectory batch (designs in `DESIGNS` order)."""
    from masctl import plots
    from masctl.topology import figure1_example

    index = {d.name: k for k, d in enumerate(DESIGNS)}
    time = traj.time
    tr = traj.trajectory

    def sig(name, design):
        if name == "target":  # κ_i y_d is the same in every run: take the first run's
            return np.asarray(tr[name][:, 0])
        return np.asarray(tr[name][:, index[design]])

    def upd(design, agent):
        return int(metrics[design]["updates"][0, agent])

    dt, M = scenario.dt, scenario.n_agents
    T = scenario.horizon
    paths = []

    def add(path):
        paths.append(path)
        tick(1)

    A, lw = figure1_example()
    add(
        plots.plot_topologies(
            [("paper Figure 1 example", A, lw)],
            out / FIGURES[0],
            title="Fig. 1: hierarchical decomposition (the paper's example)",
        )
    )
    add(
        plots.plot_topologies(
            plots.topology_panels(scenario),
            out / FIGURES[1],
            title="Fig. 3: paper scenario before and after the topology switch",
        )
    )
    tag = "ST, seed 0"
    add(
        plots.plot_outputs(
            time,
            sig("y", "ST"),
            sig("target", "ST"),
            scenario,
            out / FIGURES[2],
            y_d=sig("y_d", "ST")[:, 0],
            y_measured=sig("y_measured", "ST"),
            title=f"Fig. 4: outputs of all followers against $\\pm y_d$ ({tag})",
        )
    )
    add(
        plots.plot_tracking_errors(
            time,
            sig("tau1", "ST"),
            scenario,
            out / FIGURES[3],
            title=f"Fig. 5: tracking errors $\\tau_{{i,1}}$ ({tag})",
        )
    )
    add(
        plots.plot_observer(
            time,
            sig("D_hat", "ST"),
            sig("D_true", "ST"),
            scenario,
            out / FIGURES[4],
            title=f"Fig. 6: observer estimate $\\hat D_{{i,k}}$ vs true lumped "
            f"disturbance $D_{{i,k}}$ ({tag})",
        )
    )
    for i in range(M):
        add(
            plots.plot_control(
                time,
                sig("w", "ST")[:, i],
                sig("v", "ST")[:, i],
                scenario,
                out / FIGURES[5 + i],
                agent=i,
                title=f"Fig. {7 + i}: follower {i + 1}, continuous law "
                f"$w_{i + 1}$ and held input $v_{i + 1}$ ({tag})",
            )
        )
    for i in range(M):
        add(
            plots.plot_inter_event(
                sig("triggered", "ST")[:, i],
                dt,
                scenario,
                out / FIGURES[9 + i],
                agent=i,
                updates=upd("ST", i),
                title=f"Fig. {11 + i}: follower {i + 1}, inter-event times "
                f"under ST ({upd('ST', i)} updates, seed 0)",
            )
        )
    for k, design in enumerate(("RT", "FT")):
        add(
            plots.plot_inter_event(
                sig("triggered", design)[:, 0],
                dt,
                scenario,
                out / FIGURES[13 + k],
                agent=0,
                updates=upd(design, 0),
                color=plots.AGENT_COLORS[1 + k],
                title=f"Fig. {15 + k}: follower 1, inter-event times under "
                f"{design} ({upd(design, 0)} updates, seed 0)",
            )
        )
    zoom = (24.0, 27.0) if T >= 27.0 else None

    def mae(design):
        return float(metrics[design]["mae"][0, 0])

    curves = {f"{d} (MAE {mae(d):.6f})": sig("tau1", d)[:, 0] for d in ("ST", "FT", "RT")}
    add(
        plots.plot_compare(
            time,
            curves,
            scenario,
            out / FIGURES[15],
            title="Fig. 17: $\\tau_{1,1}$ under the three trigger mechanisms (seed 0)",
            ylabel="$\\tau_{1,1}$ [-]",
            difference=True,
        )
    )
    curves = {
        f"with observer (MAE {mae('ST'):.6f})": sig("tau1", "ST")[:, 0],
        f"without observer (MAE {mae('ST-no-observer'):.6f})": sig("tau1", "ST-no-observer")[:, 0],
    }
    add(
        plots.plot_compare(
            time,
            curves,
            scenario,
            out / FIGURES[16],
            title="Fig. 18: $\\tau_{1,1}$ with and without the disturbance observer (ST, seed 0)",
            ylabel="$\\tau_{1,1}$ [-]",
            zoom=zoom,
        )
    )
    return paths
