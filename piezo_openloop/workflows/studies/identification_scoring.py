"""Scoring of an identified model on a foreign actuator, out of sample (issue 23; no ROS).

A model (a params dict as ``identify`` writes it) compensates references that are not in
the calibration plan through the chain as ``piezo-openloop feedforward`` runs it (input
shaper -> creep compensator -> hysteresis inverse -> driver, the stages the params have,
the others bypassed, :data:`piezo_openloop.graph.chain.BUILDERS`), with the lab's driver
limits v_min..v_max (slew limit ``SLEW_V_PER_S``, not binding; the default frequency
guard; safe voltage at rest).  The drive goes into the actuator and the score is on its
true displacement from rest (``ForeignActuator.displacement``: noise-free, no sensor
offset or lag) against the reference.  A reference is displacement from rest (m), in
fractions of the actuator's stroke S; every one starts at rest (0).  What is scored:

- periodic references (``PERIODIC``): max |y - y_r| over the whole run after the first
  ``SKIP_S`` (20 ms; every period, the first rise included), in % of the reference's
  stroke ptp(y_r): triangles 0 -> 0.55 S at 2 Hz and 0 -> 0.25 S at 0.25 Hz, a 5 Hz sine
  0 -> 0.45 S (raised cosine from rest), minor loops (0, 0.6, 0.2, 0.5, 0.3, 0.45, 0.1,
  0 S at 0.4 S/s);
- a step train (``STEP_LEVELS`` of S after 0.1 s at rest, ``STEP_HOLD_S`` each):
  overshoot per step, 100 (peak - m_j) / |r_j - r_{j-1}| with m_j the settled mean (the
  mean over the last 20 % of level j), r_j - r_{j-1} the reference's step (not the
  achieved one, which a poor model can make near 0) and the peak (max for a rise, min for
  a fall) from the step to the shaper's span plus ten periods of the actuator's first
  mode, 0 when the peak stays short of m_j; the max over the steps (%); residual
  vibration: the RMS of y - y_r, linearly detrended, from s = max(2 ms, the shaper's
  span) after each step to s plus ten first-mode periods, the max over the steps (um);
  both windows end by 80 % of the level's hold (where its settled mean begins);
- a hold: 0.1 s at rest, a step to ``HOLD_LEVEL`` S held ``HOLD_S`` (quick:
  ``HOLD_S_QUICK``): drift y(end) - y(t_step + 5 s), each a 20 ms mean (um, signed);
- dynamics: (wn - wn_true) / wn_true and (zeta - zeta_true) / zeta_true of
  ``params["shaper"]`` against the actuator's first mode (NaN when the params have no
  shaper).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator

SKIP_S = 0.02
SLEW_V_PER_S = 1e7
STEP_LEVELS = (0.15, 0.45, 0.25, 0.6, 0.35)
STEP_HOLD_S = 0.3
REST_S = 0.1
HOLD_LEVEL = 0.45
HOLD_S = 60.0
HOLD_S_QUICK = 8.0
DRIFT_FROM_S = 5.0
MEAN_S = 0.02
PERIODIC = ("triangle 55 % 2 Hz", "triangle 25 % 0.25 Hz", "sine 5 Hz", "minor loops")
METRICS = (*PERIODIC, "overshoot_pct", "residual_um", "drift_um")


def _ramps(points: list[float], rate: float, fs: float) -> np.ndarray:
    out = [np.array([points[0]])]
    for a, b in itertools.pairwise(points):
        n = max(1, round(abs(b - a) / rate * fs))
        out.append(a + (b - a) * np.arange(1, n + 1) / n)
    return np.concatenate(out)


def _triangle(amp: float, f: float, periods: float, fs: float) -> np.ndarray:
    t = np.arange(round(periods / f * fs)) / fs
    return amp * (1 - np.abs(2 * ((t * f) % 1.0) - 1))


def periodic_references(stroke: float, fs: float, quick: bool) -> dict[str, np.ndarray]:
    """{name: reference (m)} of the periodic references (module docstring)."""
    t_sine = np.arange(round((3 if quick else 5) / 5.0 * fs)) / fs
    return {
        PERIODIC[0]: _triangle(0.55 * stroke, 2.0, 2 if quick else 3, fs),
        PERIODIC[1]: _triangle(0.25 * stroke, 0.25, 1 if quick else 2, fs),
        PERIODIC[2]: 0.45 * stroke * 0.5 * (1 - np.cos(2 * np.pi * 5.0 * t_sine)),
        PERIODIC[3]: stroke * _ramps([0, 0.6, 0.2, 0.5, 0.3, 0.45, 0.1, 0], 0.4, fs),
    }


def step_train(stroke: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """(reference m, indices of the steps) of the step train."""
    n_rest, n_hold = round(REST_S * fs), round(STEP_HOLD_S * fs)
    ref = np.concatenate(
        [np.zeros(n_rest), *[np.full(n_hold, lev * stroke) for lev in STEP_LEVELS]]
    )
    return ref, n_rest + n_hold * np.arange(len(STEP_LEVELS))


def hold_reference(stroke: float, fs: float, quick: bool) -> tuple[np.ndarray, int]:
    n_rest = round(REST_S * fs)
    n_hold = round((HOLD_S_QUICK if quick else HOLD_S) * fs)
    return np.concatenate([np.zeros(n_rest), np.full(n_hold, HOLD_LEVEL * stroke)]), n_rest


def _overrides(act: ForeignActuator, params: dict[str, Any]) -> dict[str, Any]:
    has = {"input_shaper": "shaper", "creep_compensator": "creep",
           "hysteresis_inverse": "hysteresis"}  # fmt: skip
    over: dict[str, Any] = {"*": {"sample_rate_hz": float(act.fs)}}
    for stage, part in has.items():
        over[stage] = {"model_file": "", "enabled": part in params}
        if part in params:
            over[stage][part] = params[part]
    over["hysteresis_inverse"]["static_gain_m_per_v"] = float(params["static_gain_m_per_v"])
    limits = {"v_min": act.v_min, "v_max": act.v_max, "slew_rate_v_per_s": SLEW_V_PER_S,
              "safe_voltage": act.v_rest}  # fmt: skip
    over["actuator_driver"] = {"limits": limits}
    return over


def compensate(act: ForeignActuator, params: dict[str, Any], ref: np.ndarray) -> np.ndarray:
    """Drive voltage (V) of the chain for reference ``ref`` (m, from rest)."""
    from piezo_openloop.graph.chain import BUILDERS, build_driver
    from piezo_openloop.graph.runconfig import resolve_run

    run = resolve_run("default", None, _overrides(act, params))
    x = np.asarray(ref, dtype=float)
    for stage in ("input_shaper", "creep_compensator", "hysteresis_inverse"):
        x = BUILDERS[stage](run[stage]).process(x)
    return np.asarray(build_driver(run["actuator_driver"]).process(x))


def shaper_span_s(params: dict[str, Any], fs: float) -> float:
    """Duration (s) of the params' shaper (0 without one)."""
    if "shaper" not in params:
        return 0.0
    from piezo_openloop.core.shaping import shaper_from_params

    return float(shaper_from_params(params["shaper"])[1][-1])


