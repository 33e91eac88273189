"""Reading and checking masctl's TOML files (sweep, tuning and search files): one reader and one
set of checks, so that every file refuses bad input the same way, with a message that names the
file, the key, the value and what is allowed, before anything runs."""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn


class ConfigError(ValueError):
    """A file, table or key that masctl refuses (the base of `SweepError` and `TuneError`)."""


#: Noise seeds are 32-bit: ``jax.random.key(seed)`` of larger values wraps around.
SEED_LIMIT = 2**32


def read_toml(
    path: str | Path, error: type[ConfigError] = ConfigError, what: str = "file"
) -> tuple[str, dict[str, Any]]:
    """The text and the parsed document of a TOML file, or ``error`` naming the file: missing,
    unreadable, not UTF-8, or malformed TOML."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: the {what} does not exist") from None
    except OSError as err:
        raise error(f"{path}: cannot read the {what} ({err.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: not UTF-8 text (invalid byte at offset {err.start}); save the {what} as UTF-8"
        ) from None
    return text, parse_toml(text, str(path), error)


def parse_toml(text: str, source: str, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """``tomllib.loads`` with a `ConfigError` naming ``source`` for malformed TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{source}: malformed TOML: {err}") from None


def _shown(values: Iterable[Any]) -> str:
    return ", ".join(repr(v) if isinstance(v, str) else str(v) for v in values)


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
                    f"{where} {key}".strip(), f"unknown key{hint}; allowed: {_shown(allowed)}"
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
            self.fail(key, f"{value!r}; allowed: an integer >= {low}")
        if high is not None and value > high:
            self.fail(key, f"{value!r}; allowed: an integer <= {high}")
        return value

    def number(self, key: str, value: Any, low: float | None = None, strict: bool = False) -> float:
        """A finite number, ``> low`` (``strict``) or ``>= low``."""
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value):
            self.fail(key, f"{value!r}; allowed: a finite number")
        if low is not None and (value <= low if strict else value < low):
            self.fail(key, f"{value!r}; allowed: a finite number {'>' if strict else '>='} {low:g}")
        return float(value)

    def boolean(self, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"{value!r}; allowed: true, false")
        return value

    def choice(self, key: str, value: Any, allowed: Iterable[Any]) -> Any:
        """One of ``allowed`` (suggesting the closest for a misspelt string)."""
        allowed = list(allowed)
        if value not in allowed:
            close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            self.fail(key, f"{value!r}{hint}; allowed: {_shown(allowed)}")
        return value

    def seeds(self, key: str, value: Any) -> tuple[int, ...]:
        """A seed or a non-empty list of distinct seeds in ``[0, 2**32)``."""
        values = value if isinstance(value, list) else [value]
        if not values:
            self.fail(key, "an empty list; allowed: at least one seed")
        seeds = tuple(self.integer(key, v, 0, SEED_LIMIT - 1) for v in values)
        if len(set(seeds)) != len(seeds):
            self.fail(key, f"{value!r}; allowed: distinct seeds")
        return seeds
