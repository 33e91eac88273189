"""Results directory of a sweep: a `masctl.files.store.RunFolder` of kind ``sweep``.

Layout of ``DIR``::

    sweep.toml              the sweep file as run
    parts/sweep.json        the sweep's identity (`sweep_identity`: the resolved sweep and its
                            environment, with its digest), design size and chunk size
    parts/part-NNNNNN.csv   one finished chunk: CSV, then the line
                            ``#masctl-part chunk=N rows=R store=S sha256=H``
                            (`masctl.files.store.parts`)
    parts/process-I.lock    held while process I works on DIR (its pid and host)
    parts/process-I.json    timing of each session of process I
    results.csv             the merged table (one row per run, in run order)
    manifest.json           provenance and throughput

A part file is written to a temporary file and renamed, so it exists only once complete; its last
line makes any later damage (truncation, an edit, an empty file, a part of another sweep)
detectable. ``--resume`` verifies the parts it skips and recomputes exactly the missing ones; the
merge verifies every part before it replaces ``results.csv``, so a damaged part never reaches the
table (docs/guarantees.md).
"""

from __future__ import annotations

import contextlib
import platform
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from masctl.base.atomic import ENCODING
from masctl.base.jsonutil import timestamp
from masctl.experiments.sweep.spec import SweepError, SweepSpec, load_sweep
from masctl.files.results import results_header
from masctl.files.store import identity as ident
from masctl.files.store import names
from masctl.files.store.folder import PartDamaged, RunFolder
from masctl.files.store.identity import ADVICE as IDENTITY_ADVICE
from masctl.files.store.lock import held

FORMAT = 3

__all__ = ["FORMAT", "IDENTITY_ADVICE", "PartDamaged", "SweepStore", "sweep_identity"]


def sweep_identity(spec: SweepSpec, x64: bool) -> dict:
    """The resolved sweep (scenario, axes or design, seeds, fixed parameters; not the file's
    bytes) and the environment (`masctl.files.store.identity.environment`)."""
    return ident.of("sweep", ident.canonical(spec, skip=("source", "text")), x64)


