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


def first_nonfinite(tree: Any, prefix: str = "") -> tuple[str, Any] | None:
    """The first (dotted name, value) in a nested mapping of parameters whose number is
    NaN or infinite (a float, or an entry of a list: ``name[i]``), else None."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            found = first_nonfinite(value, f"{prefix}{key}.")
            if found is not None:
                return found
        return None
    name = prefix.rstrip(".")
    if isinstance(tree, (list, tuple)):
        for i, value in enumerate(tree):
            found = first_nonfinite(value, f"{name}[{i}].")
            if found is not None:
                return found
        return None
    if isinstance(tree, float) and not math.isfinite(tree):
        return name, tree
    return None
