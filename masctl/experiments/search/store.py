"""Results directory of a search: a `masctl.files.store.RunFolder` of kind ``search``, one part file
per finished generation.

Layout of ``DIR`` (the sweep layout, plus ``search.csv`` and ``search.png``)::

    sweep.toml              the search file as run (masctl pareto reads it for the scenario)
    parts/search.json       the search's identity (`search_identity`: the resolved search but
                            its budget, and the environment, with its digest), budget, batch
    parts/gen-NNNNNN.csv    the rows of one finished generation, with the self-checking end
                            line of `masctl.files.store.parts` (chunk = generation)
    parts/process-0.lock    held while a process works on DIR
    parts/sessions.json     the timing of each invocation
    results.csv             every run, in run order (written when the search ends)
    search.csv              per generation: runs spent, front size, hypervolume
    manifest.json           provenance, method, reference point, outcome
    search.png              hypervolume against runs spent, and the front

A generation's part file exists only once it is complete, so a killed search loses at most the
generation in flight; ``--resume`` verifies every finished generation (a damaged one is refused
by name) and computes the missing ones in order: a generation's points depend only on the
search and the generations before it, so a lost one is recomputed to the same bytes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import platform
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from masctl.analysis.pareto import REFERENCE_MARGIN
from masctl.base.jsonutil import timestamp
from masctl.experiments.search.spec import SearchError, SearchSpec
from masctl.files.store import identity as ident
from masctl.files.store import names
from masctl.files.store.folder import RunFolder
from masctl.files.store.lock import held

FORMAT = 2

#: Columns of ``search.csv``.
SUMMARY_COLUMNS = ("generation", "runs", "points", "diverged", "front", "hypervolume")


def search_identity(spec: SearchSpec, x64: bool) -> dict:
    """The resolved search (its sweep description, batch, objectives, seed, method, reference;
    not the budget, which ``--budget`` may extend) and the environment."""
    described = {
        **ident.canonical(spec, skip=("sweep", "budget")),
        "sweep": ident.canonical(spec.sweep, skip=("source", "text", "search")),
    }
    return ident.of("search", described, x64)


class SearchStore(RunFolder):
    """The results directory of one search (module docstring)."""

    kind = "search"
    format = FORMAT
    prefix = "gen"
    unit = "generations"
    outputs = (
        names.RUN_FILE,
        names.RESULTS,
        names.SEARCH_SUMMARY,
        names.MANIFEST,
        names.SEARCH_FIGURE,
    )
    error = SearchError

    def __init__(self, out_dir: str | Path):
        super().__init__(out_dir)
        self.summary = self.root / names.SEARCH_SUMMARY
        self.figure = self.root / names.SEARCH_FIGURE

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold ``parts/process-0.lock`` for the block (one process per search folder)."""
        with held(self.parts / "process-0.lock", self.root, SearchError):
            yield

    def prepare(self, spec: SearchSpec, resume: bool, x64: bool, force: bool = False) -> str | None:
        """Claim ``DIR`` for this search and record it; returns a note for the user, or
        raises `SearchError` (another search, no --resume, a budget below what was spent)."""
        identity = search_identity(spec, x64)
        with self.claimed():
            sweep_record = self.parts / names.record_name("sweep")
            if sweep_record.exists():
                raise SearchError(
                    f"{self.root}: holds a sweep ({sweep_record}), not a search; "
                    f"choose another --out"
                )
            self.check_folder(resume, force)
            meta = self.meta()
            if meta is None:
                self.record(identity, self._meta(spec, x64), {names.RUN_FILE: spec.sweep.text})
                return None
        self.refuse_other(meta, identity, "resume" if resume else "reuse")
        spent = len(self.finished()) * spec.batch
        if not resume:
            raise SearchError(
                f"{self.root}: already holds this search ({spent} of "
                f"{meta['budget']} runs done); pass --resume to continue it or choose another --out"
            )
        beyond = [g for g in self.finished() if g >= spec.generations]
        if beyond:
            raise SearchError(
                f"{self.root}: budget {spec.budget}: {(max(beyond) + 1) * spec.batch} runs are "
                f"already spent; allowed: a budget >= {(max(beyond) + 1) * spec.batch}"
            )
        note = None
        if spec.budget != meta["budget"]:
            note = f"budget {meta['budget']} -> {spec.budget} runs"
            self.record(identity, self._meta(spec, x64), {})
        return note

    @staticmethod
    def _meta(spec: SearchSpec, x64: bool) -> dict:
        return {
            "source": spec.source,
            "source_sha256": spec.sweep.sha256,
            "budget": spec.budget,
            "batch": spec.batch,
            "seeds": spec.sweep.seeds,
            "x64": x64,
        }

    def table_plan(self, meta):
        return meta["budget"] // meta["batch"], lambda g: self.runs_of(g, meta)

    def runs_of(self, generation: int, meta: Mapping) -> range:
        batch = meta["batch"]
        return range(generation * batch, (generation + 1) * batch)

    def verify_generations(self, head: Sequence[str], meta: Mapping) -> set[int]:
        """The finished generations, each verified (a damaged one is refused by name)."""
        finished = self.finished()
        self.verify_parts(finished, head, lambda g: self.runs_of(g, meta), meta)
        return finished

    def write_generation(  # the name the search uses
        self, generation: int, head: Sequence[str], rows: Sequence[Sequence[str]], meta: Mapping
    ) -> None:
        self.write_part(generation, head, rows, meta)

    def read_generation(
        self, generation: int, head: Sequence[str], meta: Mapping
    ) -> list[list[str]]:
        """The verified rows of a generation (strings, as `masctl.files.results.read_csv` reads)."""
        data = self.read_part(generation, head, self.runs_of(generation, meta), meta)
        return list(csv.reader(io.StringIO(data)))

    def merge(self, head: Sequence[str], generations: int, meta: Mapping, again: str) -> Path:
        """Verify the generations' part files and concatenate them into ``results.csv``."""
        return self.merge_parts(head, generations, lambda g: self.runs_of(g, meta), meta, again)[0]

    def record_session(self, session: dict) -> list[dict]:  # type: ignore[override]
        """Append one invocation's timing; returns every session so far."""
        return super().record_session("sessions", session)


