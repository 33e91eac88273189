"""Gradient-based gain tuning (issue 4): optax on the relaxed model, reported with the hard one.

The objective of one lambda is ``J = mean over seeds [ mae(agents) + lambda * triggers / N_s ]``
(MAE and update count averaged over the chosen agents), evaluated on the relaxed model
(`masctl.relaxed`: sigmoid trigger and |v| < H switch with temperature T, annealed over the
run). Several lambdas are rows of one batch: the rows are independent, so the gradient of the
summed objective is each row's own gradient and one compiled call tunes the whole front.

Gradients: the loop chatters (the trigger fires every few steps), so the exact derivative of the
30 s relaxed objective explodes (its magnitude grows with the horizon; finite differences agree
with it only at steps < 1e-5, README "Gradient tuning"). ``gradient.window = W > 0`` truncates
backpropagation: the state's gradient is cut every W steps, so each step's error and trigger are
differentiated through at most W steps of the past. The forward pass still runs the whole
horizon, and ``jax.checkpoint`` per block keeps memory flat. ``window = 0`` is the exact
gradient (what the finite-difference test checks).
"""

from __future__ import annotations

import functools
import math
import resource
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from masctl.jsonutil import json_list
from masctl.params import ParameterError, check_value, spec_of
from masctl.scenario import Scenario, scenario_from_mapping
from masctl.noise import seed_keys
from masctl.params import expand_params
from masctl.simulation import simulate_core


class TuneError(ParameterError):
    """A tuning file or option that `masctl tune` does not accept."""


LOG_DOMAINS = ("positive", "unit_open", "nonnegative", "nonnegative_or_inf")
SCHEDULES = ("geometric", "linear", "constant")
REPORTED = ("mae", "mae_true", "triggers", "min_inter_event", "mean_inter_event")


@dataclass(frozen=True)
class Tuned:
    """One tuned parameter: bounds, start value and whether it is optimised as log(value)."""

    name: str
    lower: float
    upper: float
    start: float
    log: bool

    def to_u(self, x):
        return np.log(x) if self.log else np.asarray(x, dtype=np.float64)

    def bounds_u(self) -> tuple[float, float]:
        return float(self.to_u(self.lower)), float(self.to_u(self.upper))


@dataclass(frozen=True)
class TuneSpec:
    """A parsed, validated tuning file (see sweeps/tune_paper.toml for every key)."""

    scenario: Scenario
    eval_scenario: Scenario
    base: dict
    tuned: tuple[Tuned, ...]
    agents: tuple[int, ...]  # 0-based
    lambdas: tuple[float, ...]
    lambda_list: bool
    seeds: tuple[int, ...]
    eval_seeds: tuple[int, ...]
    optimizer: str
    learning_rate: float
    steps: int
    options: dict = field(default_factory=dict)
    clip_norm: float | None = None
    t_start: float = 0.1
    t_end: float = 0.01
    schedule: str = "geometric"
    window: int = 50
    x64: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tuned)

    def temperatures(self) -> np.ndarray:
        """T per optimisation step: geometric or linear from start to end, or constant."""
        k = np.arange(self.steps) / max(self.steps - 1, 1)
        if self.schedule == "constant":
            return np.full(self.steps, self.t_start)
        if self.schedule == "linear":
            return self.t_start + (self.t_end - self.t_start) * k
        return self.t_start * (self.t_end / self.t_start) ** k

    def make_optimizer(self):
        import optax

        opt = getattr(optax, self.optimizer)(learning_rate=self.learning_rate, **self.options)
        if self.clip_norm is not None:
            opt = optax.chain(optax.clip_by_global_norm(self.clip_norm), opt)
        return opt


# --- the tuning file ----------------------------------------------------------------------------

_KEYS = {
    "scenario": None,  # checked by masctl.scenario.scenario_from_mapping
    "parameters": None,  # fixed overrides of the base point, checked by masctl.params
    "objective": {"agents", "lambda", "seeds"},
    "tune": None,  # one sub-table per parameter
    "optimizer": {"name", "learning_rate", "steps", "clip_norm", "options"},
    "temperature": {"start", "end", "schedule"},
    "gradient": {"window", "x64"},
    "evaluate": {"seeds", "horizon"},
}
_TUNE_KEYS = {"lower", "upper", "start", "log"}


