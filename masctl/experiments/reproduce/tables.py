"""The tables of `masctl reproduce`: Table 2 beside the paper's, the headline ratios, their
Markdown form and the per-run metrics document (docs/reproduction.md).

``metrics`` maps a design name (`masctl.model.paper.DESIGNS`, and ``periodic-matched`` when a
`masctl.experiments.reproduce.periodic.PeriodicMatch` is given) to its batch metrics, each ``(seeds,
M)`` (``diverged`` ``(seeds,)``). The update count is ``triggers`` in every output, the Markdown
tables included.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from masctl.base.jsonutil import json_list
from masctl.experiments.reproduce.periodic import NAME as PERIODIC_NAME
from masctl.model.metrics import METRIC_NAMES
from masctl.model.paper import DESIGNS, RATIOS, TABLE2


def trajectory_check(metrics, traj_metrics) -> float:
    worst = 0.0
    for d, design in enumerate(DESIGNS):
        for name in ("triggers", "mae"):
            a, b = metrics[design.name][name][0], traj_metrics[name][d]
            scale = np.maximum(np.abs(a), 1e-12)
            diff = np.nanmax(np.abs(a - b) / scale) if np.isfinite(a).any() else 0.0
            worst = max(worst, float(diff))
    return worst


def _stats(values: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation over the runs that did not diverge (the standard
    deviation of one run is undefined: NaN)."""
    v = values[ok]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


def _rel(ours: float, paper) -> float | None:
    if paper is None or not math.isfinite(ours):
        return None
    return 100.0 * (ours - float(paper)) / float(paper)


def _names(periodic) -> list[str]:
    """The rows' designs: the paper's four, then the matched periodic sampling if given."""
    return [d.name for d in DESIGNS] + ([PERIODIC_NAME] if periodic is not None else [])


def _labels(periodic) -> dict[str, str]:
    labels = {d.name: d.label for d in DESIGNS}
    if periodic is not None:
        labels[PERIODIC_NAME] = (
            f"periodic, T_p = {periodic.period * 1e3:g} ms ({periodic.steps} step"
            f"{'s' if periodic.steps > 1 else ''}; MAE closest to ST's)"
        )
    return labels


def table_rows(
    metrics: dict[str, dict[str, np.ndarray]], seeds: int, periodic=None
) -> list[dict[str, Any]]:
    """One row per design and follower (the ``table2.csv`` rows); the last column,
    ``trigger_period``, is the matched periodic sampling's period [s] (empty elsewhere)."""
    rows = []
    for design in _names(periodic):
        m = metrics[design]
        ok = ~m["diverged"]
        n_agents = m["mae"].shape[1]
        for i in range(n_agents):
            row: dict[str, Any] = {
                "design": design,
                "follower": i + 1,
                "seeds": seeds,
                "diverged_runs": int((~ok).sum()),
            }
            for name in METRIC_NAMES:
                mean, std = _stats(m[name][:, i], ok)
                row[f"{name}_mean"], row[f"{name}_std"] = mean, std
            reported = TABLE2.get(design, {}) if i == 0 else {}
            row["paper_triggers"] = reported.get("triggers")
            row["paper_mae"] = reported.get("mae")
            row["triggers_rel_diff_pct"] = _rel(row["triggers_mean"], reported.get("triggers"))
            row["mae_rel_diff_pct"] = _rel(row["mae_mean"], reported.get("mae"))
            row["trigger_period"] = periodic.period if design == PERIODIC_NAME else None
            rows.append(row)
    return rows


def _improvement(new: Any, ref: Any) -> Any:
    return 100.0 * (ref - new) / ref


