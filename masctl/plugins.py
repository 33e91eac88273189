"""Plug-ins: trigger mechanisms and plants registered from outside masctl (docs/extending.md).

A plug-in is a Python file (``masctl --plugin FILE.py``, repeatable, before or after the
command) or an installed module named by an entry point of the group ``masctl.plugins``. It
defines ``MECHANISMS`` (a sequence of `masctl.mechanisms.Mechanism` objects) and/or ``PLANTS``
(of `masctl.plants.Plant`); loading it checks each against its protocol and appends it to its
registry (`masctl.mechanisms.register`, `masctl.plants.register`). A plug-in that breaks the
protocol is refused with a `PluginError` naming what is missing (exit status 2 from the CLI).

Loading checks every object before registering any (`masctl.mechanisms.check_protocol`,
`masctl.plants.check_protocol`: metadata, then the arrays by abstract evaluation), so a
plug-in is either registered whole or refused with one line naming its file.

`loaded_plugins` lists what was loaded, with the sha256 of each plug-in's file and of the
helper modules it imported from outside masctl, the standard library and installed packages,
for the identity of a results store: a store records it and a resume refuses a changed
plug-in or helper.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import sys
import sysconfig
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from masctl import mechanisms, plants
from masctl.base.config import ConfigError

#: The entry-point group installed packages register plug-ins under.
ENTRY_POINT_GROUP = "masctl.plugins"

_LOADED: list[dict[str, str]] = []


class PluginError(ConfigError):
    """A plug-in that cannot be loaded or does not follow the protocol (exit status 2)."""


def loaded_plugins() -> list[dict[str, str]]:
    """Each loaded plug-in, in load order: ``name`` (file stem or entry-point name),
    ``source`` (resolved path or ``entry point NAME = VALUE``), ``sha256`` (of its file),
    ``registers`` (the mechanisms and plants it added, comma-separated) and, where it imported
    helper modules of its own, ``helpers`` (``module=sha256`` of each, comma-separated)."""
    return [dict(item) for item in _LOADED]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _outside_paths() -> tuple[str, ...]:
    """Folders whose modules are not a plug-in's own helpers: masctl, the standard library and
    installed packages (identified by the environment's versions)."""
    here = str(Path(__file__).resolve().parent)
    keys = ("stdlib", "platstdlib", "purelib", "platlib")
    return (here, *{str(Path(sysconfig.get_paths()[k]).resolve()) for k in keys})


def _helpers(before: set[str], module: Any) -> str:
    """``name=sha256`` of each module imported since ``before`` or named in ``module``'s
    namespace, whose file lies outside `_outside_paths` (the plug-in's own helpers)."""
    names = set(sys.modules) - before
    names |= {v.__name__ for v in vars(module).values() if isinstance(v, ModuleType)}
    names |= {getattr(v, "__module__", "") or "" for v in vars(module).values()}
    outside = _outside_paths()
    own = getattr(module, "__file__", None)
    found = []
    for name in sorted(names):
        file = getattr(sys.modules.get(name), "__file__", None)
        if not file or not file.endswith(".py") or file == own:
            continue
        path = Path(file).resolve()
        if any(path.is_relative_to(root) for root in outside) or not path.is_file():
            continue
        found.append(f"{name}={_sha256(path)}")
    return ", ".join(found)


def _objects(module: Any, attr: str, source: str) -> list:
    """The plug-in's ``MECHANISMS`` or ``PLANTS``: a list or tuple (absent: none)."""
    value = getattr(module, attr, None)
    if value is None:
        return []
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
        raise PluginError(
            f"plug-in {source}: {attr} = {repr(value)[:60]} ({type(value).__name__}); expected "
            f"a list of objects, e.g. {attr} = [MyObject()]"
        )
    return list(value)


def _register(module: Any, name: str, source: str, sha: str, before: set[str]) -> dict[str, str]:
    """Check every object of ``module`` against its protocol, then register them all."""
    found_m = _objects(module, "MECHANISMS", source)
    found_p = _objects(module, "PLANTS", source)
    if not found_m and not found_p:
        raise PluginError(
            f"plug-in {source}: defines neither MECHANISMS nor PLANTS (a list of "
            f"masctl.mechanisms.Mechanism or masctl.plants.Plant objects)"
        )
    for m in found_m:
        mechanisms.check_protocol(m, f"plug-in {source}")
    for p in found_p:
        plants.check_protocol(p, f"plug-in {source}")
    helpers = _helpers(before, module)  # after the checks: they may import on first call
    done: list[tuple[Any, str]] = []
    try:
        for m in found_m:
            mechanisms.register(m, f"plug-in {source}")
            done.append((mechanisms.unregister, m.name))
        for p in found_p:
            plants.register(p, f"plug-in {source}")
            done.append((plants.unregister, p.name))
    except ConfigError:
        for unregister, item in reversed(done):  # all or nothing
            unregister(item)
        raise
    added = ", ".join(
        [f"mechanism {m.name}" for m in found_m] + [f"plant {p.name}" for p in found_p]
    )
    record = {"name": name, "source": source, "sha256": sha, "registers": added}
    if helpers:
        record["helpers"] = helpers
    _LOADED.append(record)
    return dict(record)


def load_file(path: str | Path) -> dict[str, str]:
    """Load the plug-in file ``path`` (once per resolved path); returns its record."""
    if not isinstance(path, str | Path) or not str(path):
        raise PluginError(f"--plugin {path!r}: not a path (give the path of a .py file)")
    try:
        resolved = Path(path).expanduser().resolve()
    except (OSError, RuntimeError, ValueError) as err:
        raise PluginError(f"--plugin {path!r}: not a usable path ({err})") from None
    for item in _LOADED:
        if item["source"] == str(resolved):
            return dict(item)
    if not resolved.exists():
        raise PluginError(f"--plugin {path}: no such file (give the path of a .py file)")
    if not resolved.is_file() or resolved.suffix != ".py":
        kind = "a folder" if resolved.is_dir() else "not a .py file"
        raise PluginError(f"--plugin {path}: {kind}, not a Python file (give a .py file)")
    try:
        sha = _sha256(resolved)
    except OSError as err:
        raise PluginError(f"--plugin {path}: unreadable ({err.strerror})") from None
    module_name = f"masctl_plugin_{resolved.stem}_{sha[:12]}"
    spec = importlib.util.spec_from_file_location(module_name, resolved)
    if spec is None or spec.loader is None:
        raise PluginError(f"--plugin {path}: cannot be imported")
    module = importlib.util.module_from_spec(spec)
    before = set(sys.modules)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as err:  # SystemExit, KeyboardInterrupt, its own: one line, exit 2
        del sys.modules[module_name]
        raise PluginError(f"--plugin {path}: importing it failed: {_one_line(err)}") from None
    try:
        return _register(module, resolved.stem, str(resolved), sha, before)
    except ConfigError:
        del sys.modules[module_name]
        raise


def _one_line(err: BaseException) -> str:
    """``Type: first line of the message`` (at most 300 characters)."""
    text = str(err).strip().splitlines()
    return (f"{type(err).__name__}: {text[0]}" if text else type(err).__name__)[:300]


def load_entry_points() -> list[dict[str, str]]:
    """Load every plug-in installed under `ENTRY_POINT_GROUP` (once each)."""
    out = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        source = f"entry point {ep.name} = {ep.value}"
        if any(item["source"] == source for item in _LOADED):
            continue
        before = set(sys.modules)
        try:
            module = ep.load()
        except BaseException as err:
            raise PluginError(f"plug-in {source}: loading failed: {_one_line(err)}") from None
        file = getattr(module, "__file__", None) if isinstance(module, ModuleType) else None
        if file is None:
            file = getattr(sys.modules.get(getattr(module, "__module__", "")), "__file__", None)
        sha = _sha256(Path(file)) if file else ""
        out.append(_register(module, ep.name, source, sha, before))
    return out


def unload_all() -> None:
    """Remove every loaded plug-in's mechanisms and plants, newest first (tests)."""
    while _LOADED:
        record = _LOADED.pop()
        for item in reversed(record["registers"].split(", ")):
            kind, _, name = item.partition(" ")
            if kind == "mechanism":
                mechanisms.unregister(name)
            elif kind == "plant":
                plants.unregister(name)


def missing(recorded: Any) -> str:
    """The advice for a folder made with plug-ins that are not loaded now: ``recorded`` is what
    the folder's record holds (`loaded_plugins` at the time); "" when none is missing."""
    if not isinstance(recorded, list):
        return ""
    loaded = {item["sha256"] for item in _LOADED}
    absent = [
        item for item in recorded if isinstance(item, dict) and item.get("sha256") not in loaded
    ]
    if not absent:
        return ""
    shown = ", ".join(
        f"--plugin {item['source']}"
        if str(item.get("source", "")).endswith(".py")
        else str(item.get("source") or item.get("name"))
        for item in absent
    )
    return f" (this folder was made with plug-ins that are not loaded now: give {shown})"


def folder_hint(path: Path) -> str:
    """`missing` for a run folder's record: ``path`` is the record (``parts/sweep.json``) or
    the folder (its sweep, search or tune record); "" when there is none, it is unreadable or
    it names no missing plug-in."""
    path = Path(path)
    if path.is_dir():
        found = [path / "parts" / f"{kind}.json" for kind in ("sweep", "search", "tune")]
        path = next((p for p in found if p.is_file()), path / "parts" / "sweep.json")
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return ""
    if not isinstance(meta, dict):
        return ""
    recorded = meta.get("plugins")
    if recorded is None:  # a record of an older masctl: the identity's names only
        env = meta.get("identity", {}).get("environment", {})
        recorded = [
            {**p, "source": p.get("name")} for p in env.get("plugins", []) if isinstance(p, dict)
        ]
    return missing(recorded)


__all__ = [
    "ENTRY_POINT_GROUP",
    "PluginError",
    "loaded_plugins",
    "load_file",
    "load_entry_points",
    "missing",
    "folder_hint",
]