def _unknown(keys, allowed, where):
    bad = sorted(set(keys) - set(allowed))
    if bad:
        raise TuneError(
            f"{where}: unknown key(s) {', '.join(map(repr, bad))}; allowed: "
            f"{', '.join(sorted(allowed))}"
        )


def _number(value, where, positive=False, integer=False):
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if integer:
        ok = ok and float(value).is_integer()
    if not ok or (positive and value <= 0):
        kind = "an integer" if integer else "a finite number"
        raise TuneError(f"{where} = {value!r}: allowed: {kind}{' > 0' if positive else ''}")
    return int(value) if integer else float(value)


def _seed_list(value, where) -> tuple[int, ...]:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise TuneError(f"{where}: give at least one seed")
    seeds = tuple(_number(v, where, integer=True) for v in values)
    if any(s < 0 or s >= 2**32 for s in seeds) or len(set(seeds)) != len(seeds):
        raise TuneError(f"{where} = {value!r}: allowed: distinct integers in [0, 2**32)")
    return seeds


def load_spec(path, **overrides) -> TuneSpec:
    """Read and validate a tuning TOML file; ``overrides`` as in `parse_spec`."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TuneError(f"tuning file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise TuneError(f"{path}: not valid TOML: {err}") from None
    return parse_spec(doc, **overrides)


def parse_spec(
    doc: Mapping[str, Any],
    horizon: float | None = None,
    eval_horizon: float | None = None,
    steps: int | None = None,
) -> TuneSpec:
    """Validate a tuning document; ``horizon``, ``eval_horizon``, ``steps`` override the file."""
    _unknown(doc, _KEYS, "tuning file")
    for table in ("objective", "tune", "optimizer", "evaluate"):
        if table not in doc:
            raise TuneError(f"tuning file: missing table [{table}]")
    for table, value in doc.items():
        if not isinstance(value, dict):
            raise TuneError(f"tuning file: {table!r} must be a table [{table}]")
        if _KEYS[table] is not None:
            _unknown(value, _KEYS[table], f"[{table}]")

    scn_table = dict(doc.get("scenario", {}))
    if horizon is not None:
        scn_table["horizon"] = horizon
    scenario = scenario_from_mapping(scn_table)
    ev = doc["evaluate"]
    eval_h = eval_horizon if eval_horizon is not None else ev.get("horizon", scenario.horizon)
    eval_scenario = scenario.replace(horizon=_number(eval_h, "[evaluate] horizon", True))
    M, n = scenario.n_agents, scenario.n_states

    base = scenario.default_params()
    for name, value in doc.get("parameters", {}).items():
        base[name] = check_value(name, value, M, n)

    tuned = []
    if not doc["tune"]:
        raise TuneError("[tune]: give at least one parameter, e.g. [tune.c1] lower = 1, upper = 50")
    for name, table in doc["tune"].items():
        where = f"[tune.{name}]"
        spec = spec_of(name, n)
        if not isinstance(table, dict):
            raise TuneError(f"{where}: must be a table with lower and upper")
        _unknown(table, _TUNE_KEYS, where)
        if "lower" not in table or "upper" not in table:
            raise TuneError(f"{where}: needs both lower and upper bounds")
        lo, hi = (_number(table[k], f"{where} {k}") for k in ("lower", "upper"))
        if not lo < hi:
            raise TuneError(f"{where}: lower = {lo} must be smaller than upper = {hi}")
        for bound in (lo, hi):
            check_value(name, bound, M, n)
        start = table.get("start", base[name])
        start_arr = np.asarray(start, dtype=np.float64)
        if start_arr.ndim and not np.all(start_arr == start_arr.flat[0]):
            raise TuneError(
                f"{where}: its base value {start_arr.tolist()} differs per agent; "
                f"tuning optimises one shared value: give start = a number"
            )
        start = _number(float(start_arr.flat[0]), f"{where} start")
        if not lo <= start <= hi:
            raise TuneError(f"{where}: start value {start} is outside [{lo}, {hi}]")
        log = table.get("log", spec.domain in LOG_DOMAINS and lo > 0)
        if not isinstance(log, bool):
            raise TuneError(f"{where} log = {log!r}: allowed: true, false")
        if log and lo <= 0:
            raise TuneError(f"{where}: log = true needs lower > 0 (got {lo})")
        tuned.append(Tuned(name, lo, hi, start, log))

    obj = doc["objective"]
    agents = obj.get("agents", [1])
    agents = agents if isinstance(agents, list) else [agents]
    if not agents or any(
        not isinstance(a, int) or isinstance(a, bool) or not 1 <= a <= M for a in agents
    ):
        raise TuneError(
            f"[objective] agents = {obj.get('agents')!r}: allowed: agent numbers "
            f"1..{M} (a number or a list)"
        )
    if "lambda" not in obj:
        raise TuneError("[objective]: missing lambda (a number >= 0 or a list of them)")
    lam = obj["lambda"]
    lambdas = tuple(
        _number(v, "[objective] lambda") for v in (lam if isinstance(lam, list) else [lam])
    )
    if not lambdas or any(v < 0 for v in lambdas):
        raise TuneError(
            f"[objective] lambda = {lam!r}: allowed: a number >= 0 or a non-empty list of them"
        )
    seeds = _seed_list(obj.get("seeds", [0]), "[objective] seeds")
    eval_seeds = _seed_list(ev.get("seeds", []), "[evaluate] seeds")
    shared = sorted(set(seeds) & set(eval_seeds))
    if shared:
        raise TuneError(
            f"[evaluate] seeds {shared} are also tuning seeds: the evaluation must "
            f"use held-out seeds"
        )

    op = doc["optimizer"]
    name = op.get("name", "adam")
    _check_optimizer(name)
    lr = _number(op.get("learning_rate", 0.05), "[optimizer] learning_rate", True)
    n_steps = _number(
        op.get("steps", 30) if steps is None else steps, "[optimizer] steps", True, integer=True
    )
    options = op.get("options", {})
    if not isinstance(options, dict):
        raise TuneError("[optimizer] options: must be a table of keyword arguments")
    clip = op.get("clip_norm")
    clip = None if clip is None else _number(clip, "[optimizer] clip_norm", True)

    temp = doc.get("temperature", {})
    t0 = _number(temp.get("start", 0.1), "[temperature] start", True)
    t1 = _number(temp.get("end", t0), "[temperature] end", True)
    schedule = temp.get("schedule", "geometric")
    if schedule not in SCHEDULES:
        raise TuneError(f"[temperature] schedule = {schedule!r}: allowed: {', '.join(SCHEDULES)}")

    grad = doc.get("gradient", {})
    window = _number(grad.get("window", 50), "[gradient] window", integer=True)
    if window < 0:
        raise TuneError(f"[gradient] window = {window}: allowed: 0 (exact) or steps > 0")
    x64 = grad.get("x64", False)
    if not isinstance(x64, bool):
        raise TuneError(f"[gradient] x64 = {x64!r}: allowed: true, false")

    tune_spec = TuneSpec(
        scenario,
        eval_scenario,
        base,
        tuple(tuned),
        tuple(a - 1 for a in agents),
        lambdas,
        isinstance(lam, list),
        seeds,
        eval_seeds,
        name,
        lr,
        n_steps,
        dict(options),
        clip,
        t0,
        t1,
        schedule,
        window,
        x64,
    )
    try:
        tune_spec.make_optimizer()
    except TypeError as err:
        raise TuneError(f"[optimizer] {name}: {err}") from None
    return tune_spec


def _check_optimizer(name) -> None:
    import optax

    candidate = getattr(optax, name, None) if isinstance(name, str) else None
    if candidate is None or not callable(candidate) or name.startswith("_"):
        raise TuneError(
            f"[optimizer] name = {name!r}: not an optax optimiser (e.g. adam, sgd, "
            f"adamw, lion, rmsprop)"
        )


# --- relaxed objective and its gradient ---------------------------------------------------------


def relaxed_metrics(scenario: Scenario, leaves, key_data, window: int = 0) -> dict:
    """Metrics of the relaxed model; ``window > 0`` cuts the state's gradient every ``window``
    steps (truncated backpropagation; the forward values are unchanged)."""
    return simulate_core(
        scenario, leaves, key_data, relaxed=True, remat=True, grad_window=max(window, 0)
    )[0]


def make_objective(spec: TuneSpec):
    """``f(U, lambdas, T) -> (Σ_rows J, (J, mae, triggers) per row)``; U is ``(L, P)`` in the
    optimisation space (log where `Tuned.log`), one row per lambda."""
    scn, S, L = spec.scenario, len(spec.seeds), len(spec.lambdas)
    dtype = jnp.float64 if spec.x64 else jnp.float32
    seeds = np.tile(np.asarray(spec.seeds, dtype=np.uint32), L)
    key_data = seed_keys(seeds)  # the keys simulate_batch uses for these seeds
    agents = np.asarray(spec.agents)
    is_log = np.asarray([t.log for t in spec.tuned])

    def objective(U, lambdas, temperature):
        X = jnp.where(is_log, jnp.exp(U), U)
        batched = {name: jnp.repeat(X[:, j], S) for j, name in enumerate(spec.names)}
        leaves = expand_params(scn, spec.base, L * S, dtype, batched)
        leaves["temperature"] = jnp.full((L * S, scn.n_agents), temperature, dtype)
        m = relaxed_metrics(scn, leaves, key_data, spec.window)
        mae = jnp.mean(m["mae"][:, agents], axis=1).reshape(L, S).mean(axis=1)
        trig = jnp.mean(m["triggers"][:, agents], axis=1).reshape(L, S).mean(axis=1)
        J = mae + lambdas * trig / scn.n_steps
        return jnp.sum(J), (J, mae, trig)

    return objective, dtype


def compiled_gradient(spec: TuneSpec):
    """The jitted value-and-gradient, compiled once; returns it with its compile time and the
    compiler's memory analysis (bytes of temporaries, arguments, outputs)."""
    objective, dtype = make_objective(spec)
    fn = jax.jit(jax.value_and_grad(objective, has_aux=True))
    U = jnp.zeros((len(spec.lambdas), len(spec.tuned)), dtype)
    start = time.perf_counter()
    compiled = fn.lower(U, jnp.asarray(spec.lambdas, dtype), jnp.asarray(1.0, dtype)).compile()
    seconds = time.perf_counter() - start
    memory = {}
    try:
        analysis = compiled.memory_analysis()
        assert analysis is not None
        memory = {
            "temp_bytes": int(analysis.temp_size_in_bytes),
            "argument_bytes": int(analysis.argument_size_in_bytes),
            "output_bytes": int(analysis.output_size_in_bytes),
        }
    except (AssertionError, AttributeError, NotImplementedError, TypeError):  # not every
        # backend reports it
        pass
    return compiled, seconds, memory, dtype


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far (Linux reports KiB)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


