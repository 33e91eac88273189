"""Running a search: generations of one batched simulator call each, resume, outputs.

Generation 0 evaluates the base design (point 0: the file's ``[parameters]`` on top of the
scenario's defaults, which sets the default reference point) and a space-filling screen of the
box; every later generation evaluates the points the method proposes from the archive of all
results so far. Each generation's randomness is ``numpy.random.default_rng([seed,
generation])`` and the archive is rebuilt from the results as written, so a resumed search
writes the same bytes as an uninterrupted one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from masctl.analysis.pareto import REFERENCE_MARGIN, hypervolume, pareto_front
from masctl.base.jsonutil import timestamp
from masctl.base.progress import Progress
from masctl.experiments.fronts import aggregate
from masctl.experiments.search.methods import Archive, initial_design, make_method
from masctl.experiments.search.report import front_at_bounds
from masctl.experiments.search.spec import SearchError, SearchSpec, load_search
from masctl.experiments.search.store import SearchStore, manifest, session
from masctl.experiments.sweep.structure import column_values
from masctl.files.results import result_rows, results_header, table_from_rows, write_records
from masctl.files.store.folder import WorkError


@dataclass
class SearchOutcome:
    """What one call of `run_search` did, and the search's state when it returned."""

    out_dir: Path
    generations_done: int
    generations_total: int
    generations_run: int
    runs_run: int
    seconds: float
    reference: tuple[float, float] | None
    summary: list[dict]
    results: Path | None
    note: str | None = None
    front_at_bounds: dict | None = None  # per axis: the front's share at each bound (finished)
    figure_error: str | None = None  # why search.png could not be drawn
    table: dict = field(default_factory=dict, repr=False)  # the results as columns

    @property
    def hypervolume(self) -> float:
        return self.summary[-1]["hypervolume"] if self.summary else 0.0


class _Table:
    """The results so far as columns, parsed from their text exactly as `load_results` does."""

    def __init__(self, head: list[str]):
        self.head = head
        self.columns: dict[str, np.ndarray] = {}

    def extend(self, rows: list[list[str]]) -> None:
        new = table_from_rows(self.head, rows)
        self.columns = {
            k: np.concatenate([self.columns[k], v]) if self.columns else v for k, v in new.items()
        }

    def upto(self, generation: int) -> dict[str, np.ndarray]:
        keep = self.columns["generation"] <= generation
        return {k: v[keep] for k, v in self.columns.items()}


def results_head(spec: SearchSpec) -> list[str]:
    """A sweep's results columns with ``generation`` after ``seed``."""
    head = results_header(spec.sweep.columns(), spec.sweep.scenario.n_agents)
    return head[:3] + ["generation"] + head[3:]


def reference_point(spec: SearchSpec, table: dict[str, np.ndarray]) -> tuple[float, float]:
    """``[search] reference``, else `REFERENCE_MARGIN` times the base point's objectives."""
    if spec.reference is not None:
        return spec.reference
    base = aggregate({k: v[table["point"] == 0] for k, v in table.items()}, *_objectives(spec))
    if not len(base.x):
        raise SearchError(
            f"{spec.source}: the base design (point 0) diverged on every seed, so it cannot set "
            f"the reference point; give [search] reference = [x, y]"
        )
    return (REFERENCE_MARGIN * float(base.x[0]), REFERENCE_MARGIN * float(base.y[0]))


def _objectives(spec: SearchSpec) -> tuple:
    return spec.agent, spec.x, spec.y


def archive_of(spec: SearchSpec, table: dict[str, np.ndarray], reference) -> Archive:
    """The method's view of the results: unit coordinates and aggregated objectives per point."""
    seeds = spec.runs_per_point  # every seed on every structure
    n_points = len(table["point"]) // seeds
    points = aggregate(table, *_objectives(spec))
    objectives = np.full((n_points, 2), np.inf)
    objectives[points.point.astype(np.int64)] = np.stack([points.x, points.y], axis=1)
    unit = np.stack([axis.unit(table[axis.key][::seeds]) for axis in spec.axes], axis=1)
    return Archive(np.nan_to_num(unit, nan=-1.0), objectives, reference)


