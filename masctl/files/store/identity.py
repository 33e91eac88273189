"""The identity of a run folder: everything that changes its numbers, in a canonical form.

The identity is a JSON object of two parts: ``spec``, the fully resolved scenario and run
description (axes or design, seeds, fixed parameters, objective, ...) as `canonical` writes any
frozen dataclass, recursively, so a field added to `masctl.model.scenario.Scenario` is covered
without a change here; and ``environment`` (`environment`): precision, the fingerprint of masctl's
sources (`code_fingerprint`, not its version number), JAX / jaxlib versions, platform, XLA flags
and plug-ins. Its digest (`digest`: sha256 of the sorted-key JSON) is what
a folder records and every part's trailer carries. A file that differs only in comments, spacing
or key order resolves to the same identity; a different network, fault schedule, horizon or
parameter does not, and `differences` names each entry that differs.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: How to match each entry of the environment when a resume differs in it.
ADVICE = {
    "precision": "resume with the precision it was started with (--x64 is float64)",
    "code": "masctl's model or engine sources changed since it started (docs/guarantees.md, "
    '"Code fingerprint"): finish it with the masctl that started it, or start a new --out',
    "masctl": "finish it with that masctl version, or start a new --out",
    "jax": "finish it with that JAX version, or start a new --out",
    "jaxlib": "finish it with that jaxlib version, or start a new --out",
    "platform": "finish it on that platform, or start a new --out",
    "xla_flags": "resume with the same XLA_FLAGS (they change the compiled code's rounding)",
    "plugins": "resume with the same plug-ins loaded (--plugin FILE.py, or the installed "
    "entry points), or start a new --out",
}

#: What the code fingerprint leaves out, relative to the package: the command line, figures,
#: DataFrames, progress bars, benchmarks and the paper's reproduction, none of which a run
#: folder's numbers pass through. Every other .py file of the package counts.
PRESENTATION = (
    "cli",
    "analysis/plots",
    "experiments/reproduce",
    "files/frames.py",
    "base/progress.py",
    "experiments/bench.py",
)


def canonical(value: Any, skip: tuple[str, ...] = ()) -> Any:
    """``value`` as plain JSON values: a dataclass as a dict of all its fields (but ``skip``, at
    the top level only), mappings with string keys, sequences and arrays as lists, floats
    exactly (non-finite ones as the strings ``"nan"``, ``"inf"``, ``"-inf"``)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: canonical(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.name not in skip
        }
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in value.items() if str(k) not in skip}
    if isinstance(value, np.ndarray):
        return canonical(value.tolist())
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        x = float(value)
        return x if math.isfinite(x) else str(x)
    if value is None or isinstance(value, str):
        return value
    return repr(value)


def text(identity: Mapping) -> str:
    """The canonical text of an identity: sorted-key, compact JSON."""
    return json.dumps(identity, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(identity: Mapping) -> str:
    """sha256 (hex) of `text`: what a folder records and each part's trailer carries."""
    return hashlib.sha256(text(identity).encode()).hexdigest()


def plugins() -> list:
    """The loaded plug-ins (`masctl.plugins.loaded_plugins`), each by its name, the sha256 of
    its file and those of its own helper modules (not its path, which may differ between
    machines), in load order."""
    from masctl.plugins import loaded_plugins

    return [
        {"name": p["name"], "sha256": p["sha256"], **{k: p[k] for k in ("helpers",) if k in p}}
        for p in loaded_plugins()
    ]


def fingerprint_files() -> list[Path]:
    """The sources the code fingerprint covers: every .py file of the package but
    `PRESENTATION`, sorted by their path inside the package."""
    root = Path(__file__).resolve().parents[2]
    skipped = {root / name for name in PRESENTATION}
    files = [p for p in root.rglob("*.py") if not any(s in (p, *p.parents) for s in skipped)]
    return sorted(files, key=lambda p: p.relative_to(root).as_posix())


@functools.cache
def code_fingerprint() -> str:
    """sha256 (hex) of `fingerprint_files`, each by its path inside the package and its bytes:
    it changes whenever a source that a run's numbers or its table's bytes pass through does,
    whatever the version number says (not where the package is installed)."""
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha256()
    for path in fingerprint_files():
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def environment(x64: bool) -> dict:
    """Everything besides the run's description that changes its numbers: precision, the code
    (`code_fingerprint`), JAX and jaxlib versions, the platform, the XLA flags (the host device
    count excepted, which does not change them) and the plug-ins."""
    import jax
    import jaxlib

    flags = os.environ.get("XLA_FLAGS", "").split()
    flags = sorted(f for f in flags if not f.startswith("--xla_force_host_platform_device_count"))
    return {
        "precision": "float64" if x64 else "float32",
        "code": code_fingerprint(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "platform": jax.default_backend(),
        "xla_flags": " ".join(flags),
        "plugins": plugins(),
    }


def of(kind: str, spec: Any, x64: bool) -> dict:
    """The identity of a run of ``kind`` ("sweep", "search", "tune"): its resolved description
    ``spec`` (already `canonical`) and the `environment` of the precision ``x64``."""
    return {"kind": kind, "spec": spec, "environment": environment(x64)}


def differences(old: Any, new: Any, path: str = "") -> list[tuple[str, Any, Any]]:
    """The entries (dotted path, old value, new value) in which two identities differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            out += differences(old.get(key), new.get(key), f"{path}.{key}" if path else key)
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        out = []
        for i, (a, b) in enumerate(zip(old, new)):
            out += differences(a, b, f"{path}[{_item_name(a, b, i)}]")
        return out
    return [] if old == new else [(path, old, new)]


def _item_name(a: Any, b: Any, i: int) -> str:
    """A list item's name in a path: its ``name`` where both sides have the same one (a
    plug-in: ``environment.plugins[dwell].sha256``), else its position."""
    name = a.get("name") if isinstance(a, dict) else None
    same = isinstance(name, str) and isinstance(b, dict) and b.get("name") == name
    return json.dumps(name, ensure_ascii=False) if same else str(i)


def describe(diffs: list[tuple[str, Any, Any]], limit: int = 4) -> str:
    """The differences as text for a refusal: ``spec.scenario.horizon: 1.0 then, 2.0 now``, with
    the advice for an environment entry."""
    parts = []
    for path, old, new in diffs[:limit]:
        then, now = _shown(old, new)
        shown = f"{path}: {then} then, {now} now"
        key = path.split(".")[-1]
        if path.startswith("environment.") and key in ADVICE:
            shown += f" ({ADVICE[key]})"
        parts.append(shown)
    more = f"; and {len(diffs) - limit} more" if len(diffs) > limit else ""
    return "; ".join(parts) + more


#: Characters of a value a refusal shows; a longer one is cut around where the two differ.
SHOWN = 72


def _shown(old: Any, new: Any) -> tuple[str, str]:
    """Both values as JSON, each cut to `SHOWN` characters around the first character where
    they differ (so two long XLA_FLAGS strings show their difference, not their common start)."""
    a, b = json.dumps(old, ensure_ascii=False), json.dumps(new, ensure_ascii=False)
    if len(a) <= SHOWN and len(b) <= SHOWN:
        return a, b
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    start = max(0, first - SHOWN // 3)
    return _window(a, start), _window(b, start)


def _window(text: str, start: int) -> str:
    head = "..." if start > 0 else ""
    body = text[start : start + SHOWN - 6]
    return head + body + ("..." if start + SHOWN - 6 < len(text) else "")
