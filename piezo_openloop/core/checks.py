"""Argument checks shared by the core blocks: a bad value raises ValueError naming it."""

from __future__ import annotations

import math
from typing import Any


def finite_number(name: str, value: Any) -> float:
    """``value`` as a finite float, or ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def nonnegative_number(name: str, value: Any) -> float:
    """``value`` as a finite float >= 0, or ValueError naming ``name``."""
    v = finite_number(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v