@dataclass
class TuneRun:
    """What `optimise` found: per lambda row the start, the best iterate and the history."""

    start: dict
    best: list[dict]
    best_J: list[float]
    best_step: list[int]
    history: list[dict]
    stopped: str | None
    gradient: dict


def optimise(spec: TuneSpec, progress: bool = True) -> TuneRun:
    """Run the optax loop on the relaxed objective; bounds are enforced by clipping in the
    optimisation space after every update; non-finite gradients freeze their row."""
    from masctl.progress import Progress

    if spec.x64 and not jax.config.read("jax_enable_x64"):
        jax.config.update("jax_enable_x64", True)
    compiled, compile_s, memory, dtype = compiled_gradient(spec)
    L = len(spec.lambdas)
    lo, hi = (np.asarray(b) for b in zip(*(t.bounds_u() for t in spec.tuned)))
    U = jnp.asarray(np.tile([t.to_u(t.start) for t in spec.tuned], (L, 1)), dtype)
    opt = spec.make_optimizer()
    state = jax.vmap(opt.init)(U)
    update = jax.jit(jax.vmap(opt.update))
    lambdas = jnp.asarray(spec.lambdas, dtype)
    active = np.ones(L, bool)
    best_J, best_U, best_step = [math.inf] * L, [np.asarray(U[i]) for i in range(L)], [0] * L
    history, stopped, times = [], None, []
    with Progress(spec.steps, "steps", "tune ", enabled=progress) as bar:
        for k, T in enumerate(spec.temperatures()):
            t0 = time.perf_counter()
            (_, (J, mae, trig)), G = compiled(U, lambdas, jnp.asarray(T, dtype))
            J, mae, trig, G = (np.asarray(a, dtype=np.float64) for a in (J, mae, trig, G))
            times.append(time.perf_counter() - t0)
            X = _physical(spec, np.asarray(U))
            for i in range(L):
                if not active[i]:
                    continue
                history.append(
                    {
                        "step": k,
                        "lambda": spec.lambdas[i],
                        "temperature": float(T),
                        "J": J[i],
                        "mae": mae[i],
                        "triggers": trig[i],
                        "grad_norm": float(np.linalg.norm(G[i])),
                        **{name: X[i, j] for j, name in enumerate(spec.names)},
                    }
                )
                if np.isfinite(J[i]) and J[i] <= best_J[i]:
                    best_J[i], best_U[i], best_step[i] = float(J[i]), np.asarray(U[i]), k
            bad = active & ~(np.isfinite(G).all(axis=1) & np.isfinite(J))
            if bad.any():
                rows = ", ".join(f"lambda={spec.lambdas[i]:g}" for i in np.flatnonzero(bad))
                stopped = (
                    f"non-finite gradient or objective at step {k} ({rows}): stopped "
                    f"that tuning; keeping the best parameters found so far"
                )
                active &= ~bad
            shown = float(np.mean(J[active])) if active.any() else math.nan
            bar.update(1, extra=f"J={shown:.4g}")
            if not active.any():
                break
            G = np.where(active[:, None] & np.isfinite(G), G, 0.0)
            updates, new_state = update(jnp.asarray(G, dtype), state, U)
            new_U = jnp.clip(U + updates, lo, hi).astype(dtype)  # optax may promote under x64
            keep = jnp.asarray(active)
            U = jnp.where(keep[:, None], new_U, U)
            state = jax.tree_util.tree_map(functools.partial(_select_rows, keep), new_state, state)
    if stopped:
        import sys

        print(f"masctl tune: {stopped}", file=sys.stderr)
    start = {t.name: t.start for t in spec.tuned}
    # a row that never beat its start reports the start exactly (not its float32 round trip:
    # update counts flip under 1e-7 relative changes of a gain)
    best = [
        dict(start)
        if best_step[i] == 0
        else dict(zip(spec.names, _physical(spec, best_U[i][None])[0].tolist()))
        for i in range(L)
    ]
    gradient = {
        "compile_seconds": compile_s,
        "seconds_per_eval": float(np.median(times)),
        "evaluations": len(times),
        "window": spec.window,
        "batch": L * len(spec.seeds),
        "horizon": spec.scenario.horizon,
        **memory,
        "peak_rss_bytes": peak_rss_bytes(),
    }
    return TuneRun(start, best, best_J, best_step, history, stopped, gradient)


