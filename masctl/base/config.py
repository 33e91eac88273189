"""Reading and checking masctl's text files (scenario, sweep, tuning and search files, CSV edge
lists): one bounded UTF-8 reader (`read_text`) and one set of checks, so that every file refuses
bad input the same way, with a one-line message that names the file, the key, the value and what
is allowed (long values cut, long lists counted), before anything runs."""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn

from masctl.base.errors import MasctlError


class ConfigError(MasctlError, ValueError):
    """A file, table or key that masctl refuses (the base of `SweepError` and `TuneError`)."""


#: Noise seeds are 32-bit: ``jax.random.key(seed)`` of larger values wraps around.
SEED_LIMIT = 2**32


#: The largest text file masctl reads (a TOML file, a CSV edge list): 16 MiB, about 5 s of
#: parsing. A larger file, or anything that is not a regular file (``/dev/zero``, a pipe, a
#: folder), is refused before it is read.
MAX_TEXT_BYTES = 16 << 20

#: Byte order marks of the encodings a spreadsheet program may save text in (UTF-8's is skipped).
_BOMS = {
    b"\xff\xfe\x00\x00": "UTF-32",
    b"\x00\x00\xfe\xff": "UTF-32",
    b"\xff\xfe": "UTF-16",
    b"\xfe\xff": "UTF-16",
}


def read_text(path: str | Path, error: type[ConfigError] = ConfigError, what: str = "file") -> str:
    """The text of a UTF-8 file (a leading byte order mark skipped, CRLF line ends kept for the
    parser), or ``error`` naming the file: missing, not a regular file, over `MAX_TEXT_BYTES`,
    unreadable, or not UTF-8 (UTF-16 and Latin-1 named as such)."""
    path = Path(path)
    raw = _read_bytes(path, error, what)
    for bom, encoding in _BOMS.items():
        if raw.startswith(bom):
            raise error(f"{path}: {encoding} text; save the {what} as UTF-8")
    if b"\x00" in raw:  # valid UTF-8, but no text file holds it: UTF-16 without a BOM
        raise error(
            f"{path}: a NUL byte at offset {raw.index(0)}, not text (UTF-16?); save the {what} "
            f"as UTF-8"
        )
    try:
        return raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: not UTF-8 text (invalid byte at offset {err.start}); save the {what} as UTF-8"
        ) from None


def _read_bytes(path: Path, error: type[ConfigError], what: str) -> bytes:
    """At most `MAX_TEXT_BYTES` of a regular file. Opened without blocking and checked on the
    open descriptor, so that a pipe, a device or a file swapped for one after a look never
    blocks or streams forever."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise error(f"{path}: the {what} does not exist") from None
    except OSError as err:
        raise error(f"{path}: cannot read the {what} ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise error(f"{path}: {kind}; allowed: a {what} (a regular file)")
        if info.st_size > MAX_TEXT_BYTES:
            raise error(f"{path}: {_size(info.st_size)}; allowed: a {what} of at most {_size()}")
    except BaseException:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as fh:
        try:
            raw = fh.read(MAX_TEXT_BYTES + 1)
        except OSError as err:
            raise error(f"{path}: cannot read the {what} ({err.strerror})") from None
    if len(raw) > MAX_TEXT_BYTES:
        raise error(f"{path}: over {_size()}; allowed: a {what} of at most {_size()}")
    return raw


def _size(n: int | None = None) -> str:
    n = MAX_TEXT_BYTES if n is None else n
    return f"{n / (1 << 20):.3g} MiB" if n >= 1 << 20 else f"{n:,} bytes"


def read_toml(
    path: str | Path, error: type[ConfigError] = ConfigError, what: str = "file"
) -> tuple[str, dict[str, Any]]:
    """The text and the parsed document of a TOML file (`read_text`), or ``error`` naming the
    file: missing, unreadable, too large, not UTF-8, or malformed TOML."""
    text = read_text(path, error, what)
    return text, parse_toml(text, str(path), error)


def parse_toml(text: str, source: str, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """``tomllib.loads`` with a `ConfigError` naming ``source`` for malformed TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{source}: malformed TOML: {err}") from None


