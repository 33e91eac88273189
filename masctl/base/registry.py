"""One registry idiom for every named, extensible choice (mechanisms, plants, search methods,
integrators, scenario presets, network generators).

A `Registry` keeps its entries in registration order (an entry's code is its position, so the
built-ins keep theirs and plug-ins append), looks a name up with a "did you mean" refusal,
runs the kind's protocol check before an entry is added, removes only plug-in entries, and
hands out `Live` views that follow later registrations; `check_entry` is the skeleton of every
kind's protocol check. It imports only `masctl.base.config`, so every layer may use it.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Generic, NoReturn, TypeVar, cast

from masctl.base.config import ConfigError

T = TypeVar("T")


class ProtocolError(ConfigError):
    """A mechanism or plant that does not follow its protocol (exit status 2 from the CLI)."""


def shown_name(entry: Any) -> str:
    """A would-be entry's ``name`` for a message (the object itself where it has no text name
    or reading it raises), at most 60 characters."""
    try:
        name = getattr(entry, "name", entry)
        return str(name if isinstance(name, str) else entry)[:60]
    except Exception:
        return type(entry).__name__


def check_entry(
    kind: str, entry: Any, source: str, *checks: Callable[[Any, Callable[[str], NoReturn]], None]
) -> None:
    """The protocol check of a would-be entry: each of ``checks`` runs as
    ``check(entry, fail)``, where ``fail(what)`` raises `ProtocolError` naming ``source``, the
    ``kind`` and the entry. Any exception the entry raises while being checked is refused the
    same way: a plug-in's code may raise anything, ``SystemExit`` and ``KeyboardInterrupt``
    included."""
    where = f"{source}: " if source else ""

    def fail(what: str) -> NoReturn:
        raise ProtocolError(f"{where}{kind} {shown_name(entry)!r}: {what}")

    try:
        for check in checks:
            check(entry, fail)
    except ProtocolError:
        raise
    except (Exception, SystemExit, KeyboardInterrupt) as err:
        fail(f"checking it raised {type(err).__name__}: {str(err)[:200]}")


#: The longest name a mechanism, plant, trigger name or parameter may have.
MAX_NAME = 64


class Registry(Generic[T]):
    """Named entries of one ``kind`` (the word errors use), in code order.

    ``check(entry, source)`` is the protocol check `register` runs; ``error`` the exception
    class of a failed lookup; ``on_change`` runs after every registration or removal."""

    def __init__(
        self,
        kind: str,
        builtins: Sequence[tuple[str, T]],
        check: Callable[[Any, str], None] | None = None,
        error: type[Exception] = KeyError,
        ordered: bool = False,
        on_change: Callable[[], None] | None = None,
    ):
        self.kind = kind
        self._entries: dict[str, T] = dict(builtins)
        self._builtins = tuple(self._entries)
        self._check = check
        self._error = error
        self._ordered = ordered
        self._on_change = on_change

    def names(self) -> tuple[str, ...]:
        """Every name, in code order (the built-ins first)."""
        return tuple(self._entries)

    def entries(self) -> tuple[T, ...]:
        """Every entry, in code order."""
        return tuple(self._entries.values())

    def builtins(self) -> tuple[str, ...]:
        """The names shipped with masctl."""
        return self._builtins

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def check_new_name(self, name: Any, fail: Callable[[str], Any], example: str) -> None:
        """The protocol's name rules for a would-be entry: a Python identifier (``example``
        shows one) of at most `MAX_NAME` characters that no entry has, ignoring case."""
        if not isinstance(name, str) or not name:
            fail(f"missing 'name' (a Python identifier, e.g. {example!r})")
        if not name.isidentifier():
            fail(
                f"the name is not a valid Python identifier (letters, digits and _, e.g. "
                f"{example!r})"
            )
        if len(name) > MAX_NAME:
            fail(f"the name has {len(name)} characters; allowed: at most {MAX_NAME}")
        if name.lower() in {known.lower() for known in self._entries}:
            fail(f"the name {name!r} is already registered (names are case-insensitive)")

    def code_of(self, name: str) -> int:
        """The position of ``name`` (a `ValueError` for an unknown one)."""
        return self.names().index(name)

    def unknown(self, name: object, field: str = "") -> str:
        """The refusal of an unknown name: ``FIELD 'x': unknown. Did you mean 'y'? Allowed: ...``
        (``field`` defaults to the kind)."""
        from masctl.base.config import shown_value

        close = difflib.get_close_matches(str(name)[:100], list(self._entries), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        allowed = ", ".join(repr(key) for key in self._entries)
        return f"{field or self.kind} {shown_value(name)}: unknown.{hint} Allowed: {allowed}"

    def get(self, name: object, field: str = "") -> T:
        """The entry ``name``, or the kind's error with `unknown`'s text."""
        if isinstance(name, str) and name in self._entries:
            return self._entries[name]
        raise self._error(self.unknown(name, field))

    def register(self, entry: T, source: str = "", name: str | None = None) -> T:
        """Check ``entry`` against the kind's protocol, then append it under ``name`` (default:
        its ``name`` attribute); returns it."""
        if self._check is not None:
            self._check(entry, source)
        name = cast(Any, entry).name if name is None else name
        if name in self._entries:
            raise self._error(f"{self.kind} {name!r}: the name is already registered")
        self._entries[name] = entry
        self._changed()
        return entry

    def unregister(self, name: str) -> None:
        """Remove a plug-in's entry (an ordered registry: the last one only, so no code moves)."""
        if name in self._builtins or name not in self._entries:
            raise ValueError(f"{self.kind} {name!r} is not a plug-in's")
        if self._ordered and self.names()[-1] != name:
            raise ValueError(f"only the last plug-in {self.kind} can be removed, not {name!r}")
        del self._entries[name]
        self._changed()

    def _changed(self) -> None:
        if self._on_change is not None:
            self._on_change()

    def live(self, compute: Callable[[], Any]) -> Live:
        """A `Live` view of ``compute()``, recomputed each time it is read."""
        return Live(compute)


class Live(Sequence):
    """A sequence or mapping computed from a registry each time it is read, so that a module
    constant follows plug-ins registered after that module was imported."""

    def __init__(self, compute: Callable[[], Any]):
        self._compute = compute

    def __getitem__(self, index):
        return self._compute()[index]

    def __len__(self) -> int:
        return len(self._compute())

    def __iter__(self) -> Iterator:
        return iter(self._compute())

    def __contains__(self, item: object) -> bool:
        return item in self._compute()

    def __eq__(self, other: object) -> bool:
        return self._compute() == (other._compute() if isinstance(other, Live) else other)

    __hash__ = None  # type: ignore[assignment]

    def keys(self):
        """The keys of a mapping view."""
        return self._compute().keys()

    def items(self):
        """The items of a mapping view."""
        return self._compute().items()

    def values(self):
        """The values of a mapping view."""
        return self._compute().values()

    def __repr__(self) -> str:
        return repr(self._compute())


__all__ = ["Registry", "Live"]