def _mean(y: np.ndarray, k: int, n: int) -> float:
    return float(np.mean(y[max(0, k - n) : k + 1]))


def step_metrics(y, ref, steps, fs, f1, span_s) -> tuple[float, float, list[float]]:
    """(max overshoot %, max residual vibration um, residual per step um) of a step train
    (module docstring); ``f1`` the first mode (Hz), ``span_s`` the shaper's span."""
    n_hold = round(STEP_HOLD_S * fs)
    n_end = n_hold - n_hold // 5  # the settled mean starts here
    n10 = max(2, round(10 * fs / f1))
    start = min(max(1, round(max(0.002, span_s) * fs)), n_end - 8)
    over, resid = [], []
    for k in steps:
        settled = float(np.mean(y[k + n_end : k + n_hold]))
        win = y[k : k + min(round(span_s * fs) + n10, n_end)]
        jump = float(ref[k] - ref[k - 1])
        sign = 1.0 if jump >= 0 else -1.0
        peak = float(np.max(sign * win))
        over.append(100.0 * max(0.0, peak - sign * settled) / abs(jump))
        seg = (y - ref)[k + start : k + min(start + n10, n_end)]
        t = np.arange(seg.size)
        resid.append(float(np.sqrt(np.mean((seg - np.polyval(np.polyfit(t, seg, 1), t)) ** 2))))
    return max(over), max(resid) * 1e6, [r * 1e6 for r in resid]


def score(
    act: ForeignActuator, params: dict[str, Any], seed: int = 0, quick: bool = False
) -> dict[str, Any]:
    """Every metric of the module docstring for one params dict on actuator ``act``.

    ``seed`` seeds the sensor noise of the sensor record taken alongside on the step train
    (``sensor_rms_um``: RMS of the reading minus the sensor offset minus the true
    displacement, what scoring on the sensor would add: noise, lag, quantiser); the true
    displacement, which is scored, has no noise."""
    fs, stroke = act.fs, act.stroke_m
    f1 = act.modes_hz[0]
    out: dict[str, Any] = {}
    n_skip = round(SKIP_S * fs)
    for name, ref in periodic_references(stroke, fs, quick).items():
        y = act.displacement(compensate(act, params, ref))
        out[name] = float(100 * np.max(np.abs(y - ref)[n_skip:]) / np.ptp(ref))
    ref, steps = step_train(stroke, fs)
    v = compensate(act, params, ref)
    y = act.displacement(v)
    out["overshoot_pct"], out["residual_um"], out["residual_per_step_um"] = step_metrics(
        y, ref, steps, fs, f1, shaper_span_s(params, fs)
    )
    out["sensor_rms_um"] = float(
        np.sqrt(np.mean((act.respond(v, seed) - act.sensor_offset_m - y) ** 2)) * 1e6
    )
    ref, k = hold_reference(stroke, fs, quick)
    y = act.displacement(compensate(act, params, ref))
    n_mean = round(MEAN_S * fs)
    out["drift_um"] = 1e6 * (
        _mean(y, y.size - 1, n_mean) - _mean(y, k + round(DRIFT_FROM_S * fs), n_mean)
    )
    truth = act.true_params()
    sh = params.get("shaper")
    out["wn_rel_err"] = float(sh["wn"] / truth["wn"] - 1) if sh else float("nan")
    out["zeta_rel_err"] = float(sh["zeta"] / truth["zeta"] - 1) if sh else float("nan")
    return out


__all__ = ["METRICS", "PERIODIC", "compensate", "score", "step_metrics"]
