"""The out-of-sample study's step train (:mod:`.out_of_sample`): the staircase and its
figures per step, overshoot and residual vibration (no ROS import).

Overshoot: per step of the train, 100 (peak - final) / (final - initial) with initial
and final the means over the last 20 % of the levels before and after.  Residual
vibration: as the shaper robustness study measures it
(:func:`piezo_openloop.workflows.studies.shaper_robustness.residual_amplitude`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: step train: levels (um), seconds per level, sample rate (Hz) that resolves the mode
STEP_TRAIN_UM = (10.0, 40.0, 25.0, 60.0)
STEP_DWELL_S = 0.3
STEP_RATE_HZ = 10000.0


def step_train() -> dict[str, Any]:
    """The step train (a staircase from rest, levels :data:`STEP_TRAIN_UM`)."""
    return {
        "type": "staircase",
        "levels_m": [v * 1e-6 for v in STEP_TRAIN_UM],
        "dwell_s": STEP_DWELL_S,
        "start_time_s": 0.1,
        "duration_s": 0.1 + STEP_DWELL_S * len(STEP_TRAIN_UM),
    }


def _mean(t, y, lo, hi) -> float:
    sel = (t >= lo) & (t < hi)
    return float(np.mean(y[sel]))


def step_overshoots(data, scenario: dict[str, Any]) -> list[float]:
    """Overshoot (%) of every step of a staircase run (the convention above)."""
    t, y = data.time, data.displacement
    t0, dwell = float(scenario["start_time_s"]), float(scenario["dwell_s"])
    out = []
    for j in range(len(scenario["levels_m"])):
        ts = t0 + j * dwell
        before = _mean(t, y, ts - 0.2 * dwell, ts) if j else _mean(t, y, 0.0, ts)
        final = _mean(t, y, ts + 0.8 * dwell, ts + dwell)
        sel = (t >= ts) & (t < ts + dwell)
        seg = y[sel]
        peak = float(np.max(seg) if final > before else np.min(seg))
        out.append(100.0 * (peak - final) / (final - before))
    return out


def step_residual_vibration(data, base, scenario: dict[str, Any]) -> list[float]:
    """Residual vibration (%) of every step of a staircase run: the amplitude at the
    plant's mode over 3 damped periods from the shipped shaper's span + 2 ms after the
    step (:func:`piezo_openloop.workflows.studies.shaper_robustness.residual_amplitude`),
    over the baseline's (``base``: unshaped) over the same window."""
    from piezo_openloop.core.shaping import InputShaper
    from piezo_openloop.workflows.studies import shaper_robustness as sr

    wn, zeta = sr.nominal_mode("bimorph")
    shaper = InputShaper.from_params(sr.shipped_model("bimorph")["shaper"], 1.0 / STEP_RATE_HZ)
    t0, dwell = float(scenario["start_time_s"]), float(scenario["dwell_s"])
    out = []
    for j in range(len(scenario["levels_m"])):
        t_from = t0 + j * dwell + shaper.duration + sr.SETTLE_S
        a, _ = sr.residual_amplitude(data.time, data.displacement, t_from, wn, zeta)
        a0, _ = sr.residual_amplitude(base.time, base.displacement, t_from, wn, zeta)
        out.append(100.0 * a / a0)
    return out
