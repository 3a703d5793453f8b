"""The options of :func:`.workflow.diagnose` (how to split, test and search)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from piezo_openloop.diagnose.effects import CATALOGUE, EFFECT_NAMES


@dataclass(frozen=True)
class DiagnoseOptions:
    """How to split, test and search.

    n_blocks: contiguous blocks of the record; the odd ones (1, 3, ...) are held out.
    n_windows: windows of the per-window report.
    max_effects: most effects named.
    lags: lags of the whiteness and independence tests.
    alpha: level of those tests (residual white when both p-values exceed it).
    effects: catalogue entries to consider (default all).
    refine_tolerance: a *refinement* (an effect whose stage the model already has:
        ``hysteresis`` or ``static_gain`` on a model with a hysteresis, ``creep`` with a
        creep model, ``vibration`` with a mode; without reference records) is named
        only when the held-out RMS it removes, sqrt(MSE_before - MSE_after), is at
        least this fraction of the stroke (peak to
        peak of the measured displacement): re-identification error of a part the
        model has is not a missing effect.  0.5 % is a third of the PI model class's
        published accuracy (about +-1.5 % of stroke, docs/models.md s.2).
    noise_multiple: every named effect removes at least this many sensor noise floors
        (:func:`.residual.noise_floor`) of held-out RMS.
    anchor: with two or more reference records, start from the model anchored on them
        (:func:`reference_anchor`, :mod:`.anchor`) and measure the model's own error on
        each reference with the model anchored on the others.  Off by default: on the
        foreign plants it did not raise the hit rates (seed 17: static gain 4 -> 2,
        null 24 -> 23, rate dependence 13 -> 17 of 30; ``diagnosis_matrix --anchor``).
    sensor_offset_m: the identification records' sensor offset (m; the model file's
        ``# sensor_offset_m`` line, docs/models.md s.1 "Reference frame"), subtracted from
        the measured displacement of the run and of the references before anything is
        compared: the model predicts the actuator about its rest, the sensor adds its
        offset.  None: the model's own (an identified model passed to ``diagnose``),
        else 0.
    """

    n_blocks: int = 8
    n_windows: int = 10
    max_effects: int = 4
    lags: int = 20
    alpha: float = 0.01
    effects: tuple[str, ...] = EFFECT_NAMES
    refine_tolerance: float = 0.005
    noise_multiple: float = 1.0
    anchor: bool = False
    sensor_offset_m: float | None = None

    def __post_init__(self) -> None:
        for name, low in (("n_blocks", 2), ("n_windows", 1), ("max_effects", 0), ("lags", 1)):
            val = getattr(self, name)
            if isinstance(val, bool) or int(val) != val or val < low:
                raise ValueError(f"{name}: must be an integer >= {low}, got {val!r}")
        for name in ("refine_tolerance", "noise_multiple"):
            val = getattr(self, name)
            if isinstance(val, bool) or not (np.isfinite(val) and val >= 0):
                raise ValueError(f"{name}: must be a number >= 0, got {val!r}")
        off = self.sensor_offset_m
        if off is not None and (
            isinstance(off, bool) or not isinstance(off, (int, float)) or not np.isfinite(off)
        ):
            raise ValueError(f"sensor_offset_m: must be a finite number (m), got {off!r}")
        if not isinstance(self.anchor, bool):
            raise ValueError(f"anchor: must be true or false, got {self.anchor!r}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha: must be in (0, 1), got {self.alpha!r}")
        bad = [e for e in self.effects if e not in CATALOGUE]
        if bad:
            raise ValueError(f"effects: unknown {bad}; known: {list(EFFECT_NAMES)}")

    @classmethod
    def from_any(cls, options: DiagnoseOptions | Mapping[str, Any] | None) -> DiagnoseOptions:
        if options is None:
            return cls()
        if isinstance(options, DiagnoseOptions):
            return options
        if not isinstance(options, Mapping):
            raise ValueError("options: expected a mapping or DiagnoseOptions")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"options: unknown option(s) {unknown}; known: {sorted(known)}")
        opts = dict(options)
        if "effects" in opts:
            opts["effects"] = tuple(opts["effects"])
        return cls(**opts)