def summarise(spec: SearchSpec, table: dict[str, np.ndarray], generation: int, reference) -> dict:
    """One ``search.csv`` row: the front and hypervolume of the results up to ``generation``,
    aggregated and measured as `masctl.experiments.fronts.run_pareto` does."""
    points = aggregate(table, *_objectives(spec))
    front = pareto_front(points.x, points.y)
    return {
        "generation": generation,
        "runs": len(table["run"]),
        "points": len(table["run"]) // spec.runs_per_point,
        "diverged": int(table["diverged"].sum()),
        "front": len(front),
        "hypervolume": hypervolume(points.x[front], points.y[front], reference),
    }


def propose(spec: SearchSpec, generation: int, archive: Archive | None) -> np.ndarray:
    """The axis values of a generation's points, ``(points_per_generation, n_axes)``."""
    rng = np.random.default_rng([spec.seed, generation])
    n, d = spec.points_per_generation, len(spec.axes)
    if generation == 0:
        unit = initial_design(n - 1, d, rng)
        screen = np.stack([a.scale(unit[:, j]) for j, a in enumerate(spec.axes)], axis=1)
        return np.vstack([spec.base_values()[None], screen])
    assert archive is not None
    unit = make_method(spec.method).ask(archive, n, rng)
    return np.stack([a.scale(unit[:, j]) for j, a in enumerate(spec.axes)], axis=1)


def evaluate(
    spec: SearchSpec,
    generation: int,
    values: np.ndarray,
    x64: bool,
    devices: int | None,
    pool: Any = None,
) -> list[list[str]]:
    """Simulate a generation's points on every seed in one `simulate_batch` call (or spread
    over the workers of a Dask ``pool``, `masctl.experiments.sweep.dask_pool.points_on`); its
    rows."""
    from masctl.engine.points import layout, point_major, simulate_points

    sweep, seeds = spec.sweep, spec.sweep.seeds
    first = generation * spec.points_per_generation
    design = sweep.design_values(values)
    seed_list = sweep.base_seed + np.arange(seeds)
    parts = []
    for s in range(sweep.n_structures):  # one batch per structure (one without [structure])
        scenario, params = sweep.setting(s)
        if pool is None:
            metrics = simulate_points(
                scenario, design.batched, seed_list, params=params, x64=x64, devices=devices
            )
        else:
            name = f"generation {generation}" + (f", structure {s}" if sweep.structure else "")
            metrics = pool.simulate_points(
                scenario,
                design.batched,
                seed_list,
                params=params,
                x64=x64,
                devices=devices,
                name=name,
            )
        parts.append(metrics)
    S = sweep.n_structures
    index, seed = layout(len(values) * S, seed_list)  # point-major, then structure, then seed
    point, structure = first + index // S, index % S
    run = (point * S + structure) * seeds + np.tile(np.arange(seeds), len(values) * S)
    metrics = {name: point_major([m[name] for m in parts], len(values)) for name in parts[0]}
    columns = {k: np.repeat(v, seeds * S) for k, v in design.columns.items()}
    if sweep.structure:
        columns = {**column_values(sweep.structure, structure), **columns}
    rows = result_rows(run, point, seed, sweep.columns(), columns, metrics, sweep.scenario.n_agents)
    return [row[:3] + [str(generation)] + row[3:] for row in rows]


def with_budget(
    spec: SearchSpec, out_dir: str | Path | None, budget: int | None, resume: bool
) -> SearchSpec:
    """``spec`` with the budget a run will spend: ``budget`` when given, else a resumed
    search's own (one extended by ``--budget`` keeps it), else the file's."""
    if budget is None and resume and out_dir is not None:
        meta = SearchStore(out_dir).meta()
        budget = meta["budget"] if meta is not None else None
    return spec if budget is None else spec.with_budget(budget)


