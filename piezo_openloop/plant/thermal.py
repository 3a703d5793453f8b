"""Ambient temperature profiles and the actuator temperature (degC).

The thesis observed a clear change of stroke between the cold and the hot season; the
plant models it as coefficients per kelvin on the gain and on the creep (see
:class:`~piezo_openloop.plant.plant.Plant`), driven by the actuator temperature, which
follows the ambient profile through an optional first-order thermal lag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from piezo_openloop.plant.config import TEMPERATURE_PROFILES


def constant_profile(t: np.ndarray, ambient_c: float) -> np.ndarray:
    """``T(t) = ambient_c`` (degC) at times ``t`` (s)."""
    return np.full(np.shape(t), float(ambient_c))


def ramp_profile(
    t: np.ndarray, ambient_c: float, ramp_c_per_s: float, ramp_duration_s: float = 0.0
) -> np.ndarray:
    """Linear ramp from ``ambient_c`` at ``ramp_c_per_s`` (K/s), held after
    ``ramp_duration_s`` (s) when that is > 0."""
    tt = np.asarray(t, dtype=float)
    if ramp_duration_s > 0:
        tt = np.minimum(tt, ramp_duration_s)
    return ambient_c + ramp_c_per_s * tt


def sine_profile(
    t: np.ndarray, ambient_c: float, amplitude_c: float, period_s: float
) -> np.ndarray:
    """``ambient_c + amplitude_c sin(2 pi t / period_s)`` (degC)."""
    if not period_s > 0:
        raise ValueError(f"thermal.sine_period_s must be > 0, got {period_s!r}")
    return ambient_c + amplitude_c * np.sin(2.0 * math.pi * np.asarray(t, dtype=float) / period_s)


def steps_profile(
    t: np.ndarray, ambient_c: float, step_times_s: Sequence[float], step_values_c: Sequence[float]
) -> np.ndarray:
    """``ambient_c`` before the first step time, then ``step_values_c[i]`` from
    ``step_times_s[i]`` (s, increasing) on."""
    times = np.asarray(step_times_s, dtype=float)
    values = np.asarray(step_values_c, dtype=float)
    if times.shape != values.shape or times.size == 0:
        raise ValueError("thermal.step_times_s and thermal.step_values_c must have equal length")
    if np.any(np.diff(times) < 0):
        raise ValueError("thermal.step_times_s must be increasing")
    idx = np.searchsorted(times, np.asarray(t, dtype=float), side="right")
    table = np.concatenate([[float(ambient_c)], values])
    return table[idx]


class ActuatorTemperature:
    """Actuator temperature at sample ``k`` (time ``k / fs``), degC.

    ``T_amb`` from the configured profile; ``T[k] = e T[k-1] + (1 - e) T_amb[k]`` with
    ``e = exp(-Ts / time_constant_s)`` (``T = T_amb`` when the time constant is 0), the lag
    starting in equilibrium with ``T_amb(0)``.  Disabled: constant ``reference_c``.
    """

    def __init__(self, cfg: dict, sample_period_s: float) -> None:
        self.enabled = bool(cfg["enabled"])
        self.reference_c = float(cfg["reference_c"])
        if cfg["profile"] not in TEMPERATURE_PROFILES:
            raise ValueError(
                f"plant.thermal.profile must be one of {TEMPERATURE_PROFILES},"
                f" got {cfg['profile']!r}"
            )
        if cfg["time_constant_s"] < 0:
            raise ValueError("plant.thermal.time_constant_s must be >= 0")
        self.cfg = cfg
        self.ts = float(sample_period_s)
        tc = float(cfg["time_constant_s"])
        self.e = math.exp(-self.ts / tc) if tc > 0 else 0.0
        self.ambient(np.zeros(1))  # validate the profile parameters now
        self.reset()

    def reset(self) -> None:
        self.value = float(self.ambient(np.zeros(1))[0]) if self.enabled else self.reference_c

    def ambient(self, t: np.ndarray) -> np.ndarray:
        """Ambient temperature (degC) at times ``t`` (s)."""
        c = self.cfg
        kind = c["profile"]
        if kind == "constant":
            return constant_profile(t, c["ambient_c"])
        if kind == "ramp":
            return ramp_profile(t, c["ambient_c"], c["ramp_c_per_s"], c["ramp_duration_s"])
        if kind == "sine":
            return sine_profile(t, c["ambient_c"], c["sine_amplitude_c"], c["sine_period_s"])
        return steps_profile(t, c["ambient_c"], c["step_times_s"], c["step_values_c"])

    def sample(self, k: int) -> float:
        """Actuator temperature (degC) for sample ``k``; advances the state (lean path)."""
        if not self.enabled:
            return self.reference_c
        if self.cfg["profile"] == "constant":
            ta = float(self.cfg["ambient_c"])
        else:
            ta = float(self.ambient(np.array([k * self.ts]))[0])
        if self.e != 0.0:
            ta = self.e * self.value + (1.0 - self.e) * ta
        self.value = ta
        return ta

    def constant_value(self) -> float | None:
        """The temperature of every coming sample if it cannot change (disabled, or the
        lag settled on a constant ambient: ``e T + (1 - e) T_amb == T`` exactly, so the
        recursion returns T throughout), else None (degC)."""
        if not self.enabled:
            return self.reference_c
        if self.cfg["profile"] != "constant":
            return None
        t, ta = self.value, float(self.cfg["ambient_c"])
        if self.e == 0.0:
            return ta
        return t if self.e * t + (1.0 - self.e) * ta == t else None

    def samples(self, k0: int, n: int) -> np.ndarray:
        """Actuator temperature for samples ``k0 .. k0 + n - 1``; advances the state."""
        fixed = self.constant_value()
        if fixed is not None:
            if n and self.enabled:
                self.value = fixed
            return np.full(n, fixed)
        amb = self.ambient((k0 + np.arange(n)) * self.ts)
        if self.e == 0.0:
            out = amb
        else:
            out = np.empty(n)
            t, e = self.value, self.e
            b = 1.0 - e
            for i, ta in enumerate(amb.tolist()):
                t = e * t + b * ta
                out[i] = t
        if n:
            self.value = float(out[-1])
        return out
