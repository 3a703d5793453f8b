"""Forward prediction of a model YAML: drive voltage (V) -> displacement (m).

The model is what ``piezo-openloop identify`` writes (docs/models.md s.1-s.4): ``hysteresis``
(forward PI model V -> m) or, without it, the straight line ``static_gain_m_per_v``;
``creep`` (the linear creep model y = (a + Gcr) u of the hysteresis-compensated system,
cantilever paper eq. (7) form); ``shaper`` (``wn`` rad/s and ``zeta`` of the lightly
damped mode, docs/models.md s.4, unit static gain).  The prediction chains them in that order,
exactly as identification fitted them (each part for the system to its right).  The
creep and mode stages act on deviations from their first input sample (the record
starts at rest), so both are linear maps of their input.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.signal import lfilter

from piezo_openloop.core.creep import creep_model_output
from piezo_openloop.core.dynamics import SecondOrderModel
from piezo_openloop.core.hysteresis import static_model


def second_order_zoh(wn: float, zeta: float, sample_period: float):
    """(b, a) of wn^2 / (s^2 + 2 zeta wn s + wn^2) discretised with a zero-order hold.

    Closed form (step invariance): G(z) = (1 - z^-1) Z{G(s)/s} with the partial
    fractions of G(s)/s over the poles s_1,2 = wn (-zeta +- sqrt(zeta^2 - 1)); the same
    discretisation as :meth:`SecondOrderModel.to_discrete` without a matrix exponential
    (fast enough for a search over wn and zeta).  ``wn`` rad/s, ``sample_period`` s.
    """
    if not (np.isfinite(wn) and wn > 0):
        raise ValueError(f"wn: natural frequency must be positive (rad/s), got {wn}")
    if not (np.isfinite(zeta) and zeta >= 0):
        raise ValueError(f"zeta: damping ratio must be >= 0, got {zeta}")
    z = zeta if abs(zeta - 1.0) > 1e-6 else 1.0 + 1e-6  # distinct poles
    root = np.sqrt(complex(z * z - 1.0))
    s1, s2 = wn * (-z + root), wn * (-z - root)
    p1, p2 = np.exp(s1 * sample_period), np.exp(s2 * sample_period)
    ca = wn**2 / (s1 * (s1 - s2))
    cb = wn**2 / (s2 * (s2 - s1))
    den = np.array([1.0, -(p1 + p2), p1 * p2])
    num = den + ca * np.array([1.0, -(1.0 + p2), p2]) + cb * np.array([1.0, -(1.0 + p1), p1])
    return np.real(num), np.real(den)


def second_order_response(x: np.ndarray, wn: float, zeta: float, sample_period: float):
    """x filtered by wn^2 / (s^2 + 2 zeta wn s + wn^2) (ZOH), about x[0] (units of x).

    docs/models.md s.4 with unit gain; ``wn`` rad/s, ``sample_period`` s.  Sample k is the
    response at the end of the hold of x[k] (the timing convention of the recorded runs:
    the measurement of a sample closes its hold interval), i.e. the ZOH model advanced
    by one sample: its numerator without the leading zero.
    """
    b, a = second_order_zoh(wn, zeta, sample_period)
    return lfilter(b[1:], a, x - x[0]) + x[0]


class ModelPredictor:
    """The nominal model's stages at one sample period.

    ``params``: a model tree (``hysteresis`` and/or ``static_gain_m_per_v``, optional
    ``creep`` of type ``linear``, optional ``shaper`` with ``wn``, ``zeta``);
    ``sample_period`` s.  Raises ValueError naming the missing or bad part.
    """

    def __init__(self, params: Mapping[str, Any], sample_period: float) -> None:
        if not isinstance(params, Mapping):
            raise ValueError("params: expected a model mapping")
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"sample_period: must be > 0 (s), got {sample_period!r}")
        if "hysteresis" not in params and "static_gain_m_per_v" not in params:
            raise ValueError("params: need 'hysteresis' or 'static_gain_m_per_v'")
        self.params = dict(params)
        self.sample_period = float(sample_period)
        static_model(self.params)  # validate now
        creep = self.params.get("creep")
        if creep is not None and creep.get("type") != "linear":
            raise ValueError(
                f"creep: type {creep.get('type')!r} is not supported (expected 'linear', "
                "as identify writes)"
            )
        shaper = self.params.get("shaper")
        if shaper is not None:
            SecondOrderModel(float(shaper["wn"]), float(shaper["zeta"]))

    @property
    def has_creep(self) -> bool:
        return "creep" in self.params

    @property
    def has_mode(self) -> bool:
        return "shaper" in self.params

    def static(self, v: np.ndarray) -> np.ndarray:
        """Static (hysteresis) model: V -> m, from its initial state."""
        return np.asarray(static_model(self.params).process(np.asarray(v, dtype=float)))

    def creep(self, u: np.ndarray) -> np.ndarray:
        """Creep model y = (a + Gcr) u about u[0] (m -> m); identity without creep."""
        if not self.has_creep:
            return np.asarray(u, dtype=float)
        u = np.asarray(u, dtype=float)
        return creep_model_output(self.params["creep"], u - u[0], self.sample_period) + u[0]

    def dynamics(self, c: np.ndarray) -> np.ndarray:
        """Lightly damped mode (unit gain) about c[0] (m -> m); identity without it."""
        if not self.has_mode:
            return np.asarray(c, dtype=float)
        s = self.params["shaper"]
        y = second_order_response(
            np.asarray(c, dtype=float), float(s["wn"]), float(s["zeta"]), self.sample_period
        )
        # a mode's latency that diagnose wrote (diagnosed.vibration.delay_s, s)
        delay = float(
            ((self.params.get("diagnosed") or {}).get("vibration") or {}).get("delay_s", 0)
        )
        if delay > 0:
            t = np.arange(y.size) * self.sample_period
            y = np.interp(t - delay, t, y)
        return y

    def predict(self, v: np.ndarray) -> np.ndarray:
        """Displacement (m) the model predicts for the drive voltage ``v`` (V)."""
        return self.dynamics(self.creep(self.static(v)))
