"""Drive signals of the foreign plants' records (:mod:`.foreign_plants`): calibration
triangles, staircases, sines (t in s, v in V over 0..V_MAX), and the measured run of a
row with its temperature (degC).  numpy only.
"""

from __future__ import annotations

import numpy as np

from piezo_openloop.workflows.studies.foreign_chain import V_MAX


def _time(duration: float, fs: float) -> np.ndarray:
    return np.arange(round(duration * fs)) / fs


def triangle(amplitude_v: float, freq: float, duration: float, fs: float):
    t = _time(duration, fs)
    ph = (t * freq) % 1.0
    return t, amplitude_v * (1 - np.abs(2 * ph - 1))


def staircase(rng, dwell: float, n: int, fs: float, lo=0.1, hi=0.9):
    levels = rng.uniform(lo, hi, n) * V_MAX
    t = _time(dwell * (n + 0.5), fs)
    v = np.zeros_like(t)
    for i, lev in enumerate(levels):
        v[t >= dwell * (0.5 + i)] = lev
    return t, v


def sines(rng, fs: float, freqs: tuple[float, ...], duration: float):
    t = _time(duration, fs)
    lo, hi = rng.uniform(0.05, 0.3), rng.uniform(0.7, 0.95)
    w = rng.uniform(0.5, 1.0, len(freqs))
    w = w / w.sum()
    s = sum(wi * np.sin(2 * np.pi * f * t - np.pi / 2) for wi, f in zip(w, freqs, strict=True))
    s = (s - s.min()) / (s.max() - s.min())
    return t, V_MAX * (lo + (hi - lo) * s)


def measured_signal(row: str, rng: np.random.Generator):
    """(t s, v V, temperature degC) of the measured run that shows ``row``'s effect."""
    if row in ("creep", "static_gain", "hysteresis_asymmetry", "thermal_drift"):
        t, v = staircase(rng, rng.uniform(2.0, 4.0), int(rng.integers(5, 8)), 50.0)
    elif row == "vibration":
        t, v = staircase(rng, rng.uniform(0.08, 0.15), int(rng.integers(5, 8)), 5000.0)
    elif row in ("rate_dependence", "time_delay"):
        f = rng.uniform(0.5, 1.5)
        t, v = sines(rng, 200.0, (f, f * rng.uniform(3.0, 5.0)), 4.0 / f)
    elif row == "saturation":
        f = rng.uniform(0.1, 0.3)
        t, v = sines(rng, 50.0, (f,), 2.0 / f)
    else:  # none: the same actuator, a new signal (sines instead of triangles)
        f = rng.uniform(0.1, 0.4)
        t, v = sines(rng, 50.0, (f,), rng.uniform(2.0, 3.0) / f)
        if rng.random() < 0.5:  # or a staircase (no creep: the same actuator)
            t, v = staircase(rng, rng.uniform(1.0, 3.0), int(rng.integers(5, 8)), 50.0)
    temp = 25.0 + np.cumsum(rng.normal(0.0, 2e-4, t.size))
    if row == "thermal_drift":
        rate = rng.uniform(0.1, 0.4) * rng.choice([-1.0, 1.0])
        t_on = rng.uniform(0.1, 0.4) * t[-1]
        temp = temp + rate * np.clip(t - t_on, 0.0, None)
    return t, v, temp
