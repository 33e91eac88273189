"""Output folders and files of the commands: no silent overwrites.

A command that writes a folder (``reproduce --out``, ``simulate --plot``) claims it first with
`claim_folder`: a missing or empty folder is created, a folder that this command wrote before
(its marker ``.masctl.json`` names the command) is reused with a note, and any other non-empty
folder is refused unless ``force``. The claim writes the marker at once, so an unwritable place
fails before any work. (``masctl sweep`` recognises its folders by ``parts/sweep.json``,
`masctl.sweep.store.SweepStore.check_folder`.)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from masctl.atomic import atomic_write
from masctl.config import ConfigError
from masctl.jsonutil import dumps

MARKER = ".masctl.json"


class OutputError(ConfigError):
    """An output folder or file that a command refuses to write."""


def writer_of(folder: str | Path) -> str | None:
    """The command recorded in a folder's marker (None: no readable marker)."""
    try:
        doc = json.loads((Path(folder) / MARKER).read_text())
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
