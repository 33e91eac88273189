"""JSON has no NaN or infinity: the one place that turns them into ``null``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_number(x: Any) -> float | None:
    """``float(x)``, or ``None`` where ``x`` is NaN or infinite."""
    x = float(x)
    return x if math.isfinite(x) else None


def json_list(values: Any) -> list:
    """A flat list of `json_number` for a scalar or array."""
    return [json_number(v) for v in np.ravel(values)]