def _select_rows(keep, new, old):
    """Per lambda row: the new optimiser state where the row is still active."""
    if getattr(new, "ndim", 0) >= 1 and new.shape[:1] == keep.shape:
        return jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
    return new


def _physical(spec: TuneSpec, U: np.ndarray) -> np.ndarray:
    is_log = np.asarray([t.log for t in spec.tuned])
    return np.where(is_log, np.exp(U), U)


# --- hard re-simulation, fronts, outputs --------------------------------------------------------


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
        for name in REPORTED:
            values = out.metrics[name][rows]
            with np.errstate(all="ignore"), _quiet():
                summary[name] = {
                    "mean": json_list(np.nanmean(values, axis=0)),
                    "std": json_list(np.nanstd(values, axis=0)),
                }
        summaries.append(summary)
    return summaries


class _quiet:
    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        self._ctx.__exit__(*exc)


def point_of(spec: TuneSpec, summary: dict) -> tuple[float, float]:
    """(triggers, mae) of the agent set from a hard summary (means over agents and seeds)."""
    agents = list(spec.agents)

    def mean(name):
        vals = [summary[name]["mean"][a] for a in agents]
        return math.nan if any(v is None for v in vals) else float(np.mean(vals))

    return mean("triggers"), mean("mae")


def hypervolume(points, reference) -> float:
    """Area dominated by ``points`` (both coordinates minimised) inside the box up to
    ``reference``; points outside the box add nothing."""
    rx, ry = reference
    pts = [(x, y) for x, y in points if x < rx and y < ry and np.isfinite([x, y]).all()]
    area = 0.0
    # each non-dominated point covers the strip up to the next point's x
    front = nondominated(pts)
    for j, (x, y) in enumerate(front):
        x_next = front[j + 1][0] if j + 1 < len(front) else rx
        area += (x_next - x) * (ry - y)
    return float(area)


