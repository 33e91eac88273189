"""``masctl reproduce``: the paper's Section 4 (Table 2 and Figures 1, 3-18) with our reading
of the model (docs/reproduction.md).

`reproduce(out_dir)` runs the paper scenario under the three trigger mechanisms (FT, RT, ST) and
ST without the disturbance observer (`masctl.model.paper.DESIGNS`), over K noise seeds each, and
writes, into ``out_dir``:

* ``table2.csv``: one row per design and follower: update count (``triggers``), MAE and
  ``mae_true``, mean and standard deviation over the seeds, inter-event times, and for follower
  1 the paper's reported values (unchanged) and our relative difference to them; beside the
  four designs, the rows ``periodic-matched``: the whole-step periodic sampling whose
  follower-1 MAE is closest to ST's (`masctl.experiments.reproduce.periodic`), with its
  ``trigger_period``;
* ``table2_ratios.csv``: the paper's headline ratios as it states them, as they follow from its
  own Table 2, and as we measure them (ratio of the seed means, and mean ± std of the per-seed
  paired ratios: runs with the same seed share their noise);
* ``table2.md``: the same tables in Markdown (follower 1, every follower, ratios);
* ``metrics.json``: every run's per-agent metrics, the scenario and the seeds;
* the paper's figures (`FIGURES`), from the trajectories of seed 0 (one extra batch).
"""

from __future__ import annotations

import time as _time
from pathlib import Path
from typing import Any

import numpy as np

from masctl.base.atomic import atomic_write
from masctl.base.jsonutil import dumps
from masctl.experiments.reproduce.figures import FIGURES, TRAJECTORY_SIGNALS, figures
from masctl.experiments.reproduce.periodic import COARSE_STEPS, NAME, match_periodic
from masctl.experiments.reproduce.tables import (
    markdown,
    metrics_json,
    ratio_rows,
    table_rows,
    trajectory_check,
)
from masctl.files.results import write_records
from masctl.model.paper import DESIGNS

#: Output files besides the figures.
TABLE_FILES = ("table2.csv", "table2_ratios.csv", "table2.md", "metrics.json")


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
    and of the metrics batch; 0 when batching does not change results), ``periodic`` (the
    `masctl.experiments.reproduce.periodic.PeriodicMatch`) and ``wall_s``.
    """
    from masctl.base.progress import Progress
    from masctl.engine.runner import simulate_batch
    from masctl.model.scenario import paper_scenario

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
    total = len(DESIGNS) * seeds + len(DESIGNS) + len(COARSE_STEPS) * seeds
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
            metrics[design.name] = _as_float(res.metrics)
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
        bar.update(len(DESIGNS), extra="periodic sampling matched to ST's MAE")
        st = metrics["ST"]
        target = float(np.mean(st["mae"][~st["diverged"], 0]))
        periodic = match_periodic(scenario, base, seed_list, target, x64=x64)
        metrics[NAME] = periodic.metrics
        bar.update(len(COARSE_STEPS) * seeds, extra="done")
    check = trajectory_check(metrics, _as_float(traj.metrics))

    rows = table_rows(metrics, seeds, periodic)
    ratios = ratio_rows(metrics)
    document = metrics_json(metrics, scenario, seeds, periodic)
    files = [
        write_records(out / "table2.csv", rows),
        write_records(out / "table2_ratios.csv", ratios),
        _write_text(out / "table2.md", markdown(rows, ratios, scenario, seeds, periodic)),
        _write_text(out / "metrics.json", dumps(document, 1) + "\n"),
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
        "periodic": periodic,
        "wall_s": _time.perf_counter() - start,
    }


def _as_float(batch_metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Batch metrics as float64 arrays (``diverged`` as bool)."""
    out = {k: np.asarray(v, dtype=np.float64) for k, v in batch_metrics.items() if k != "diverged"}
    out["diverged"] = np.asarray(batch_metrics["diverged"], dtype=bool)
    return out


def _write_text(path: Path, text: str) -> Path:
    atomic_write(path, text)
    return path


__all__ = ["FIGURES", "TABLE_FILES", "TRAJECTORY_SIGNALS", "reproduce", "figures"]
