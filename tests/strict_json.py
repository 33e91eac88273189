"""Strict JSON for tests: `loads` refuses NaN, Infinity and -Infinity, which Python's `json`
accepts by default but JSON (RFC 8259) and most other parsers do not."""

from __future__ import annotations

import json
from typing import Any


def _reject(constant: str) -> Any:
    raise ValueError(f"not strict JSON: {constant}")


def loads(text: str) -> Any:
    """`json.loads` that raises ValueError on NaN / Infinity (masctl writes null instead)."""
    return json.loads(text, parse_constant=_reject)
