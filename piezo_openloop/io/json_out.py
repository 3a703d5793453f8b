"""JSON that every parser reads: no NaN/Infinity tokens (RFC 8259 has none).

A non-finite number (a figure that could not be computed, an overflow on huge input)
is written as ``null``; numpy scalars and arrays become plain numbers and lists."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def finite_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON null), recursively;
    numpy scalars and arrays to Python numbers and lists, tuples to lists."""
    if isinstance(value, Mapping):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return finite_json(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        return str(value)
    return number if math.isfinite(number) else None


def dumps_finite(value: Any, indent: int | None = 2) -> str:
    """:func:`json.dumps` of :func:`finite_json` (``allow_nan=False``: always valid JSON)."""
    return json.dumps(finite_json(value), indent=indent, allow_nan=False)
