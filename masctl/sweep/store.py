"""Results directory of a sweep: self-checking part files, the sweep's identity, one lock per
process, a verified merge and the manifest.

Layout of ``DIR``::

    sweep.toml              the sweep file as run
    parts/sweep.json        the sweep's identity (the file's sha256, precision, versions,
                            platform, XLA flags), design size and chunk size
    parts/part-NNNNNN.csv   one finished chunk: CSV, then the line
                            ``#masctl-part chunk=N rows=R sha256=H`` (H: sha256 of the text above)
    parts/process-I.lock    held while process I works on DIR (its pid and host)
    parts/process-I.json    timing of each session of process I
    results.csv             the merged table (one row per run, in run order)
    manifest.json           provenance and throughput

A part file is written to a temporary file and renamed, so it exists only once complete; its last
line makes any later damage (truncation, an edit, an empty file) detectable. ``--resume``
verifies the parts it skips and recomputes exactly the missing ones; the merge verifies every
part before it replaces ``results.csv``, so a damaged part never reaches the table
(docs/guarantees.md).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import platform
import re
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from masctl.jsonutil import dumps, timestamp
from masctl.results import atomic_open, atomic_write, csv_text, results_header
from masctl.sweep.lock import held
from masctl.sweep.parts import part_text, verified
from masctl.sweep.spec import SweepError, SweepSpec, load_sweep

FORMAT = 2
_PART = re.compile(r"^part-(\d{6,})\.csv$")

#: How to match each entry of a sweep's identity when a resume differs in it.
IDENTITY_ADVICE = {
    "precision": "resume with the precision it was started with (--x64 is float64)",
    "masctl": "finish it with that masctl version, or start a new --out",
    "jax": "finish it with that JAX version, or start a new --out",
    "jaxlib": "finish it with that jaxlib version, or start a new --out",
    "platform": "finish it on that platform, or start a new --out",
    "xla_flags": "resume with the same XLA_FLAGS (they change the compiled code's rounding)",
}


class PartDamaged(SweepError):
    """A part file that failed its verification (``path``, ``problem``)."""

    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: damaged ({problem})")
        self.path, self.problem = path, problem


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

    def lock_path(self, process_id: int) -> Path:
        return self.parts / f"process-{process_id}.lock"

    def meta(self) -> dict | None:
        if not self.meta_path.exists():
            return None
        try:
            meta = json.loads(self.meta_path.read_text())
        except (OSError, ValueError) as err:
            raise SweepError(
                f"{self.meta_path}: unreadable ({err}); it holds the sweep's identity, so the "
                f"part files cannot be verified: start again in a new --out"
            ) from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            found = meta.get("format") if isinstance(meta, dict) else None
            raise SweepError(
                f"{self.meta_path}: format {found}, this masctl reads format {FORMAT} (older "
                f"folders do not record the precision of their rows): start a new --out"
            )
        return meta

    # --- before a sweep starts ----------------------------------------------------------------

    def check_folder(self, resume: bool, force: bool = False) -> None:
        """Refuse a ``DIR`` this sweep must not write into: part files without the
        ``parts/sweep.json`` that identifies them, or (unless ``force``) a non-empty folder that
        is not a sweep folder. Nothing is written."""
        if self.meta_path.exists():
            return
        orphans = self.finished()
        if orphans:
            raise SweepError(
                f"{self.root}: cannot {'resume' if resume else 'start'}: {len(orphans)} part "
                f"file(s) but no {self.meta_path} (it records the sweep's identity, so they cannot "
                f"be verified); delete {self.parts} to start again, or choose another --out"
            )
        if self.root.is_dir() and any(self.root.iterdir()) and not force:
            raise SweepError(
                f"{self.root}: exists, is not empty and holds no sweep (no {self.meta_path}); "
                f"refusing to write sweep.toml, results.csv and manifest.json into it: choose "
                f"another --out, or pass --force to write into it anyway"
            )

    def prepare(
        self,
        spec: SweepSpec,
        chunk_size: int,
        resume: bool,
        identity: dict,
        num_processes: int = 1,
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
            for key, value in identity.items():
                old = meta["identity"].get(key)
                if old != value:
                    raise SweepError(
                        f"{self.root}: refusing to {'resume' if resume else 'reuse'}: its "
                        f"{key} is {old!r}, this run's is {value!r}; "
                        f"{IDENTITY_ADVICE.get(key, 'start a new --out')}"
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
        meta = {
            "format": FORMAT,
            "source": spec.source,
            "sha256": spec.sha256,
            "identity": identity,
            "chunk_size": chunk_size,
            "n_runs": spec.n_runs,
            "n_points": spec.n_points,
            "n_chunks": -(-spec.n_runs // chunk_size),
        }
        atomic_write(self.root / "sweep.toml", spec.text)
        atomic_write(self.meta_path, dumps(meta, indent=1) + "\n")
        return chunk_size, note

    @contextlib.contextmanager
    def lock(self, process_id: int) -> Iterator[None]:
        """Hold ``parts/process-I.lock`` for the block: a second process working on the same
        share of ``DIR`` is refused with the holder's pid; the lock of a process that died on
        this host is taken over."""
        with held(self.lock_path(process_id), self.root):
            yield

    # --- part files ---------------------------------------------------------------------------

    def finished(self) -> set[int]:
        """Chunks whose part file exists (by name; `read_part` verifies the content)."""
        if not self.parts.is_dir():
            return set()
        return {int(m[1]) for p in self.parts.iterdir() if (m := _PART.match(p.name))}

    def kept(self, n_chunks: int, finished: set[int] | None = None) -> int:
        """How many of chunks ``0 .. n_chunks - 1`` have a part file."""
        finished = self.finished() if finished is None else finished
        return sum(1 for c in finished if c < n_chunks)

    def write_part(self, chunk: int, head: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
        atomic_write(self.part_path(chunk), part_text(chunk, head, rows))

    def read_part(self, chunk: int, head: Sequence[str], runs: range) -> str:
        """The data lines of a part file after verifying its end line, checksum, columns, row
        count and run ids; `PartDamaged` naming the file otherwise."""
        path = self.part_path(chunk)
        try:
            raw = path.read_bytes()
        except OSError as err:
            raise PartDamaged(path, f"unreadable: {err.strerror}") from None
        data, problem = verified(raw, chunk, list(head), runs)
        if problem:
            raise PartDamaged(path, problem)
        return data

    def verify_parts(self, chunks: Iterable[int], head: Sequence[str], meta: dict) -> None:
        """Verify the given finished chunks; refuse naming every damaged one."""
        damaged = []
        for chunk in sorted(chunks):
            try:
                self.read_part(chunk, head, self.runs_of(chunk, meta))
            except PartDamaged as err:
                damaged.append(err)
        if damaged:
            raise SweepError(
                _damaged_message(damaged)
                + "; delete the damaged part file(s) and resume again: their chunks are then "
                "recomputed (a run's results depend only on the sweep and its seed)"
            )

    @staticmethod
    def runs_of(chunk: int, meta: dict) -> range:
        size = meta["chunk_size"]
        return range(chunk * size, min((chunk + 1) * size, meta["n_runs"]))

    # --- sessions, merge, manifest ------------------------------------------------------------

    def record_session(self, process_id: int, session: dict) -> None:
        """Append one session's timing to this process's log (one writer per file)."""
        path = self.parts / f"process-{process_id}.json"
        sessions = _json_list(path)
        sessions.append(session)
        atomic_write(path, dumps(sessions, indent=1) + "\n")

    def sessions(self) -> list[dict]:
        out = []
        for path in sorted(self.parts.glob("process-*.json")):
            out.extend(_json_list(path))
        return out

    def merge(self) -> Path:
        """Verify every part file and concatenate them into ``results.csv`` (run order), then
        write the manifest. Raises `SweepError` naming missing or damaged parts; the previous
        ``results.csv``, if any, is then left as it was."""
        meta = self.meta()
        if meta is None:
            raise SweepError(f"{self.root}: no sweep here (missing {self.meta_path})")
        spec = self.spec(meta)
        finished, n_chunks = self.finished(), meta["n_chunks"]
        n_missing = n_chunks - self.kept(n_chunks, finished)
        if n_missing:
            first = itertools.islice((c for c in range(n_chunks) if c not in finished), 10)
            shown = ", ".join(map(str, first)) + (" …" if n_missing > 10 else "")
            raise SweepError(
                f"{self.root}: cannot merge: {n_missing} of {n_chunks} "
                f"chunks missing ({shown}); run the sweep again with --resume"
            )
        head = results_header(spec.columns(), spec.scenario.n_agents)
        damaged, diverged = [], 0
        with atomic_open(self.results) as out:
            out.write(csv_text(head, []))
            for chunk in range(meta["n_chunks"]):
                try:
                    data = self.read_part(chunk, head, self.runs_of(chunk, meta))
                except PartDamaged as err:
                    damaged.append(err)
                    continue
                out.write(data)
                diverged += sum(line.endswith(",1") for line in data.splitlines())
            if damaged:  # leaves the block by an exception: results.csv is not replaced
                raise SweepError(
                    _damaged_message(damaged)
                    + f"; {self.results} was not changed. Delete the damaged part file(s), "
                    f"recompute them with masctl sweep {self.root / 'sweep.toml'} --out "
                    f"{self.root} --resume, then merge"
                )
        self.write_manifest(meta, diverged)
        return self.results

    def spec(self, meta: dict) -> SweepSpec:
        """The sweep as recorded in ``DIR/sweep.toml``, checked against ``parts/sweep.json``."""
        spec = load_sweep(self.root / "sweep.toml")
        if spec.sha256 != meta["sha256"]:
            raise SweepError(
                f"{self.root / 'sweep.toml'}: changed since the sweep started (sha256 "
                f"{spec.sha256[:12]}…, recorded {meta['sha256'][:12]}…); restore it"
            )
        return spec

    def write_manifest(self, meta: dict, diverged: int) -> None:
        import jax

        from masctl import __version__

        text = (self.root / "sweep.toml").read_text()
        sessions = self.sessions()
        latest: dict[int, dict] = {}
        for s in sessions:  # each process's latest session
            latest[s["process_id"]] = s
        rate = sum(s["runs"] / s["seconds"] for s in latest.values() if s["seconds"] > 0)
        manifest = {
            "sweep_file": meta["source"],
            "sweep_sha256": meta["sha256"],
            "sweep_text": text,
            "identity": meta["identity"],
            "masctl_version": __version__,
            "jax_version": jax.__version__,
            "python": platform.python_version(),
            "host": platform.node(),
            "devices": sorted({d for s in sessions for d in s["devices"]}),
            "processes": max((s["num_processes"] for s in sessions), default=1),
            "start_time": min((s["start"] for s in sessions), default=None),
            "end_time": timestamp(),
            "runs": meta["n_runs"],
            "points": meta["n_points"],
            "chunk_size": meta["chunk_size"],
            "chunks": meta["n_chunks"],
            "diverged_runs": diverged,
            "runs_per_second": rate,
            "sessions": sessions,
        }
        atomic_write(self.manifest, dumps(manifest, indent=1) + "\n")


def _damaged_message(damaged: list[PartDamaged]) -> str:
    shown = "; ".join(str(err) for err in damaged[:10])
    more = f" and {len(damaged) - 10} more" if len(damaged) > 10 else ""
    return f"{len(damaged)} damaged part file(s): {shown}{more}"


def _json_list(path: Path) -> list:
    """A JSON list from ``path`` (empty if missing or unreadable: session logs are timing only)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    return value if isinstance(value, list) else []