def nondominated(points) -> list[tuple[float, float]]:
    """The non-dominated subset (minimising both), sorted by the first coordinate."""
    front, best_y = [], math.inf
    for x, y in sorted(points):
        if y < best_y:
            front.append((x, y))
            best_y = y
    return front


def read_front(directory) -> tuple[list[tuple[float, float]] | None, str]:
    """(triggers, mae) points of a sweep's ``front.csv``, or None with the reason."""
    import csv

    path = Path(directory) / "front.csv"
    if not path.is_file():
        return None, f"no front.csv in {directory}: plotting the tuning path alone"
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        columns = reader.fieldnames or []
        trig = _pick(columns, "triggers")
        mae = _pick(columns, "mae", exclude="mae_true") or _pick(columns, "mae")
        if trig is None or mae is None:
            return None, (
                f"{path}: needs a column with 'triggers' and one with 'mae' in its "
                f"name (found {columns}): plotting the tuning path alone"
            )
        points = []
        for row in reader:
            try:
                points.append((float(row[trig]), float(row[mae])))
            except (TypeError, ValueError):
                continue
    return points, f"front: {len(points)} points from {path} (columns {trig!r}, {mae!r})"


def _pick(columns, word, exclude=None):
    named = [
        c for c in columns if word in c.lower() and (exclude is None or exclude not in c.lower())
    ]
    for c in named:  # prefer the plain name, then agent 1's column
        if c.lower() == word:
            return c
    for c in named:
        if "1" in c:
            return c
    return named[0] if named else None