class SearchInterrupted(KeyboardInterrupt):
    """Ctrl-C during a search: the message says how many generations are kept and how to
    resume."""


def check_search(spec: SearchSpec, x64: bool, devices: int | None) -> None:
    """The checks made before any work (``masctl search --check`` too): steps per run, the
    box and the fixed parameters representable in the precision the search runs in, and the
    memory of one generation (`masctl.engine.limits`). Raises `LimitError`, naming the file."""
    from masctl.engine import limits
    from masctl.engine.runner import batch_layout

    try:
        limits.check_steps(spec.sweep.scenario, x64)
        for name, value in spec.sweep.base_params.items():
            limits.check_representable(name, value, x64)
        for axis in spec.axes:
            limits.check_representable(axis.key, [axis.low, axis.high], x64)
        _, call, padded = batch_layout(spec.batch, devices)
        b = 8 if x64 else 4
        items = {
            **limits.call_bytes(spec.sweep.scenario, call, b),
            **limits.host_bytes(spec.sweep.scenario, padded, b),
        }
        limits.check_memory(items, f"one generation ({spec.batch:,} runs)", "lower [search] batch")
    except limits.LimitError as err:
        raise limits.LimitError(f"{spec.source}: {err}") from None


def run_search(
    search: str | Path | SearchSpec,
    out_dir: str | Path,
    *,
    budget: int | None = None,
    resume: bool = False,
    x64: bool = False,
    devices: int | None = None,
    max_generations: int | None = None,
    progress: bool = True,
    plot: bool = True,
    force: bool = False,
    dask: Any = None,
    security: Any = None,
) -> SearchOutcome:
    """Run (or, with ``resume``, continue) a search into ``out_dir``.

    Arguments:
        search: a search file path or a `SearchSpec` from `load_search`.
        out_dir: results directory (created); must be new or empty unless ``resume`` (or
            ``force``: write into a non-empty folder that holds no search).
        budget: runs to spend in all (default: the file's ``[search] budget``, or a resumed
            search's own); a resumed search may get a larger one and continues as if it had
            had it from the start.
        x64: simulate in float64 (a resumed search must keep its precision).
        devices: local devices to shard each generation over (default: all).
        max_generations: stop after running this many generations (tests of kill and resume).
        progress: draw a progress bar on stderr.
        plot: draw ``search.png`` when the search ends.
        force: write into an existing non-empty folder that is not a search folder.
        dask: spread each generation's runs over a Dask cluster's workers (the extra
            ``masctl[dask]``, docs/cluster.md): ``"local:N"``, a scheduler's
            ``"tcp://HOST:PORT"``, a scheduler file's path, a ``distributed.Client`` or a
            `masctl.experiments.sweep.dask_pool.Pool` (left open); the outputs are the same bytes.
        security: a ``distributed.security.Security`` (TLS) for the scheduler of ``dask``.

    Raises `SearchError` or `LimitError` before any work (another search in ``out_dir``, a
    damaged generation, ...); Ctrl-C raises `SearchInterrupted` saying what was kept.
    """
    spec = search if isinstance(search, SearchSpec) else load_search(search)
    spec = with_budget(spec, out_dir, budget, resume)
    check_search(spec, x64, devices)
    store = SearchStore(out_dir)
    pool = None
    if dask is not None:
        from masctl.experiments.sweep.dask_pool import connect

        pool = connect(dask, security=security)  # before the folder is claimed: it may fail
    try:
        with store.lock():
            note = store.prepare(spec, resume, x64, force)
            outcome = _run(spec, store, x64, devices, max_generations, progress, pool)
    finally:
        if pool is not None and pool is not dask:
            pool.close()
    if outcome.generations_done == spec.generations:
        outcome.figure_error = _finish(spec, store, outcome, x64, plot)
    outcome.note = note
    return outcome


