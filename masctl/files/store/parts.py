"""The part file format of a run folder: CSV of one chunk's (or one generation's) rows, then one
end line ``#masctl-part chunk=N rows=R store=S sha256=H``: H is the sha256 of the text above it,
S the first 16 hex digits of the folder's identity digest (`masctl.files.store.identity.digest`).

The end line makes a part self-validating: a truncated, emptied or edited file fails
`verified`, and so does a sound part of another chunk (its index, row count and run ids are
checked against what the chunk must hold) or of another run (its store identity).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

from masctl.files.results import csv_text

TRAILER = "#masctl-part"

#: Hex digits of the identity digest that a part's end line carries.
STORE_DIGITS = 16


def part_text(chunk: int, head: Sequence[str], rows: Sequence[Sequence[str]], store: str) -> str:
    """The text of chunk ``chunk``'s part file of the folder whose identity digest is
    ``store``."""
    body = csv_text(head, rows)
    digest = hashlib.sha256(body.encode()).hexdigest()
    return (
        body + f"{TRAILER} chunk={chunk} rows={len(rows)} store={store[:STORE_DIGITS]} "
        f"sha256={digest}\n"
    )


def verified(
    raw: bytes, chunk: int, head: list[str], runs: range, store: str
) -> tuple[str, str | None]:
    """(data lines, None) of a sound part file, or ("", what is wrong)."""
    if not raw:
        return "", "empty file"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return "", "not UTF-8 text"
    body, _, last = text[:-1].rpartition("\n")
    fields = dict(f.split("=", 1) for f in last.split()[1:] if "=" in f)
    if not text.endswith("\n") or not last.startswith(TRAILER + " ") or "sha256" not in fields:
        return "", "no end line: the file is incomplete"
    body += "\n"
    if hashlib.sha256(body.encode()).hexdigest() != fields["sha256"]:
        return "", "checksum mismatch: changed after it was written"
    if fields.get("store") != store[:STORE_DIGITS]:
        return "", (
            f"it belongs to another run (store identity {fields.get('store')}, this folder's "
            f"{store[:STORE_DIGITS]})"
        )
    if fields.get("chunk") != str(chunk):
        return "", f"it holds chunk {fields.get('chunk')}, not {chunk}"
    header, _, data = body.partition("\n")
    lines = data.splitlines()
    if header.split(",") != head:
        return "", "its columns differ from the run's"
    if len(lines) != len(runs) or fields.get("rows") != str(len(runs)):
        return "", f"{len(lines)} rows, expected {len(runs)}"
    for line, run in zip(lines, runs):
        cells = line.split(",")
        if len(cells) != len(head) or cells[0] != str(run):
            return "", f"row of run {run} malformed"
    return data, None