def tune(spec: TuneSpec, out_dir, front_dir=None, progress: bool = True) -> dict:
    """Optimise, re-simulate start and results with the hard trigger, write DIR/tuned.json,
    DIR/history.csv and DIR/tuning.png; returns the JSON document."""
    import json

    out = Path(out_dir)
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
    front, front_msg = (None, None) if front_dir is None else read_front(front_dir)
    hv = {
        "reference": list(start_point),
        "tuned": hypervolume([point_of(spec, s) for s in summaries[1:]], start_point),
    }
    if front is not None:
        hv["front"] = hypervolume(front, start_point)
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
    (out / "tuned.json").write_text(json.dumps(doc, indent=2, allow_nan=False))
    _write_history(out / "history.csv", run.history)
    _plot(out / "tuning.png", spec, run, summaries, front)
    if front_msg:
        doc["front_message"] = front_msg
    return doc


def _hard_J(spec: TuneSpec, point, lam) -> float | None:
    value = point[1] + lam * point[0] / spec.eval_scenario.n_steps
    return float(value) if np.isfinite(value) else None


def _write_history(path: Path, rows: list[dict]) -> None:
    import csv

    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in row.items()}
            )


def _plot(path: Path, spec: TuneSpec, run: TuneRun, summaries, front) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    if front:
        xs, ys = zip(*front)
        ax.scatter(xs, ys, s=8, color="0.7", label="sweep points (front.csv)")
        nd = nondominated(front)
        ax.step(*zip(*nd), where="post", color="0.4", label="sweep front")
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(spec.lambdas)))
    for i, lam in enumerate(spec.lambdas):
        rows = [r for r in run.history if r["lambda"] == lam]
        ax.plot(
            [r["triggers"] for r in rows],
            [r["mae"] for r in rows],
            "-",
            lw=1,
            color=colors[i],
            alpha=0.6,
        )
        x, y = point_of(spec, summaries[i + 1])
        ax.plot(x, y, "o", color=colors[i], label=f"tuned, lambda={lam:g} (hard)")
    x, y = point_of(spec, summaries[0])
    ax.plot(x, y, "k*", ms=12, label="start: paper gains (hard)")
    if len(spec.lambdas) > 1:
        pts = nondominated([point_of(spec, s) for s in summaries[1:]])
        ax.step(*zip(*pts), where="post", color="C3", lw=1.5, label="lambda-traced front")
    agents = ", ".join(str(a + 1) for a in spec.agents)
    ax.set_xlabel(f"updates (agent {agents}, mean over seeds)")
    ax.set_ylabel(f"MAE (agent {agents})")
    ax.set_title(
        f"tuning path (relaxed, lines; T = {spec.t_start:g} -> {spec.t_end:g}) and "
        f"hard re-simulation\n(held-out seeds, {spec.eval_scenario.horizon:g} s)",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


__all__ = [
    "TuneError",
    "TuneSpec",
    "Tuned",
    "load_spec",
    "parse_spec",
    "relaxed_metrics",
    "make_objective",
    "compiled_gradient",
    "optimise",
    "evaluate",
    "hypervolume",
    "nondominated",
    "read_front",
    "tune",
]
