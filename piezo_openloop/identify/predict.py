"""Predict a measured record with an identified hysteresis model (no ROS import).

Out-of-sample check of docs/models.md s.6: the forward model (V -> m) is run over the
record's drive from its initial state and scored by fit % = 100 (1 - rms(y - y_model) /
std(y)).  A displacement sensor read without a known zero (a capacitive sensor whose
offset was removed per file, ``../shared/data/yan9a``) differs from the model by a
constant: with ``estimate_offset`` that sensor offset c = mean(y - y_model) (m) is
estimated on the record (one parameter, the least-squares constant) and added to the
prediction before scoring.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis import hysteresis_from_params
from piezo_openloop.core.metrics import fit_percent
from piezo_openloop.identify.checks import check_signals, run_name
from piezo_openloop.io.run_data import RunData


@dataclass(frozen=True)
class Prediction:
    """Model output ``y_model`` (m, sensor offset added), ``fit_pct`` (docs/models.md s.6),
    the estimated ``sensor_offset_m`` (0 when not estimated) and ``fit_raw_pct`` (the
    fit without the offset)."""

    y_model: np.ndarray
    fit_pct: float
    sensor_offset_m: float
    fit_raw_pct: float


def predict_run(
    hysteresis: Mapping[str, Any], run: RunData, estimate_offset: bool = True
) -> Prediction:
    """Run the forward ``hysteresis`` params over ``run``'s voltage from its initial state."""
    t, x, y = check_signals(run, run_name(run, 0))
    del t
    model = hysteresis_from_params(hysteresis)
    model.reset()
    y_hat = np.asarray(model.process(x), dtype=float)
    raw = fit_percent(y, y_hat)
    offset = float(np.mean(y - y_hat)) if estimate_offset else 0.0
    return Prediction(y_hat + offset, fit_percent(y, y_hat + offset), offset, raw)


__all__ = ["Prediction", "predict_run"]
