"""A run folder: the one store under sweep, search and tune.

It owns the folder's identity record (``parts/<kind>.json``: the identity of
`masctl.files.store.identity` and its digest), the claim of the folder (taken under
``parts/claim.lock``, so two processes started together cannot race between the check and the
record), the no-silent-overwrite rule (a non-empty folder that holds no run of this kind is
refused unless ``force``), self-checking part files (`masctl.files.store.parts`, their end line
carrying the identity digest), tolerant session logs, the atomic merge of verified parts into a
table (a damaged or missing part leaves the previous table as it was), and the manifest.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path

from masctl.base.atomic import ENCODING, atomic_open, atomic_write
from masctl.base.config import ConfigError
from masctl.base.errors import MasctlError
from masctl.base.jsonutil import dumps
from masctl.files.results import csv_text
from masctl.files.store import identity as ident
from masctl.files.store import names
from masctl.files.store.lock import held
from masctl.files.store.parts import part_text, verified

#: Seconds a process waits for another one's claim of a folder (a claim lasts milliseconds).
CLAIM_WAIT = 30.0


class StoreError(ConfigError):
    """A run folder that a command refuses to read or write (the message names the file)."""


class WorkError(MasctlError, RuntimeError):
    """A failure of the file system during work (disk full, ...): the message names the file,
    what is kept and how to resume (``masctl`` exits with status 1)."""


class PartDamaged(StoreError):
    """A part file that failed its verification (``path``, ``problem``)."""

    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: damaged ({problem})")
        self.path, self.problem = path, problem


class RunFolder:
    """The folder of one run of kind ``kind`` ("sweep", "search"); see the module docstring.

    Subclasses set ``kind``, ``format``, ``prefix`` (part file names ``prefix-NNNNNN.csv``),
    ``outputs`` (the files a fresh run writes at the top level, for refusals) and ``error``
    (the exception class of their refusals)."""

    kind = "run"
    format = 1
    prefix = "part"
    unit = "parts"  # what a part holds, in messages: "chunks", "generations"
    merge_hint = ""  # after the command that recomputes missing parts, e.g. ", then merge"
    outputs: tuple[str, ...] = ()
    error: type[ConfigError] = StoreError

    def __init__(self, out_dir: str | Path):
        self.results_sha256: str | None = None  # of the table the last merge wrote
        self.root = Path(out_dir)
        self.parts = self.root / names.PARTS
        self.meta_path = self.parts / names.record_name(self.kind)
        self.results = self.root / names.RESULTS
        self.manifest = self.root / names.MANIFEST

    # --- the identity record ------------------------------------------------------------------

    def meta(self) -> dict | None:
        """The folder's record (None: there is none); refuses an unreadable one by name."""
        try:
            raw = self.meta_path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as err:
            raise self.error(f"{self.meta_path}: unreadable ({err.strerror})") from None
        try:
            meta = json.loads(raw)
        except ValueError as err:
            raise self.error(
                f"{self.meta_path}: unreadable ({err}); it holds the {self.kind}'s identity, so "
                f"the part files cannot be verified: start again in a new --out"
            ) from None
        found = meta.get("format") if isinstance(meta, dict) else None
        if found != self.format or not isinstance(meta.get("identity"), dict):
            raise self.error(
                f"{self.meta_path}: format {found!r}, this masctl reads format {self.format} "
                f"(an older folder, or a damaged record): start a new --out"
            )
        return meta

    def store_id(self, meta: Mapping) -> str:
        """The digest of the folder's identity (what every part's end line carries)."""
        return str(meta["identity_sha256"])

    def refuse_other(self, meta: Mapping, identity: Mapping, verb: str) -> None:
        """Refuse ``identity`` if it is not the folder's, naming what differs."""
        if meta["identity_sha256"] == ident.digest(identity):
            return
        diffs = ident.differences(meta["identity"], dict(identity))
        raise self.error(
            f"{self.root}: refusing to {verb}: it holds another {self.kind} "
            f"({meta.get('source', '?')}); what differs: {ident.describe(diffs)}; "
            f"choose another --out, or run it as it was"
        )

    # --- claiming the folder ------------------------------------------------------------------

    @contextlib.contextmanager
    def claimed(self) -> Iterator[None]:
        """Hold ``parts/claim.lock`` for the block: the folder check and the record of a new
        run happen under it, so that two processes started together cannot race."""
        with held(self.parts / "claim.lock", self.root, self.error, wait=CLAIM_WAIT):
            yield

    def check_folder(self, resume: bool, force: bool = False) -> None:
        """Refuse a ``DIR`` this run must not write into: part files without the record that
        identifies them, or (unless ``force``) a non-empty folder that holds no run of this
        kind. Nothing is written."""
        if self.root.exists() and not self.root.is_dir():
            raise self.error(f"--out {self.root}: exists and is not a folder; choose another --out")
        if self.meta_path.exists():
            return
        orphans = self.finished()
        if orphans:
            raise self.error(
                f"{self.root}: cannot {'resume' if resume else 'start'}: {len(orphans)} part "
                f"file(s) but no {self.meta_path} (it records the {self.kind}'s identity, so "
                f"they cannot be verified); delete {self.parts} to start again, or choose "
                f"another --out"
            )
        if self.foreign() and not force:
            shown = ", ".join(self.foreign()[:5])
            raise self.error(
                f"{self.root}: exists, is not empty ({shown}) and holds no {self.kind} (no "
                f"{self.meta_path}); refusing to write {_listed(self.outputs)} into it: "
                f"choose another --out, or pass --force to write into it anyway"
            )

    def foreign(self) -> list[str]:
        """Entries of ``DIR`` other than a ``parts/`` folder holding only lock files."""
        try:
            entries = sorted(p.name for p in self.root.iterdir())
        except (FileNotFoundError, NotADirectoryError):
            return []
        if names.PARTS in entries and self.parts.is_dir():
            if all(p.suffix == ".lock" for p in self.parts.iterdir()):
                entries.remove(names.PARTS)
        return entries

    def record(self, identity: Mapping, meta: Mapping, files: Mapping[str, str]) -> dict:
        """Write ``files`` (name -> text, at the top level) and the folder's record: ``meta``
        plus the identity and its digest. Returns the record."""
        from masctl.plugins import loaded_plugins

        record = {
            "format": self.format,
            "plugins": loaded_plugins(),  # their sources, for a reader without them
            **meta,
            "identity_sha256": ident.digest(identity),
            "identity": dict(identity),
        }
        try:
            for name, text in files.items():
                atomic_write(self.root / name, text)
            atomic_write(self.meta_path, dumps(record, indent=1) + "\n")
        except OSError as err:
            raise self.error(
                f"{err.filename or self.root}: cannot write there ({err.strerror}); choose "
                f"another --out, or make it writable"
            ) from None
        return record

    # --- part files ---------------------------------------------------------------------------

    def part_path(self, index: int) -> Path:
        return self.parts / f"{self.prefix}-{index:06d}.csv"

    def finished(self) -> set[int]:
        """Indices whose part file exists (by name; `read_part` verifies the content)."""
        if not self.parts.is_dir():
            return set()
        stem = f"{self.prefix}-"
        out = set()
        for p in self.parts.iterdir():
            digits = p.name[len(stem) : -4]
            if p.name.startswith(stem) and p.name.endswith(".csv") and digits.isdigit():
                if len(digits) >= 6:
                    out.add(int(digits))
        return out

    def write_part(
        self, index: int, head: Sequence[str], rows: Sequence[Sequence[str]], meta: Mapping
    ) -> None:
        atomic_write(self.part_path(index), part_text(index, head, rows, self.store_id(meta)))

    def read_part(self, index: int, head: Sequence[str], runs: range, meta: Mapping) -> str:
        """The data lines of a part file after verifying its end line, checksum, identity,
        columns, row count and run ids; `PartDamaged` naming the file otherwise."""
        path = self.part_path(index)
        try:
            raw = path.read_bytes()
        except OSError as err:
            raise PartDamaged(path, f"unreadable: {err.strerror}") from None
        data, problem = verified(raw, index, list(head), runs, self.store_id(meta))
        if problem:
            raise PartDamaged(path, problem)
        return data

    def verify_parts(
        self, indices: Iterable[int], head: Sequence[str], runs_of, meta: Mapping
    ) -> None:
        """Verify the given finished parts; refuse naming every damaged one."""
        damaged = []
        for index in sorted(indices):
            try:
                self.read_part(index, head, runs_of(index), meta)
            except PartDamaged as err:
                damaged.append(err)
        if damaged:
            raise self.error(
                damaged_message(damaged)
                + f"; delete the damaged part file(s) and resume again: their {self.unit} are "
                f"then recomputed (a run's results depend only on the {self.kind} and its seed)"
            )

    def missing(self, total: int, finished: set[int] | None = None) -> list[int]:
        finished = self.finished() if finished is None else finished
        return [i for i in range(total) if i not in finished]

    def merge_parts(
        self, head: Sequence[str], total: int, runs_of, meta: Mapping, again: str
    ) -> tuple[Path, int]:
        """Verify parts ``0 .. total - 1`` and concatenate them into ``results.csv`` (atomically:
        a missing or damaged part raises and leaves the previous table as it was). Returns the
        table's path and its count of diverged runs; ``again`` is the command that recomputes
        missing parts."""
        missing = self.missing(total)
        if missing:
            shown = ", ".join(map(str, itertools.islice(missing, 10)))
            more = " …" if len(missing) > 10 else ""
            raise self.error(
                f"{self.root}: cannot merge: {len(missing)} of {total} {self.unit} missing "
                f"({shown}{more}); run {again}"
            )
        damaged: list[PartDamaged] = []
        diverged = 0
        digest = hashlib.sha256()
        try:
            with atomic_open(self.results) as out:
                for data in self._merged(head, total, runs_of, meta, damaged):
                    out.write(data)
                    digest.update(data.encode())
                    diverged += sum(line.endswith(",1") for line in data.splitlines())
                if damaged:  # leaves the block by an exception: results.csv is not replaced
                    raise self.error(
                        damaged_message(damaged)
                        + f"; {self.results} was not changed. Delete the damaged part file(s), "
                        f"recompute them with {again}{self.merge_hint}"
                    )
        except IsADirectoryError:
            raise self.error(f"{self.results}: is a folder; remove it, then run {again}") from None
        self.results_sha256 = digest.hexdigest()
        return self.results, diverged

    def _merged(
        self, head: Sequence[str], total: int, runs_of, meta: Mapping, damaged: list
    ) -> Iterator[str]:
        """The merged table's text, piece by piece: the header, then the data lines of each
        verified part ``0 .. total - 1``; a damaged part is appended to ``damaged`` instead."""
        yield csv_text(head, [])
        for index in range(total):
            try:
                yield self.read_part(index, head, runs_of(index), meta)
            except PartDamaged as err:
                damaged.append(err)

    def table_plan(self, meta: Mapping) -> tuple[int, Callable[[int], range]]:
        """How many parts the merged table holds and the runs of each (subclasses)."""
        raise NotImplementedError

    def parts_digest(self) -> str:
        """The sha256 of the table that the verified parts merge to (nothing is written); the
        columns are those of part 0, which its checksum and store identity vouch for. Raises
        `StoreError` when the parts cannot vouch for a table (no record, a part missing or
        damaged)."""
        meta = self.meta()
        if meta is None:
            raise self.error(f"no {self.meta_path}")
        total, runs_of = self.table_plan(meta)
        absent = self.missing(total)
        if absent:
            raise self.error(f"{len(absent)} of {total} {self.unit} missing in {self.parts}")
        try:
            with open(self.part_path(0), encoding=ENCODING, newline="") as f:
                head = f.readline().rstrip("\n").split(",")
        except (OSError, UnicodeDecodeError) as err:
            raise PartDamaged(self.part_path(0), f"unreadable: {err}") from None
        damaged: list[PartDamaged] = []
        digest = hashlib.sha256()
        for data in self._merged(head, total, runs_of, meta, damaged):
            digest.update(data.encode())
        if damaged:
            raise self.error(damaged_message(damaged))
        return digest.hexdigest()

    # --- sessions and the manifest ------------------------------------------------------------

    def record_session(self, name: str, session: dict) -> list[dict]:
        """Append one session's timing to ``parts/<name>.json`` (one writer per file; a
        damaged log is started again: it holds timing only). Returns the log."""
        path = self.parts / f"{name}.json"
        sessions = json_list(path)
        sessions.append(session)
        atomic_write(path, dumps(sessions, indent=1) + "\n")
        return sessions

    def sessions(self, pattern: str) -> list[dict]:
        out: list[dict] = []
        for path in sorted(self.parts.glob(pattern)):
            out.extend(s for s in json_list(path) if isinstance(s, dict))
        return out

    def write_manifest(self, manifest: dict) -> Path:
        atomic_write(self.manifest, dumps(manifest, indent=1) + "\n")
        return self.manifest


