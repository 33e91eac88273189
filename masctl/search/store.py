"""Results directory of a search: one part file per finished generation, resume bookkeeping,
the merged results, the per-generation summary and the manifest.

Layout of ``DIR`` (the sweep layout, plus ``search.csv`` and ``search.png``)::

    sweep.toml              the search file as run (its sha256 guards --resume; masctl pareto
                            reads it for the scenario)
    parts/search.json       the file's hash, budget, batch, seeds, precision
    parts/gen-NNNNNN.csv    the rows of one finished generation (written atomically)
    parts/sessions.json     the timing of each invocation
    results.csv             every run, in run order (written when the search ends)
    search.csv              per generation: runs spent, front size, hypervolume
    manifest.json           provenance, method, reference point, outcome
    search.png              hypervolume against runs spent, and the front

A generation's part file exists only once it is complete, so a killed search loses at most the
generation in flight, and ``--resume`` continues from the first missing one.
"""

from __future__ import annotations

import json
import platform
import sys
from collections.abc import Sequence
from pathlib import Path

from masctl.jsonutil import dumps, timestamp
from masctl.pareto import REFERENCE_MARGIN
from masctl.results import atomic_write, read_csv, write_csv
from masctl.search.spec import SearchError, SearchSpec

FORMAT = 1

#: Columns of ``search.csv``.
SUMMARY_COLUMNS = ("generation", "runs", "points", "diverged", "front", "hypervolume")


class SearchStore:
    """The results directory of one search (module docstring)."""

    def __init__(self, out_dir: str | Path):
        self.root = Path(out_dir)
        self.parts = self.root / "parts"
        self.meta_path = self.parts / "search.json"
        self.results = self.root / "results.csv"
        self.summary = self.root / "search.csv"
        self.manifest = self.root / "manifest.json"
        self.figure = self.root / "search.png"

    def part_path(self, generation: int) -> Path:
        return self.parts / f"gen-{generation:06d}.csv"

    def meta(self) -> dict | None:
        if not self.meta_path.exists():
            return None
        return json.loads(self.meta_path.read_text())

    def prepare(self, spec: SearchSpec, resume: bool, x64: bool) -> str | None:
        """Check ``DIR`` against this search and record it; returns a note for the user, or
        raises `SearchError` (another file, no --resume, a budget below what was spent)."""
        meta = self.meta()
        if meta is None:
            if (self.parts / "sweep.json").exists() or self.results.exists():
                raise SearchError(
                    f"{self.root}: holds results that are not a search; choose another --out"
                )
            atomic_write(self.root / "sweep.toml", spec.sweep.text)
            self._write_meta(spec, x64)
            return None
        if meta["sha256"] != spec.sweep.sha256:
            raise SearchError(
                f"{self.root}: refusing to {'resume' if resume else 'reuse'}: it holds a search "
                f"of a different file ({meta['source']}, sha256 {meta['sha256'][:12]}…) than "
                f"{spec.source} (sha256 {spec.sweep.sha256[:12]}…); choose another --out or "
                f"restore the original file"
            )
        done = self.generations()
        if not resume:
            raise SearchError(
                f"{self.root}: already holds this search ({done * spec.batch} of "
                f"{meta['budget']} runs done); pass --resume to continue it or choose another --out"
            )
        if meta["x64"] != x64:
            raise SearchError(
                f"{self.root}: the search ran in {'float64' if meta['x64'] else 'float32'}; "
                f"resume it with{'' if meta['x64'] else 'out'} --x64"
            )
        if done * spec.batch > spec.budget:
            raise SearchError(
                f"{self.root}: budget {spec.budget}: {done * spec.batch} runs are already spent; "
                f"allowed: a budget >= {done * spec.batch}"
            )
        note = None
        if spec.budget != meta["budget"]:
            note = f"budget {meta['budget']} -> {spec.budget} runs"
            self._write_meta(spec, x64)
        return note

    def _write_meta(self, spec: SearchSpec, x64: bool) -> None:
        meta = {
            "format": FORMAT,
            "source": spec.source,
            "sha256": spec.sweep.sha256,
            "budget": spec.budget,
            "batch": spec.batch,
            "seeds": spec.sweep.seeds,
            "x64": x64,
        }
        atomic_write(self.meta_path, dumps(meta, indent=1) + "\n")

    def generations(self) -> int:
        """How many generations are finished (their part files are 0, 1, ... without a gap)."""
        if not self.parts.exists():
            return 0
        found = sorted(int(p.stem.split("-")[1]) for p in self.parts.glob("gen-*.csv"))
        if found != list(range(len(found))):
            raise SearchError(
                f"{self.parts}: generation part files are not 0..{len(found) - 1} without a gap; "
                f"delete the later ones (or the directory) and resume"
            )
        return len(found)

    def write_generation(
        self, generation: int, head: Sequence[str], rows: Sequence[Sequence[str]]
    ) -> None:
        write_csv(self.part_path(generation), head, rows)

    def read_generation(self, generation: int) -> tuple[list[str], list[list[str]]]:
        return read_csv(self.part_path(generation))

    def merge(self, head: Sequence[str], generations: int) -> Path:
        """Concatenate the part files into ``results.csv`` (run order)."""
        rows: list[list[str]] = []
        for g in range(generations):
            part_head, part_rows = self.read_generation(g)
            if part_head != list(head):
                raise SearchError(f"{self.part_path(g)}: columns differ from the search's")
            rows.extend(part_rows)
        return write_csv(self.results, head, rows)

    def record_session(self, session: dict) -> list[dict]:
        """Append one invocation's timing; returns every session so far."""
        path = self.parts / "sessions.json"
        sessions = json.loads(path.read_text()) if path.exists() else []
        sessions.append(session)
        atomic_write(path, dumps(sessions, indent=1) + "\n")
        return sessions

    def write_manifest(self, manifest: dict) -> Path:
        atomic_write(self.manifest, dumps(manifest, indent=1) + "\n")
        return self.manifest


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
    from masctl.search.methods import METHODS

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
