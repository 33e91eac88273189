"""Results directory of a sweep: crash-safe part files, resume bookkeeping, merge, manifest.

Layout of ``DIR``::

    sweep.toml          the sweep file as run (its sha256 guards --resume)
    parts/sweep.json    design size, chunk size and the sweep file's hash
    parts/part-NNNNNN.csv   one finished chunk (written to a temporary file, then os.replace)
    parts/process-I.json    timing of each session of process I
    results.csv         the merged table (one row per run, in run order)
    manifest.json       provenance and throughput

A part file exists only once its chunk is complete, so a killed sweep loses at most the chunks
in flight; ``--resume`` recomputes exactly the missing ones.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
from pathlib import Path

from masctl.jsonutil import dumps
from masctl.results import atomic_write, read_csv, write_csv
from masctl.sweep.spec import SweepError, SweepSpec

FORMAT = 1


class SweepStore:
    """The results directory of one sweep (see the module docstring for the layout)."""

    def __init__(self, out_dir: str | Path):
        self.root = Path(out_dir)
        self.parts = self.root / "parts"
        self.meta_path = self.parts / "sweep.json"
        self.results = self.root / "results.csv"
        self.manifest = self.root / "manifest.json"

    def part_path(self, chunk: int) -> Path:
        return self.parts / f"part-{chunk:06d}.csv"

    def meta(self) -> dict | None:
        if not self.meta_path.exists():
            return None
        return json.loads(self.meta_path.read_text())

    def prepare(
        self, spec: SweepSpec, chunk_size: int, resume: bool, num_processes: int = 1
    ) -> tuple[int, str | None]:
        """Check ``DIR`` against this sweep and record it; returns the chunk size to use (a
        resumed sweep keeps its own) and a note for the user, or raises `SweepError`."""
        meta, note = self.meta(), None
        if meta is not None:
            if meta["sha256"] != spec.sha256:
                raise SweepError(
                    f"{self.root}: refusing to {'resume' if resume else 'reuse'}: it holds a "
                    f"sweep of a different sweep file ({meta['source']}, sha256 "
                    f"{meta['sha256'][:12]}…) than {spec.source} (sha256 {spec.sha256[:12]}…); "
                    f"choose another --out or restore the original file"
                )
            if not resume and num_processes == 1:
                raise SweepError(
                    f"{self.root}: already holds this sweep "
                    f"({len(self.finished())}/{meta['n_chunks']} chunks done); "
                    f"pass --resume to continue it or choose another --out"
                )
            if meta["chunk_size"] != chunk_size:
                note = (
                    f"resuming with the sweep's own chunk size {meta['chunk_size']} "
                    f"(not {chunk_size})"
                )
                chunk_size = meta["chunk_size"]
            return chunk_size, note
        n_chunks = -(-spec.n_runs // chunk_size)
        meta = {
            "format": FORMAT,
            "source": spec.source,
            "sha256": spec.sha256,
            "chunk_size": chunk_size,
            "n_runs": spec.n_runs,
            "n_points": spec.n_points,
            "n_chunks": n_chunks,
        }
        atomic_write(self.root / "sweep.toml", spec.text)
        atomic_write(self.meta_path, dumps(meta, indent=1) + "\n")
        return chunk_size, note

    def finished(self) -> set[int]:
        """Chunks whose part file exists (part files are complete by construction)."""
        if not self.parts.exists():
            return set()
        return {int(p.stem.split("-")[1]) for p in self.parts.glob("part-*.csv")}

    def write_part(self, chunk: int, head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
        write_csv(self.part_path(chunk), head, rows)

    def record_session(self, process_id: int, session: dict) -> None:
        """Append one session's timing to this process's log (one writer per file)."""
        path = self.parts / f"process-{process_id}.json"
        sessions = json.loads(path.read_text()) if path.exists() else []
        sessions.append(session)
        atomic_write(path, dumps(sessions, indent=1) + "\n")

    def sessions(self) -> list[dict]:
        out = []
        for path in sorted(self.parts.glob("process-*.json")):
            out.extend(json.loads(path.read_text()))
        return out

    def merge(self) -> Path:
        """Concatenate every part file into ``results.csv`` (run order) and write the manifest.

        Raises `SweepError` naming the missing chunks when the sweep is incomplete."""
        meta = self.meta()
        if meta is None:
            raise SweepError(f"{self.root}: no sweep here (missing {self.meta_path})")
        missing = sorted(set(range(meta["n_chunks"])) - self.finished())
        if missing:
            shown = ", ".join(map(str, missing[:10])) + (" …" if len(missing) > 10 else "")
            raise SweepError(
                f"{self.root}: cannot merge: {len(missing)} of {meta['n_chunks']} "
                f"chunks missing ({shown}); run the sweep again with --resume"
            )
        head, rows = None, []
        for chunk in range(meta["n_chunks"]):
            part_head, part_rows = read_csv(self.part_path(chunk))
            if head is None:
                head = part_head
            elif part_head != head:
                raise SweepError(f"{self.part_path(chunk)}: columns differ from part 0")
            rows.extend(part_rows)
        assert head is not None  # n_chunks >= 1
        runs = [int(row[0]) for row in rows]
        if runs != list(range(meta["n_runs"])):
            raise SweepError(
                f"{self.root}: part files do not hold runs 0..{meta['n_runs'] - 1} "
                f"exactly once; delete {self.parts} and run again"
            )
        write_csv(self.results, head, rows)
        self.write_manifest(meta, rows, head)
        return self.results

    def write_manifest(self, meta: dict, rows: list[list[str]], head: list[str]) -> None:
        import jax

        from masctl import __version__

        text = (self.root / "sweep.toml").read_text()
        sessions = self.sessions()
        latest: dict[int, dict] = {}
        for s in sessions:  # each process's latest session
            latest[s["process_id"]] = s
        rate = sum(s["runs"] / s["seconds"] for s in latest.values() if s["seconds"] > 0)
        diverged = sum(row[head.index("diverged")] == "1" for row in rows)
        manifest = {
            "sweep_file": meta["source"],
            "sweep_sha256": meta["sha256"],
            "sweep_text": text,
            "masctl_version": __version__,
            "jax_version": jax.__version__,
            "python": platform.python_version(),
            "host": platform.node(),
            "devices": sorted({d for s in sessions for d in s["devices"]}),
            "processes": max((s["num_processes"] for s in sessions), default=1),
            "start_time": min((s["start"] for s in sessions), default=None),
            "end_time": _now(),
            "runs": meta["n_runs"],
            "points": meta["n_points"],
            "chunk_size": meta["chunk_size"],
            "chunks": meta["n_chunks"],
            "diverged_runs": diverged,
            "runs_per_second": rate,
            "sessions": sessions,
        }
        atomic_write(self.manifest, dumps(manifest, indent=1) + "\n")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