def _shown(values: Iterable[Any]) -> str:
    return ", ".join(repr(v) if isinstance(v, str) else str(v) for v in values)


#: A number as text, ASCII only: a decimal (``1``, ``-2.5``, ``3e-1``). `int` and `float` also
#: read ``"1_0"`` and non-ASCII digits (``"١"``, ``"１"``), which no input of masctl means.
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


#: How many items a message lists before it counts the rest (`listed`).
LISTED = 5


def listed(items: Iterable[Any], limit: int = LISTED) -> str:
    """``"1, 2, 3"``, or the first ``limit`` items and a count: ``"1, 2, 3, 4, 5 and 995 more"``
    (a message that names many agents stays one short line)."""
    items = list(items)
    head = ", ".join(str(v) for v in items[:limit])
    return head if len(items) <= limit else f"{head} and {len(items) - limit:,} more"


def key_text(key: Any) -> str:
    """A key as a message shows it: bare when short and printable, else `shown_value`."""
    if isinstance(key, str) and key.isprintable() and len(key) <= 60:
        return key
    return shown_value(key)


def shown_value(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters (a hostile value may be huge)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}... ({len(text):,} characters)"


class Checker:
    """Checks of one file's values; every failure is ``error("{source}: {key}: {message}")``."""

    def __init__(self, source: str, error: type[ConfigError] = ConfigError):
        self.source = source
        self.error = error

    def fail(self, key: str, message: str) -> NoReturn:
        raise self.error(f"{self.source}: {key}: {message}")

    def known(self, keys: Iterable[str], allowed: Iterable[str], where: str) -> None:
        """Refuse any key not in ``allowed``, suggesting the closest one."""
        allowed = list(allowed)
        for key in keys:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                self.fail(
                    f"{where} {key_text(key)}".strip(),
                    f"unknown key{hint}; allowed: {_shown(allowed)}",
                )

    def table(self, doc: Mapping[str, Any], name: str, required: bool = False) -> dict[str, Any]:
        """Table ``[name]`` of ``doc`` (empty when absent and not ``required``)."""
        if name not in doc:
            if required:
                self.fail(f"[{name}]", "missing table")
            return {}
        value = doc[name]
        if not isinstance(value, dict):
            self.fail(f"[{name}]", f"must be a table ([{name}]), got {type(value).__name__}")
        return value

    def integer(self, key: str, value: Any, low: int, high: int | None = None) -> int:
        """An integer in ``[low, high]`` (TOML integers only: no floats, no booleans)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            self.fail(key, f"{shown_value(value)}; allowed: an integer >= {low}")
        if high is not None and value > high:
            self.fail(key, f"{shown_value(value)}; allowed: an integer <= {high}")
        return value

    def number(self, key: str, value: Any, low: float | None = None, strict: bool = False) -> float:
        """A finite number, ``> low`` (``strict``) or ``>= low``."""
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value):
            self.fail(key, f"{shown_value(value)}; allowed: a finite number")
        if low is not None and (value <= low if strict else value < low):
            self.fail(
                key,
                f"{shown_value(value)}; allowed: a finite number {'>' if strict else '>='} {low:g}",
            )
        return float(value)

    def boolean(self, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"{shown_value(value)}; allowed: true, false")
        return value

    def choice(self, key: str, value: Any, allowed: Iterable[Any]) -> Any:
        """One of ``allowed`` (suggesting the closest for a misspelt string)."""
        allowed = list(allowed)
        if value not in allowed:
            close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            self.fail(key, f"{shown_value(value)}{hint}; allowed: {_shown(allowed)}")
        return value

    def seeds(self, key: str, value: Any) -> tuple[int, ...]:
        """A seed or a non-empty list of distinct seeds in ``[0, 2**32)``."""
        values = value if isinstance(value, list) else [value]
        if not values:
            self.fail(key, "an empty list; allowed: at least one seed")
        seeds = tuple(self.integer(key, v, 0, SEED_LIMIT - 1) for v in values)
        if len(set(seeds)) != len(seeds):
            self.fail(key, f"{shown_value(value)}; allowed: distinct seeds")
        return seeds