def run_folder(root: str | Path) -> RunFolder | None:
    """The run folder of kind sweep or search at ``root`` (by its identity record), or None."""
    from masctl.experiments.search.store import SearchStore  # the kinds sit above the store
    from masctl.experiments.sweep.store import SweepStore

    for kind in (SweepStore, SearchStore):
        folder = kind(root)
        if folder.meta_path.is_file():
            return folder
    return None


def check_table(root: str | Path) -> str | None:
    """Refuse ``DIR/results.csv`` unless it is the table its run merged: its sha256 must be the
    one ``DIR/manifest.json`` records or, without a readable manifest, the sha256 of the table
    the verified parts merge to. An edited, truncated, duplicated or replaced table is never
    read as a run's results; a folder with neither record (a table made by hand) is not
    checked, and the note returned says so where a ``sweep.toml`` makes it look like a run's
    (docs/guarantees.md, "Reading a run folder")."""
    root = Path(root)
    path = root / names.RESULTS
    if (path.exists() or path.is_symlink()) and not path.is_file():  # a dangling link too
        raise StoreError(
            f"{path}: not a regular file; remove it, then write the table again from its parts "
            f"(masctl sweep --merge {root}, or masctl search FILE --out {root} --resume)"
        )
    recorded, source = _recorded_digest(root), "the manifest records"
    folder = run_folder(root)
    if recorded is None and folder is None:
        if (root / names.RUN_FILE).is_file():
            return (
                f"note: {path} is not verified: its folder holds neither {names.MANIFEST} nor "
                f"a run's record in {names.PARTS}/, which say what a run merged (read as a "
                f"table made by hand)"
            )
        return None
    actual = file_digest(path)
    again = _again(root, folder)
    if recorded is None:
        assert folder is not None
        try:
            recorded, source = folder.parts_digest(), "its verified parts merge to"
        except ConfigError as err:  # the folder's own error class
            raise StoreError(
                f"{path}: cannot be verified: no readable {root / names.MANIFEST}, and its "
                f"parts cannot vouch for it ({err}); recompute the damaged or missing parts "
                f"and write the table again: {again}"
            ) from None
    if actual != recorded:
        raise StoreError(
            f"{path}: changed since it was merged (sha256 {actual[:12]}…, {source} "
            f"{recorded[:12]}…); write it again from its verified parts: {again}"
        )
    return None