def session(start: str, generations: int, batch: int, seconds: float, x64: bool, devices) -> dict:
    """One invocation's record for ``parts/sessions.json``."""
    import jax

    local = jax.local_devices()
    n_dev = max(1, min(devices or len(local), len(local)))
    runs = generations * batch
    return {
        "start": start,
        "end": timestamp(),
        "generations": generations,
        "runs": runs,
        "seconds": seconds,
        "runs_per_second": runs / seconds if seconds > 0 else 0.0,
        "devices": [str(d) for d in local[:n_dev]],
        "x64": x64,
    }


def manifest(
    spec: SearchSpec, summary: list[dict], reference, bounds: dict, sessions, x64: bool
) -> dict:
    """The content of ``manifest.json`` of a finished search."""
    import jax

    from masctl import __version__
    from masctl.experiments.search.methods import METHODS

    last = summary[-1]
    doc = (sys.modules[METHODS[spec.method].__module__].__doc__ or "").split("\n\n")[0]
    return {
        "search_file": spec.source,
        "search_sha256": spec.sweep.sha256,
        "search_text": spec.sweep.text,
        "method": spec.method,
        "method_description": " ".join(doc.split()),
        "seed": spec.seed,
        "budget": spec.budget,
        "batch": spec.batch,
        "generations": len(summary),
        "agent": spec.agent,
        "x": spec.x,
        "y": spec.y,
        "reference": list(reference),
        "reference_from": "[search] reference"
        if spec.reference is not None
        else f"{REFERENCE_MARGIN} x the base design's (point 0) objectives",
        "runs": last["runs"],
        "points": last["points"],
        "diverged_runs": last["diverged"],
        "front_points": last["front"],
        "hypervolume": last["hypervolume"],
        "front_at_bounds": bounds,
        "cost": "every run is a hard-trigger run of the scenario's horizon; no gradient steps",
        "x64": x64,
        "masctl_version": __version__,
        "jax_version": jax.__version__,
        "python": platform.python_version(),
        "host": platform.node(),
        "start_time": sessions[0]["start"] if sessions else None,
        "end_time": timestamp(),
        "sessions": sessions,
    }
