"""The output directory of `masctl tune` and its checkpoint ``DIR/checkpoint.npz`` (docs/tuning.md,
"Kill and resume").

A tune refuses a non-empty directory unless told to resume or replace it (`prepare_directory`).

It holds the loop's whole state after a finished step (`masctl.experiments.tune.optimise.TuneRun`:
the iterates, the per-step estimates, which rows are frozen, the optimiser state's leaves, the
step times) and the identity of the tune that produced it (`tune_identity`: every setting of
the resolved spec in the canonical form of `masctl.files.store.identity`, and the environment:
precision, versions, XLA flags, plug-ins), with its digest. It is written atomically after every
step, so a killed tune loses at most the step in flight; the archive's per-member CRCs make
later damage (truncation, an edit, an empty file) detectable, and ``--resume`` refuses a damaged
checkpoint by name, and one whose identity differs from the tune it is given, naming what
differs. The arrays keep their dtypes, so a resumed tune continues bit for bit. The folder is
held under ``DIR/.tune.lock`` while a tune works in it (`masctl.files.store.lock`).
"""

from __future__ import annotations

import io
import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from masctl.base.atomic import atomic_write
from masctl.experiments.tune.optimise import TuneRun
from masctl.experiments.tune.spec import TuneError, TuneSpec
from masctl.files.store import identity as ident
from masctl.files.store import names

#: File name of the checkpoint inside a tune's output directory.
NAME = names.CHECKPOINT
FORMAT = 2

#: The lock held while a tune works in its folder.
LOCK = ".tune.lock"
_ARRAYS = ("iterates", "J", "mae", "triggers", "grad_norm", "recorded", "active")


def save(path: str | Path, spec: TuneSpec, run: TuneRun) -> None:
    """Write ``run`` and ``spec``'s identity to ``path`` atomically."""
    arrays = {name: getattr(run, name) for name in _ARRAYS}
    arrays |= {f"opt_{i}": leaf for i, leaf in enumerate(run.opt_state)}
    identity = tune_identity(spec)
    meta = {
        "format": FORMAT,
        "identity_sha256": ident.digest(identity),
        "identity": identity,
        "stopped": run.stopped,
        "seconds": run.seconds,
        "opt_leaves": len(run.opt_state),
    }
    buffer = io.BytesIO()
    np.savez(buffer, meta=np.asarray(json.dumps(meta)), **arrays)
    atomic_write(path, buffer.getvalue())


def load(path: str | Path, spec: TuneSpec) -> TuneRun:
    """The `TuneRun` saved at ``path``; a `TuneError` if it is unreadable or damaged, or was
    written for another tune (naming the settings that differ)."""
    damaged = (
        "; it is damaged: delete it and run again without --resume (with --force: the "
        "steps it held are computed again), or choose another --out"
    )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        meta = json.loads(str(arrays.pop("meta")))
        if not isinstance(meta, dict):
            raise ValueError("no record of the tune")
    except OSError as err:
        raise TuneError(
            f"{path}: cannot read the tune checkpoint ({err.strerror or err})"
        ) from None
    except Exception as err:  # noqa: BLE001 - any damage: truncated, empty, edited, not a zip
        reason = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        raise TuneError(f"{path}: cannot read the tune checkpoint ({reason}){damaged}") from None
    if meta.get("format") != FORMAT or not isinstance(meta.get("identity"), dict):
        raise TuneError(
            f"{path}: checkpoint format {meta.get('format')!r}, expected {FORMAT} (an older "
            f"tune): start it again with --force, or choose another --out"
        )
    now = tune_identity(spec)
    if meta.get("identity_sha256") != ident.digest(now):
        diffs = ident.differences(meta["identity"], now)
        shown = ident.describe(diffs) if diffs else "its record does not match its digest"
        raise TuneError(
            f"{path}: refusing to resume: the checkpoint was written by another tune "
            f"({shown}); resume with the same tuning file and options, or choose another --out"
        )
    missing = [n for n in _ARRAYS if n not in arrays]
    missing += [
        f"opt_{i}" for i in range(int(meta.get("opt_leaves", 0))) if f"opt_{i}" not in arrays
    ]
    if missing:
        raise TuneError(
            f"{path}: cannot read the tune checkpoint (no {', '.join(missing)}){damaged}"
        )
    return TuneRun(
        **{name: arrays[name] for name in _ARRAYS},
        opt_state=[arrays[f"opt_{i}"] for i in range(meta["opt_leaves"])],
        stopped=meta["stopped"],
        seconds=list(meta["seconds"]),
    )


def settings(spec: TuneSpec) -> dict:
    """Every field of ``spec`` in the canonical form of `masctl.files.store.identity` (scenarios as
    their fields, recursively): what a checkpoint records, so that ``--resume`` refuses a file
    or options that differ."""
    return {item.name: ident.canonical(getattr(spec, item.name)) for item in fields(spec)}


def tune_identity(spec: TuneSpec) -> dict:
    """The identity of a tune: `settings` and the environment (precision, versions, XLA flags,
    plug-ins)."""
    return ident.of("tune", settings(spec), spec.x64)


#: Files `masctl tune` writes into its output directory (``--force`` replaces only these).
OUTPUTS = (names.TUNED, names.HISTORY, "tuning.png", "tuning.pdf", "tuning.svg", NAME)


def prepare_directory(out: Path, spec: TuneSpec, resume: bool, force: bool) -> TuneRun | None:
    """Check the output directory before any work: the checkpointed `TuneRun` to continue
    (``resume``), or None for a fresh tune into a new or empty ``out`` (``force``: a non-empty
    one, whose earlier outputs are removed first). A `TuneError` otherwise."""
    if resume and force:
        raise TuneError("--resume and --force exclude each other: resume a tune or replace it")
    if out.exists() and not out.is_dir():
        raise TuneError(f"--out {out}: exists and is not a directory; choose another --out")
    path = out / NAME
    held = sorted(p.name for p in out.iterdir() if p.name != LOCK) if out.exists() else []
    if resume:
        if not path.exists():
            again = "with --force instead (it replaces the tune's outputs there)" if held else ""
            raise TuneError(
                f"--out {out}: nothing to resume (no {NAME} there); run without --resume"
                + (f" {again}" if again else "")
            )
        return load(path, spec)
    if held and not force:
        shown = ", ".join(held[:5]) + (", …" if len(held) > 5 else "")
        hint = "--resume to continue the tune checkpointed there, " if path.exists() else ""
        raise TuneError(
            f"--out {out}: not empty ({shown}); masctl tune does not overwrite it: pass {hint}"
            f"--force to replace its outputs, or choose another --out"
        )
    for name in OUTPUTS if force else ():
        (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    return None
