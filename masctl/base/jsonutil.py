"""JSON has no NaN or infinity: the one place that turns them into ``null``, for every JSON file
and ``--json`` output masctl writes (strict JSON, readable by any parser)."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np


def timestamp() -> str:
    """The local time as ISO 8601 with its UTC offset (``2026-12-17T06:18:58+0000``): the form
    of every time in masctl's JSON records (manifests, session logs, locks)."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def json_number(x: Any) -> float | None:
    """``float(x)``, or ``None`` where ``x`` is NaN or infinite."""
    x = float(x)
    return x if math.isfinite(x) else None


def json_list(values: Any) -> list:
    """A flat list of `json_number` for a scalar or array."""
    return [json_number(v) for v in np.ravel(values)]


def jsonable(obj: Any) -> Any:
    """``obj`` with NumPy scalars and arrays as Python values and non-finite floats as None
    (dict keys become strings, tuples lists)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return json_number(obj)
    if hasattr(obj, "__fspath__"):
        return str(obj)
    return obj


def dumps(obj: Any, indent: int | None = None) -> str:
    """Strict JSON text of `jsonable` (``allow_nan=False``: a NaN left anywhere is an error)."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)