def _again(spec: SearchSpec, store: SearchStore, x64: bool) -> str:
    return f"masctl search {spec.source} --out {store.root} --resume" + (" --x64" if x64 else "")


def _run(
    spec: SearchSpec,
    store: SearchStore,
    x64: bool,
    devices: int | None,
    max_generations: int | None,
    progress: bool,
    pool: Any = None,
) -> SearchOutcome:
    """Read the verified generations and compute the missing ones, in order."""
    meta = store.meta()
    assert meta is not None  # prepared
    head = results_head(spec)
    finished = store.verify_generations(head, meta)
    missing = [g for g in range(spec.generations) if g not in finished]
    todo = set(missing[:max_generations])
    table = _Table(head)
    summary: list[dict] = []
    reference = None
    start, t0, run = timestamp(), time.perf_counter(), 0
    label = f"search {Path(spec.source).name} "
    try:
        with Progress(len(todo) * spec.batch, "runs", label, enabled=progress) as bar:
            for g in range(spec.generations):
                if g in finished:
                    rows = store.read_generation(g, head, meta)
                elif g in todo:
                    archive = archive_of(spec, table.columns, reference) if g else None
                    rows = evaluate(spec, g, propose(spec, g, archive), x64, devices, pool)
                    store.write_generation(g, head, rows, meta)
                    run += 1
                else:
                    break
                table.extend(rows)
                if reference is None:
                    reference = reference_point(spec, table.columns)
                summary.append(summarise(spec, table.columns, g, reference))
                if g in todo:
                    write_records(store.summary, summary)
                    bar.update(spec.batch, extra=f"generation {g + 1}/{spec.generations}")
    except KeyboardInterrupt:
        raise SearchInterrupted(
            f"interrupted: {len(store.finished())} of {spec.generations} generations kept in "
            f"{store.root}; resume with {_again(spec, store, x64)}"
        ) from None
    except WorkError as err:  # a task failed on a Dask cluster
        raise type(err)(
            f"{err}; {len(store.finished())} of {spec.generations} generations are kept in "
            f"{store.root}: resume with {_again(spec, store, x64)}"
        ) from None
    except OSError as err:
        raise WorkError(
            f"{err.filename or store.root}: {err.strerror}; {len(store.finished())} of "
            f"{spec.generations} generations are kept in {store.root}: fix the cause (e.g. "
            f"free disk space), then resume with {_again(spec, store, x64)}"
        ) from None
    seconds = time.perf_counter() - t0
    store.record_session(session(start, run, spec.batch, seconds, x64, devices))
    outcome = SearchOutcome(
        store.root,
        len(summary),
        spec.generations,
        run,
        run * spec.batch,
        seconds,
        reference,
        summary,
        None,
    )
    outcome.table = table.columns
    return outcome


def _finish(
    spec: SearchSpec, store: SearchStore, outcome: SearchOutcome, x64: bool, plot: bool
) -> str | None:
    """Merge a finished search, write search.csv (rebuilt if it was lost) and the manifest,
    then draw search.png; returns why the figure could not be drawn (None: it was)."""
    meta = store.meta()
    assert meta is not None and outcome.reference is not None
    head = results_head(spec)
    write_records(store.summary, outcome.summary)
    outcome.results = store.merge(head, spec.generations, meta, _again(spec, store, x64))
    table, reference = outcome.table, outcome.reference
    outcome.front_at_bounds = front_at_bounds(spec, table, reference)
    sessions = store.sessions("sessions.json")
    bounds = outcome.front_at_bounds
    doc = manifest(spec, outcome.summary, reference, bounds, sessions, x64)
    store.write_manifest({**doc, "results_sha256": store.results_sha256})
    if not plot:
        return None
    from masctl.experiments.search.report import plot_search_dir

    try:
        plot_search_dir(spec, store, table, outcome.summary, reference)
    except OSError as err:
        return f"{err.filename or store.figure}: {err.strerror}"
    return None
