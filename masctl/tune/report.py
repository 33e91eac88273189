"""Hard re-simulation and outputs of `masctl tune`: ``tuned.json``, ``history.csv`` and
``tuning.png`` (docs/tuning.md, "Outputs").

The reported model is always the hard trigger: the start point and every result are
re-simulated on the held-out ``[evaluate]`` seeds in one batch.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from masctl import plots
from masctl.jsonutil import dumps, json_list
from masctl.metrics import METRIC_NAMES
from masctl.pareto import hypervolume
from masctl.results import atomic_write, read_front, write_records
from masctl.tune.optimise import TuneRun, optimise
from masctl.tune.spec import TuneSpec


def evaluate(spec: TuneSpec, points: Sequence[Mapping[str, float]]) -> list[dict]:
    """Re-simulate each parameter point with the hard trigger on the held-out seeds (one batch);
    per agent the mean and standard deviation over the seeds that did not diverge."""
    from masctl.runner import simulate_batch

    E = len(spec.eval_seeds)
    batched = {name: np.repeat([float(pt[name]) for pt in points], E) for name in spec.names}
    seeds = np.tile(spec.eval_seeds, len(points))
    out = simulate_batch(spec.eval_scenario, batched, params=spec.base, seeds=seeds, x64=spec.x64)
    summaries = []
    for i in range(len(points)):
        rows = slice(i * E, (i + 1) * E)
        summary = {
            "seeds": list(spec.eval_seeds),
            "diverged": int(np.sum(out.metrics["diverged"][rows])),
        }
        for name in METRIC_NAMES:
            values = out.metrics[name][rows]
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN: every seed diverged
                summary[name] = {
                    "mean": json_list(np.nanmean(values, axis=0)),
                    "std": json_list(np.nanstd(values, axis=0)),
                }
        summaries.append(summary)
    return summaries


def point_of(spec: TuneSpec, summary: dict) -> tuple[float, float]:
    """(triggers, mae) of the agent set from a hard summary (means over agents and seeds)."""
    agents = list(spec.agents)

    def mean(name):
        vals = [summary[name]["mean"][a] for a in agents]
        return math.nan if any(v is None for v in vals) else float(np.mean(vals))

    return mean("triggers"), mean("mae")


def tune(spec: TuneSpec, out_dir, front_dir=None, progress: bool = True) -> dict:
    """Optimise, re-simulate start and results with the hard trigger, write DIR/tuned.json,
    DIR/history.csv and DIR/tuning.png; returns the JSON document."""
    out = Path(out_dir)
    front = None if front_dir is None else _front_points(front_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = optimise(spec, progress=progress)
    summaries = evaluate(spec, [run.start] + run.best)
    start_point = point_of(spec, summaries[0])
    entries = []
    for i, lam in enumerate(spec.lambdas):
        point = point_of(spec, summaries[i + 1])
        entries.append(
            {
                "lambda": lam,
                "parameters": run.best[i],
                "metrics": summaries[i + 1],
                "relaxed_objective": run.best_J[i],
                "best_step": run.best_step[i],
                "objective": {
                    "start": _hard_J(spec, start_point, lam),
                    "tuned": _hard_J(spec, point, lam),
                },
                "dominates_start": bool(point[0] < start_point[0] and point[1] < start_point[1]),
            }
        )
    tuned_x, tuned_y = zip(*(point_of(spec, s) for s in summaries[1:]))
    hv = {"reference": list(start_point), "tuned": hypervolume(tuned_x, tuned_y, start_point)}
    if front is not None:
        hv["front"] = hypervolume(*front, start_point)
    doc = {
        "start": {"parameters": run.start, "metrics": summaries[0]},
        "tuned": entries if spec.lambda_list else entries[0],
        "agents": [a + 1 for a in spec.agents],
        "tuning": {
            "horizon": spec.scenario.horizon,
            "seeds": list(spec.seeds),
            "optimizer": spec.optimizer,
            "learning_rate": spec.learning_rate,
            "steps": spec.steps,
            "temperature": [spec.t_start, spec.t_end, spec.schedule],
            "bounds": {
                t.name: [t.lower, t.upper, "log" if t.log else "linear"] for t in spec.tuned
            },
        },
        "evaluation": {
            "horizon": spec.eval_scenario.horizon,
            "seeds": list(spec.eval_seeds),
            "model": "hard trigger",
        },
        "gradient": run.gradient,
        "hypervolume": hv,
        "stopped": run.stopped,
    }
    atomic_write(out / "tuned.json", dumps(doc, indent=2) + "\n")
    write_records(out / "history.csv", run.history, digits=8)
    _plot(out / "tuning.png", spec, run, summaries, front)
    if front is not None:
        doc["front_message"] = f"front: {len(front[0])} points from {Path(front_dir) / 'front.csv'}"
    return doc


def _front_points(front_dir) -> tuple[np.ndarray, np.ndarray]:
    """(updates, MAE) of ``DIR/front.csv`` (read before the optimisation, so that a bad path
    fails before any work)."""
    from masctl.tune.spec import TuneError

    path = Path(front_dir) / "front.csv"
    try:
        table = read_front(path)
    except OSError as err:
        raise TuneError(f"--front {front_dir}: cannot read {path} ({err.strerror})") from None
    except ValueError as err:
        raise TuneError(f"--front {front_dir}: {err}") from None
    return table.x, table.y


def _plot(path: Path, spec: TuneSpec, run: TuneRun, summaries, front) -> None:
    paths = {
        lam: (
            [r["triggers"] for r in run.history if r["lambda"] == lam],
            [r["mae"] for r in run.history if r["lambda"] == lam],
        )
        for lam in spec.lambdas
    }
    results = {lam: point_of(spec, summaries[i + 1]) for i, lam in enumerate(spec.lambdas)}
    plots.plot_tuning(
        path,
        paths,
        results,
        point_of(spec, summaries[0]),
        front=front,
        agents=", ".join(str(a + 1) for a in spec.agents),
        title=f"tuning path (relaxed, lines; T = {spec.t_start:g} -> {spec.t_end:g}) and "
        f"hard re-simulation\n(held-out seeds, {spec.eval_scenario.horizon:g} s)",
    )


def _hard_J(spec: TuneSpec, point, lam) -> float | None:
    value = point[1] + lam * point[0] / spec.eval_scenario.n_steps
    return float(value) if np.isfinite(value) else None