class SweepStore(RunFolder):
    """The results directory of one sweep (see the module docstring for the layout)."""

    kind = "sweep"
    format = FORMAT
    prefix = "part"
    unit = "chunks"
    merge_hint = ", then merge"
    outputs = (names.RUN_FILE, names.RESULTS, names.MANIFEST)
    error = SweepError

    def lock_path(self, process_id: int) -> Path:
        return self.parts / f"process-{process_id}.lock"

    # --- before a sweep starts ----------------------------------------------------------------

    def prepare(
        self,
        spec: SweepSpec,
        chunk_size: int,
        resume: bool,
        identity: dict,
        num_processes: int = 1,
        force: bool = False,
    ) -> tuple[int, str | None]:
        """Claim ``DIR`` for this sweep (under the claim lock: check the folder, compare or
        record the identity); returns the chunk size to use (a resumed sweep keeps its own) and
        a note for the user, or raises `SweepError`."""
        with self.claimed():
            self.check_folder(resume or num_processes > 1, force)
            meta, note = self.meta(), None
            if meta is None:
                meta = {
                    "source": spec.source,
                    "source_sha256": spec.sha256,
                    "chunk_size": chunk_size,
                    "n_runs": spec.n_runs,
                    "n_points": spec.n_points,
                    "n_chunks": -(-spec.n_runs // chunk_size),
                }
                self.record(identity, meta, {names.RUN_FILE: spec.text})
                return chunk_size, None
        self.refuse_other(meta, identity, "resume" if resume else "reuse")
        if not resume and num_processes == 1:
            raise SweepError(
                f"{self.root}: already holds this sweep "
                f"({len(self.finished())}/{meta['n_chunks']} chunks done); "
                f"pass --resume to continue it or choose another --out"
            )
        if meta["chunk_size"] != chunk_size:
            note = (
                f"resuming with the sweep's own chunk size {meta['chunk_size']} (not {chunk_size})"
            )
            chunk_size = meta["chunk_size"]
        return chunk_size, note

    @contextlib.contextmanager
    def lock(self, process_id: int) -> Iterator[None]:
        """Hold ``parts/process-I.lock`` for the block: a second process working on the same
        share of ``DIR`` is refused with the holder's pid; the lock of a process that died on
        this host is taken over."""
        with held(self.lock_path(process_id), self.root, SweepError):
            yield

    # --- part files ---------------------------------------------------------------------------

    def kept(self, n_chunks: int, finished: set[int] | None = None) -> int:
        """How many of chunks ``0 .. n_chunks - 1`` have a part file."""
        finished = self.finished() if finished is None else finished
        return sum(1 for c in finished if c < n_chunks)

    def write_part(  # type: ignore[override]
        self, chunk: int, head: Sequence[str], rows: Sequence[Sequence[str]], meta=None
    ) -> None:
        super().write_part(chunk, head, rows, meta or self._meta())

    def read_part(  # type: ignore[override]
        self, chunk: int, head: Sequence[str], runs: range, meta=None
    ) -> str:
        return super().read_part(chunk, head, runs, meta or self._meta())

    def verify_parts(  # type: ignore[override]
        self, chunks: Iterable[int], head: Sequence[str], meta: dict
    ) -> None:
        super().verify_parts(chunks, head, lambda c: self.runs_of(c, meta), meta)

    def _meta(self) -> dict:
        meta = self.meta()
        if meta is None:
            raise SweepError(f"{self.root}: no sweep here (missing {self.meta_path})")
        return meta

    def table_plan(self, meta):
        return meta["n_chunks"], lambda c: self.runs_of(c, meta)

    @staticmethod
    def runs_of(chunk: int, meta: dict) -> range:
        size = meta["chunk_size"]
        return range(chunk * size, min((chunk + 1) * size, meta["n_runs"]))

    # --- sessions, merge, manifest ------------------------------------------------------------

    def record_session(self, process_id: int, session: dict) -> list[dict]:  # type: ignore[override]
        """Append one session's timing to this process's log (one writer per file)."""
        return super().record_session(f"process-{process_id}", session)

    def sessions(self, pattern: str = "process-*.json") -> list[dict]:
        return super().sessions(pattern)

    def merge(self) -> Path:
        """Verify every part file and concatenate them into ``results.csv`` (run order), then
        write the manifest. Raises `SweepError` naming missing or damaged parts; the previous
        ``results.csv``, if any, is then left as it was."""
        meta = self._meta()
        spec = self.spec(meta)
        head = results_header(spec.columns(), spec.scenario.n_agents)
        again = f"masctl sweep {self.root / names.RUN_FILE} --out {self.root} --resume"
        if meta["identity"]["environment"]["precision"] == "float64":
            again += " --x64"
        results, diverged = self.merge_parts(
            head, meta["n_chunks"], lambda c: self.runs_of(c, meta), meta, again
        )
        self.write_sweep_manifest(meta, diverged)
        return results

    def spec(self, meta: dict) -> SweepSpec:
        """The sweep as recorded in ``DIR/sweep.toml``, checked against ``parts/sweep.json``."""
        path = self.root / names.RUN_FILE
        try:
            spec = load_sweep(path)
        except OSError as err:
            raise SweepError(f"{path}: unreadable ({err.strerror}); restore it") from None
        now = ident.canonical(spec, skip=("source", "text"))
        diffs = ident.differences(meta["identity"]["spec"], now)
        if diffs:
            raise SweepError(
                f"{path}: changed since the sweep started ({ident.describe(diffs)}); restore it"
            )
        return spec

    def write_sweep_manifest(self, meta: dict, diverged: int) -> None:
        import jax

        from masctl import __version__

        text = (self.root / names.RUN_FILE).read_text(encoding=ENCODING)
        sessions = self.sessions()
        latest: dict[int, dict] = {}
        for s in sessions:  # each process's latest session
            latest[s.get("process_id", 0)] = s
        rate = sum(
            s.get("runs", 0) / s["seconds"] for s in latest.values() if s.get("seconds", 0) > 0
        )
        self.write_manifest(
            {
                "sweep_file": meta["source"],
                "sweep_sha256": meta["source_sha256"],
                "sweep_text": text,
                "identity_sha256": meta["identity_sha256"],
                "identity": meta["identity"],
                "masctl_version": __version__,
                "jax_version": jax.__version__,
                "python": platform.python_version(),
                "host": platform.node(),
                "devices": sorted({d for s in sessions for d in s.get("devices", [])}),
                "processes": max((s.get("num_processes", 1) for s in sessions), default=1),
                "start_time": min((s["start"] for s in sessions if "start" in s), default=None),
                "end_time": timestamp(),
                "runs": meta["n_runs"],
                "points": meta["n_points"],
                "chunk_size": meta["chunk_size"],
                "chunks": meta["n_chunks"],
                "diverged_runs": diverged,
                "results_sha256": self.results_sha256,
                "runs_per_second": rate,
                "sessions": sessions,
            }
        )
