"""Output folders and files of the commands: no silent overwrites.

One rule for every path a command writes: it replaces only what masctl wrote there, and
anything else only with ``--force``.

* A command that writes a folder (``reproduce --out``, ``simulate --plot``) claims it first
  with `claim_folder`: a missing or empty folder is created, a folder that this command wrote
  before (its marker ``.masctl.json`` names the command) is reused with a note, and any other
  non-empty folder is refused unless ``force``. The claim writes the marker at once, so an
  unwritable place fails before any work.
* A command that writes a single file (``scenario --plot``, ``pareto``'s front table and
  figure) claims it with `claim_file`: a missing file, or one this command wrote (a figure
  whose stamp `figure_of` recognises, a table its reader recognises), may be replaced; any
  other file is refused unless ``force``, and a folder always.
* Run folders (``sweep``, ``search``) are claimed by their identity record
  (`masctl.files.store.folder.RunFolder.check_folder`), a tune folder by its checkpoint
  (`masctl.experiments.tune.checkpoint.prepare_directory`), on the same rule.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

from masctl.base.atomic import ENCODING, atomic_write
from masctl.base.config import ConfigError
from masctl.base.jsonutil import dumps

MARKER = ".masctl.json"


class OutputError(ConfigError):
    """An output folder or file that a command refuses to write."""


def writer_of(folder: str | Path) -> str | None:
    """The command recorded in a folder's marker (None: no readable marker)."""
    try:
        doc = json.loads((Path(folder) / MARKER).read_text(encoding=ENCODING))
    except (OSError, ValueError):
        return None
    return doc.get("command") if isinstance(doc, dict) else None


def claim_folder(
    folder: str | Path, command: str, force: bool = False, flag: str = "--out"
) -> Path:
    """Create or reuse ``folder`` for ``command`` (e.g. ``"masctl reproduce"``); raises
    `OutputError` for a non-empty folder this command did not write (unless ``force``) or an
    unwritable place. Prints a note on stderr when earlier outputs will be replaced."""
    from masctl import __version__

    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{flag} {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        writer = writer_of(path)
        if writer == command:
            print(f"note: replacing the earlier outputs of {command} in {path}", file=sys.stderr)
        elif not force:
            who = f"was written by {writer}" if writer else f"holds no {MARKER} of masctl"
            raise OutputError(
                f"{flag} {path}: the folder is not empty and {who}; refusing to write "
                f"{command}'s files into it: choose another folder, or pass --force"
            )
    try:
        path.mkdir(parents=True, exist_ok=True)
        atomic_write(
            path / MARKER, dumps({"command": command, "masctl_version": __version__}) + "\n"
        )
    except OSError as err:
        raise OutputError(f"{flag} {path}: cannot write there ({err.strerror})") from None
    return path


def claim_file(
    path: str | Path,
    ours: Callable[[Path], object],
    what: str,
    force: bool = False,
    flag: str = "--out",
    *,
    reason: str | None = None,
    allowed: str = "give the path of a file",
) -> Path:
    """Check, before any work, that ``path`` may be written: it is missing, or ``ours(path)``
    (true, or a reader's result without an error) says this command wrote it (``what`` names
    such a file: "a front figure of masctl pareto"), or ``force``. Raises `OutputError` for a
    folder (``allowed`` says what to give instead), or for any other existing file without
    ``force`` (``reason`` replaces "is not WHAT" where the command knows better why, e.g. a
    format that holds no mark of its writer). Creates nothing."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{flag} {path}: is a folder; {allowed}")
    if (path.exists() or path.is_symlink()) and not force and not _owned(ours, path):
        raise OutputError(
            f"{flag} {path}: exists and {reason or f'is not {what}'}; refusing to overwrite it: "
            f"choose another file, or pass --force"
        )
    return path


def _owned(ours: Callable[[Path], object], path: Path) -> bool:
    try:
        return bool(ours(path))
    except Exception:  # noqa: BLE001 - a file its reader cannot read is not one of ours
        return False


def figure_of(title: str) -> Callable[[Path], bool]:
    """Whether a file is a figure masctl saved with ``title`` (`masctl.analysis.plots.canvas.save`'s
    stamp, which `masctl.analysis.plots.canvas.figure_title` reads back)."""

    def ours(path: Path) -> bool:
        from masctl.analysis.plots.canvas import figure_title

        return figure_title(path) == title

    return ours


def figure_file(path: str | Path, flag: str, others: tuple[str, ...] = ()) -> Path:
    """Where a figure meant for ``path`` is written (`masctl.analysis.plots.canvas.figure_path`: the
    ``--format`` replaces the extension), refusing an extension that names no figure format;
    ``others``: what else the option accepts, for the message (``(".html",)``)."""
    from masctl.analysis.plots.canvas import FORMATS, figure_path

    out = figure_path(path)
    if out.suffix.lower().lstrip(".") not in FORMATS:
        kinds = [f".{f}" for f in FORMATS] + list(others)
        allowed = ", ".join(kinds[:-1]) + f" or {kinds[-1]}"
        raise OutputError(f"{flag} {path}: allowed: a {allowed} file")
    return out