def _recorded_digest(root: Path) -> str | None:
    """The table's sha256 that ``DIR/manifest.json`` records (None: no readable record)."""
    try:
        doc = json.loads((root / names.MANIFEST).read_text(encoding=ENCODING))
    except (OSError, ValueError):
        return None
    recorded = doc.get("results_sha256") if isinstance(doc, dict) else None
    return recorded if isinstance(recorded, str) else None


def _again(root: Path, folder: RunFolder | None) -> str:
    """The command that writes ``DIR/results.csv`` again from its parts."""
    if folder is not None and folder.kind == "search":
        return f"masctl search {root / names.RUN_FILE} --out {root} --resume"
    return f"masctl sweep --merge {root}"


def file_digest(path: Path) -> str:
    """sha256 (hex) of a file's bytes; `StoreError` naming it when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError as err:
        raise StoreError(f"{path}: unreadable ({err.strerror or err})") from None
    return digest.hexdigest()


def _listed(names: Sequence[str]) -> str:
    """``a, b and c``."""
    return ", ".join(names[:-1]) + f" and {names[-1]}" if len(names) > 1 else "".join(names)


def damaged_message(damaged: list[PartDamaged]) -> str:
    shown = "; ".join(str(err) for err in damaged[:10])
    more = f" and {len(damaged) - 10} more" if len(damaged) > 10 else ""
    return f"{len(damaged)} damaged part file(s): {shown}{more}"


def json_list(path: Path) -> list:
    """A JSON list from ``path`` (empty if missing or unreadable: session logs are timing only)."""
    try:
        value = json.loads(path.read_text(encoding=ENCODING))
    except (OSError, ValueError):
        return []
    return value if isinstance(value, list) else []