def ratio_rows(metrics: dict[str, dict[str, np.ndarray]]) -> list[dict[str, Any]]:
    """The headline ratios (`RATIOS`) of follower 1: stated, from the paper's table, ours."""
    rows = []
    for r in RATIOS:
        new, ref = metrics[r.new], metrics[r.ref]
        ok = ~(new["diverged"] | ref["diverged"])
        a, b = new[r.metric][ok, 0], ref[r.metric][ok, 0]
        p_new, p_ref = TABLE2[r.new][r.metric], TABLE2[r.ref][r.metric]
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
                "ours_per_seed_std_pct": (float(per_seed.std(ddof=1)) if a.size > 1 else math.nan),
                "same_direction_as_paper": (
                    bool(np.sign(ours) == np.sign(r.paper_stated))
                    if math.isfinite(ours) and r.paper_stated is not None
                    else None
                ),
            }
        )
    return rows


def _pm(mean: float, std: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "n/a"
    if not math.isfinite(std):  # one seed: no spread to show
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _pct(v: float | None) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:+.1f}%"


def _md_table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines)


def markdown(rows, ratios, scenario, seeds: int, periodic=None) -> str:
    """``table2.md``: follower 1 beside the paper (and the matched periodic sampling), every
    follower, the headline ratios."""
    label = _labels(periodic)
    setup = (
        f"{seeds} noise seed{'s' if seeds > 1 else ''} per design (0..{seeds - 1}), "
        f"T = {scenario.horizon:g} s, dt = {scenario.dt:g} s, {scenario.integrator}, "
        f"noise amplitude {scenario.noise_amplitude:g}; mean ± sample std over seeds; "
        f"Δ = (ours − paper) / paper."
    )
    first = [r for r in rows if r["follower"] == 1]
    body = []
    for r in first:
        paper_u = "—" if r["paper_triggers"] is None else str(r["paper_triggers"])
        body.append(
            [
                label[r["design"]],
                _pm(r["triggers_mean"], r["triggers_std"], 1),
                paper_u,
                _pct(r["triggers_rel_diff_pct"]),
                _pm(r["mae_mean"], r["mae_std"], 6),
                "—" if r["paper_mae"] is None else str(r["paper_mae"]),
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
                "triggers (ours)",
                "triggers (paper)",
                "Δ triggers",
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
        *_periodic_note(periodic, scenario),
        "## Every follower",
        "",
    ]
    body = []
    for r in rows:
        body.append(
            [
                label[r["design"]],
                str(r["follower"]),
                _pm(r["triggers_mean"], r["triggers_std"], 1),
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
                "triggers",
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


def _periodic_note(periodic, scenario) -> list[str]:
    """The Markdown paragraph under the follower-1 table on the matched periodic sampling."""
    if periodic is None:
        return []
    tried = ", ".join(
        f"{k * scenario.dt * 1e3:g} ms: " + ("diverged" if math.isnan(v) else f"{v:.6f}")
        for k, v in periodic.tried.items()
    )
    return [
        f"{PERIODIC_NAME}: periodic sampling (the held input refreshed every T_p, the control "
        f"law unchanged) at the whole-step period whose mean follower-1 MAE is closest to ST's "
        f"({periodic.target:.6f}). It updates exactly ceil(N / k) times over N = "
        f"{scenario.n_steps} steps. Mean follower-1 MAE per period tried: {tried}.",
        "",
    ]


def metrics_json(metrics, scenario, seeds: int, periodic=None) -> dict:
    def clean(a):
        return [json_list(row) for row in np.asarray(a)]

    designs: dict[str, dict[str, Any]] = {
        d.name: {
            "H": None if math.isinf(d.H) else d.H,
            "observer": d.observer,
            "label": d.label,
        }
        for d in DESIGNS
    }
    if periodic is not None:
        designs[PERIODIC_NAME] = {
            "trigger": "periodic",
            "trigger_period": periodic.period,
            "label": _labels(periodic)[PERIODIC_NAME],
            "mae_target": periodic.target,
            "mae_per_period_steps": {str(k): v for k, v in periodic.tried.items()},
        }
    return {
        "scenario": scenario.describe(),
        "seeds": list(range(seeds)),
        "designs": designs,
        "paper_table2": TABLE2,
        "metrics": {
            name: {k: (clean(v) if k != "diverged" else v.tolist()) for k, v in m.items()}
            for name, m in metrics.items()
        },
        "note": "metrics[design][metric][seed][agent]; agents 1-based in order",
    }
