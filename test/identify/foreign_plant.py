"""A foreign test actuator, not built from piezo_openloop.plant (test helper, numpy only).

Coleman-Hodgdon (Duhem) hysteresis, discretised per sample::

    y_h(k) = y_h(k-1) + alpha |dv| (c v - y_h(k-1)) + b dv,      dv = v(k) - v(k-1)  (V)

then two-element creep on the hysteretic displacement (a fast and a slow first-order
relaxation towards 1 + g1 + g2 times y_h, tau 0.8 s and 15 s), a 4 ms first-order sensor
lag and a constant sensor offset.  Output in m; the structure is unlike the project's
Bouc-Wen plant (no Bouc-Wen state, a sensor lag, creep with two unequal elements).
"""

from __future__ import annotations

import numpy as np

ALPHA = 0.02  # 1/V
C = 1.1e-6  # m/V
B = 0.55e-6  # m/V
CREEP = ((0.04, 0.8), (0.05, 15.0))  # (gain, tau s)
LAG_S = 4e-3
OFFSET_M = 3e-6


def foreign_displacement(v: np.ndarray, fs: float, v_rest: float = 0.0) -> np.ndarray:
    """Displacement (m) of the foreign actuator for the drive ``v`` (V) at ``fs`` (Hz),
    from rest at ``v_rest``."""
    v = np.asarray(v, dtype=float)
    ts = 1.0 / fs
    yh = np.empty_like(v)
    y, last = 0.0, float(v_rest)
    for k, vk in enumerate(v):
        dv = vk - last
        y = y + ALPHA * abs(dv) * (C * vk - y) + B * dv
        yh[k] = y
        last = vk
    out = yh.copy()
    for gain, tau in CREEP:
        a = np.exp(-ts / tau)
        state = 0.0
        rel = np.empty_like(yh)
        for k, u in enumerate(yh):
            state = a * state + (1 - a) * gain * u
            rel[k] = state
        out += rel
    a = np.exp(-ts / LAG_S)
    sensed = np.empty_like(out)
    s = 0.0
    for k, u in enumerate(out):
        s = a * s + (1 - a) * u
        sensed[k] = s
    return sensed + OFFSET_M
