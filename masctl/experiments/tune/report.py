"""Hard re-simulation and outputs of `masctl tune`: ``tuned.json``, ``history.csv`` and
``tuning.png`` (docs/tuning.md, "Outputs").

The reported model is always the hard trigger: the start point and every result are
re-simulated on the held-out ``[evaluate]`` seeds in one batch.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from masctl.analysis import plots
from masctl.analysis.pareto import hypervolume
from masctl.base.atomic import atomic_write
from masctl.base.jsonutil import dumps, json_list
from masctl.experiments.tune import checkpoint
from masctl.experiments.tune.optimise import TuneRun, optimise
from masctl.experiments.tune.smoothed import select
from masctl.experiments.tune.spec import TuneError, TuneSpec
from masctl.files.results import read_front, write_records
from masctl.files.store import names
from masctl.files.store.lock import held
from masctl.model.metrics import METRIC_NAMES


def evaluate(
    spec: TuneSpec, points: Sequence[Mapping[str, float]], simulate: Callable | None = None
) -> list[dict]:
    """Re-simulate each parameter point with the hard trigger on the held-out seeds (one batch
    per held-out network, through ``simulate``: `masctl.engine.points.simulate_points` by
    default); per agent the mean and standard deviation over the seeds (and networks) that did
    not diverge."""
    from masctl.engine.points import point_major, simulate_points

    given = {name: np.asarray([float(pt[name]) for pt in points]) for name in spec.names}
    parts = [
        (simulate or simulate_points)(
            scenario, given, spec.eval_seeds, params=spec.base, x64=spec.x64
        )
        for scenario in spec.evaluation()  # one batch per held-out network (one without)
    ]
    E, K = len(spec.eval_seeds) * len(parts), len(points)
    # point-major over the networks, then the seeds: point i's runs are rows i*E .. (i+1)*E - 1
    metrics = {name: point_major([p[name] for p in parts], K) for name in parts[0]}
    summaries = []
    for i in range(len(points)):
        rows = slice(i * E, (i + 1) * E)
        summary = {
            "seeds": list(spec.eval_seeds),
            **({"networks": len(parts)} if spec.networks else {}),
            "diverged": int(np.sum(metrics["diverged"][rows])),
        }
        for name in METRIC_NAMES:
            values = metrics[name][rows]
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


def tune(
    spec: TuneSpec,
    out_dir,
    front_dir=None,
    progress: bool = True,
    resume: bool = False,
    force: bool = False,
    max_steps: int | None = None,
    dask: Any = None,
    security: Any = None,
) -> dict | None:
    """Optimise, select each lambda's result on the tuning seeds, re-simulate start and results
    with the hard trigger on the held-out seeds; write DIR/tuned.json, DIR/history.csv, then
    DIR/tuning.png. Returns the JSON document (``figure_error`` set if only the figure failed).

    ``DIR/checkpoint.npz`` and ``DIR/history.csv`` are written after every step; ``resume``
    continues from the checkpoint, ``force`` replaces the outputs of a non-empty DIR (refused
    otherwise). ``max_steps`` stops after that many steps of this call and returns None (a hook
    for tests of kill and resume). ``dask`` (and ``security``): run the hard batches (the
    smoothed estimator's, the selection, the re-simulation) on a Dask cluster, as
    `masctl.experiments.sweep.run_sweep` takes it (docs/cluster.md); the relaxed estimator's
    gradient stays in this process."""
    out = Path(out_dir)
    front = None if front_dir is None else _front_points(front_dir)
    if out.exists() and not out.is_dir():
        raise TuneError(f"--out {out}: exists and is not a directory; choose another --out")
    pool = None
    if dask is not None:
        from masctl.experiments.sweep.dask_pool import connect

        pool = connect(dask, security=security)
    simulate = None if pool is None else pool.simulate_points
    try:
        with held(out / checkpoint.LOCK, out, TuneError):
            return _tune(spec, out, front, front_dir, progress, resume, force, max_steps, simulate)
    finally:
        if pool is not None and pool is not dask:
            pool.close()


def _tune(
    spec, out: Path, front, front_dir, progress, resume, force, max_steps, simulate=None
) -> dict | None:
    previous = checkpoint.prepare_directory(out, spec, resume=resume, force=force)

    def on_step(run: TuneRun) -> None:
        checkpoint.save(out / checkpoint.NAME, spec, run)
        write_records(out / names.HISTORY, run.history(spec), digits=8)

    run = optimise(
        spec,
        progress=progress,
        resume=previous,
        max_steps=max_steps,
        on_step=on_step,
        simulate=simulate,
    )
    if not run.finished(spec):
        return None
    write_records(out / names.HISTORY, run.history(spec), digits=8)
    start = {t.name: t.start for t in spec.tuned}
    selected = select(spec, run.iterates, run.last_step(), simulate)
    summaries = evaluate(spec, [start] + [row["parameters"] for row in selected], simulate)
    doc = _document(spec, run, start, selected, summaries, front)
    atomic_write(out / names.TUNED, dumps(doc, indent=2) + "\n")
    try:  # the figure is optional: everything above is written whatever happens here
        _plot(out / "tuning.png", spec, run, summaries, front)
    except Exception as err:  # noqa: BLE001 - any plotting failure is reported, not raised
        doc["figure_error"] = f"{type(err).__name__}: {err}"
    if front is not None:
        doc["front_message"] = (
            f"front: {len(front[0])} points from {Path(front_dir) / names.FRONT_TABLE}"
        )
        other = _front_horizon(front_dir)
        if other is not None and other != spec.eval_scenario.horizon:
            doc["front_message"] += (
                f"; note: that sweep ran T = {other:g} s, this tune's results are re-simulated "
                f"at T = {spec.eval_scenario.horizon:g} s, so the two hypervolumes are not on "
                f"one scale (give --eval-horizon {other:g} to compare them)"
            )
    return doc


def _document(
    spec: TuneSpec,
    run: TuneRun,
    start: dict,
    selected: list[dict],
    summaries: list[dict],
    front: tuple[np.ndarray, np.ndarray] | None,
) -> dict:
    """The content of tuned.json (docs/tuning.md, "Outputs")."""
    start_point = point_of(spec, summaries[0])
    entries = []
    for i, lam in enumerate(spec.lambdas):
        point = point_of(spec, summaries[i + 1])
        entries.append(
            {
                "lambda": lam,
                "parameters": selected[i]["parameters"],
                "metrics": summaries[i + 1],
                "selection": {k: selected[i][k] for k in ("step", "J", "start_J")},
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
    estimator: dict[str, Any]
    if spec.estimator == "smoothed":
        estimator = {
            "pairs": spec.pairs,
            "sigma": spec.sigma,
            "direction_seed": spec.direction_seed,
        }
    else:
        estimator = {
            "temperature": [spec.t_start, spec.t_end, spec.schedule],
            "window": spec.window,
        }
    return {
        "start": {"parameters": start, "metrics": summaries[0]},
        "tuned": entries if spec.lambda_list else entries[0],
        "agents": [a + 1 for a in spec.agents],
        "tuning": {
            "horizon": spec.scenario.horizon,
            "seeds": list(spec.seeds),
            **({"networks": len(spec.networks)} if spec.networks else {}),
            "estimator": spec.estimator,
            **estimator,
            "optimizer": spec.optimizer,
            "learning_rate": spec.learning_rate,
            "steps": spec.steps,
            "steps_done": run.done,
            "bounds": {
                t.name: [t.lower, t.upper, "log" if t.log else "linear"] for t in spec.tuned
            },
        },
        "evaluation": {
            "horizon": spec.eval_scenario.horizon,
            "seeds": list(spec.eval_seeds),
            **({"networks": len(spec.evaluation())} if spec.networks else {}),
            **({"held_out_networks": bool(spec.eval_networks)} if spec.networks else {}),
            "model": "hard trigger",
        },
        "gradient": run.gradient,
        "hypervolume": hv,
        "stopped": run.stopped,
    }


def _front_points(front_dir) -> tuple[np.ndarray, np.ndarray]:
    """(updates, MAE) of ``DIR/front.csv`` (read before the optimisation, so that a bad path
    fails before any work)."""

    path = Path(front_dir) / names.FRONT_TABLE
    try:
        table = read_front(path)
    except OSError as err:
        raise TuneError(f"--front {front_dir}: cannot read {path} ({err.strerror})") from None
    except ValueError as err:
        raise TuneError(f"--front {front_dir}: {err}") from None
    except IndexError:
        raise TuneError(
            f"--front {front_dir}: {path}: a row has fewer cells than the header (a truncated "
            f"file?); write it again with masctl pareto {front_dir}"
        ) from None
    return table.x, table.y


def _front_horizon(front_dir) -> float | None:
    """The horizon of the sweep whose front ``--front`` names (None: no readable sweep.toml)."""
    from masctl.experiments.sweep import load_sweep

    try:
        return float(load_sweep(Path(front_dir) / names.RUN_FILE).scenario.horizon)
    except (OSError, ValueError):
        return None


def _plot(path: Path, spec: TuneSpec, run: TuneRun, summaries, front) -> None:
    paths = {
        lam: (run.triggers[run.recorded[:, i], i], run.mae[run.recorded[:, i], i])
        for i, lam in enumerate(spec.lambdas)
    }
    results = {lam: point_of(spec, summaries[i + 1]) for i, lam in enumerate(spec.lambdas)}
    plots.plot_tuning(
        path,
        paths,
        results,
        point_of(spec, summaries[0]),
        front=front,
        agents=", ".join(str(a + 1) for a in spec.agents),
        title=f"tuning path (lines: {_path_label(spec)}) and hard re-simulation\n"
        f"(held-out seeds, {spec.eval_scenario.horizon:g} s)",
    )


def _path_label(spec: TuneSpec) -> str:
    if spec.estimator == "smoothed":
        return f"smoothed hard model, σ = {spec.sigma:g}, tuning seeds"
    return f"relaxed, T = {spec.t_start:g} → {spec.t_end:g}"


def _hard_J(spec: TuneSpec, point, lam) -> float | None:
    value = point[1] + lam * point[0] / spec.eval_scenario.n_steps
    return float(value) if np.isfinite(value) else None
