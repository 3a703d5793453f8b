"""Discrete PI / PID position controllers: the thesis's closed-loop baseline.

Thesis eq. 3.1 / 3.11 (and eq. 3.28 for the feedforward term):

    u(k) = Kp e(k) + Ki I(k) + ff r(k),   e(k) = r(k) - y(k),   I(k) = I(k-1) + Ts e(k)

(backward-Euler integral, so a constant error acts in the same sample), r and y in m, u in V,
Kp V/m, Ki V/(m s), ff V/m (the thesis's V* = (k/alpha) r uses ff = k/alpha).  The output
is clipped to the driver limits [u_min, u_max].

Anti-windup: *conditional integration* (clamping).  The integral is not advanced in a
sample where the unclipped output would exceed a limit and the error pushes it further
out (sign(Ki e) = sign of the violation); it keeps integrating as soon as the error turns.

Non-finite reference or measurement: the sample is rejected (state untouched, the
previous output repeated, ``rejected_count`` incremented).

:class:`SlowingIntegralController` is the calibration-hold loop of the bimorph creep
controller (docs/models.md s.3): integral action whose time constant grows with the time
since the step.

These controllers take two inputs (reference, measurement), so they are not
StreamingBlocks.  ``process`` replays recorded data only (in a real loop the
measurement depends on u); :func:`simulate_closed_loop` runs a loop against a plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.checks import finite_number, nonnegative_number


def _pair(name_a: str, a: Sequence[float] | np.ndarray, name_b: str, b: Any) -> tuple:
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{name_a} must be a 1-D array, got shape {x.shape}")
    if y.shape != x.shape:
        raise ValueError(f"{name_b} must have the shape of {name_a} {x.shape}, got {y.shape}")
    return x, y


class PIController:
    """Discrete PI with feedforward, output limits and conditional-integration anti-windup.

    kp V/m, ki V/(m s) (both >= 0: positive-gain plant), sample_period s, u_min/u_max V,
    feedforward_gain V/m.  ``anti_windup=False`` only for comparison studies.
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        sample_period: float,
        u_min: float,
        u_max: float,
        feedforward_gain: float = 0.0,
        anti_windup: bool = True,
    ) -> None:
        self.kp = nonnegative_number("kp", kp)
        self.ki = nonnegative_number("ki", ki)
        self.sample_period = finite_number("sample_period", sample_period)
        if self.sample_period <= 0.0:
            raise ValueError(f"sample_period must be > 0 s, got {sample_period!r}")
        self.u_min = finite_number("u_min", u_min)
        self.u_max = finite_number("u_max", u_max)
        if not self.u_min < self.u_max:
            raise ValueError(f"u_max ({u_max!r}) must be greater than u_min ({u_min!r})")
        self.feedforward_gain = finite_number("feedforward_gain", feedforward_gain)
        self.anti_windup = bool(anti_windup)
        self.reset()

    def reset(self) -> None:
        """Zero the integral (m s) and the held output; clear the counters."""
        self.integral = 0.0
        self.u = min(max(0.0, self.u_min), self.u_max)
        self.rejected_count = 0
        self.saturated_count = 0

    def _limit(self, v: float, e: float, integral_new: float, rest: float) -> float:
        """Clip v; with anti-windup keep the old integral when it would deepen saturation."""
        if v > self.u_max:
            if self.anti_windup and self.ki * e > 0.0:
                integral_new = self.integral
                v = rest + self.ki * integral_new
            self.saturated_count += 1
        elif v < self.u_min:
            if self.anti_windup and self.ki * e < 0.0:
                integral_new = self.integral
                v = rest + self.ki * integral_new
            self.saturated_count += 1
        self.integral = integral_new
        return min(max(v, self.u_min), self.u_max)

    def _derivative_term(self, y: float) -> float:
        """Extra control term from the measurement (V); none for PI."""
        return 0.0

    def step(self, reference: float, measurement: float) -> float:
        """One sample: reference and measurement in m -> drive voltage in V."""
        r = float(reference)
        y = float(measurement)
        if not (math.isfinite(r) and math.isfinite(y)):
            self.rejected_count += 1
            return self.u
        e = r - y
        integral_new = self.integral + self.sample_period * e
        rest = self.kp * e + self._derivative_term(y) + self.feedforward_gain * r
        self.u = self._limit(rest + self.ki * integral_new, e, integral_new, rest)
        return self.u

    def process(
        self, reference: Sequence[float] | np.ndarray, measurement: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """Replay recorded (reference, measurement) arrays (m) -> u (V); equals stepping."""
        r, y = _pair("reference", reference, "measurement", measurement)
        out = np.empty_like(r)
        step = self.step
        for k in range(r.size):
            out[k] = step(r[k], y[k])
        return out

    def to_params(self) -> dict[str, Any]:
        return {
            "kp": self.kp,
            "ki": self.ki,
            "sample_period": self.sample_period,
            "u_min": self.u_min,
            "u_max": self.u_max,
            "feedforward_gain": self.feedforward_gain,
            "anti_windup": self.anti_windup,
        }

    _REQUIRED: tuple[str, ...] = ("kp", "ki", "sample_period", "u_min", "u_max")
    _OPTIONAL: tuple[str, ...] = ("feedforward_gain", "anti_windup")

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PIController:
        missing = [k for k in cls._REQUIRED if k not in params]
        if missing:
            kind = "PID" if "kd" in cls._REQUIRED else "PI"
            raise ValueError(f"{kind} controller params: missing '{missing[0]}'")
        return cls(**{k: params[k] for k in cls._REQUIRED + cls._OPTIONAL if k in params})


class PIDController(PIController):
    """PI plus a filtered derivative on the measurement (for calibration hold experiments).

    D(s) = -kd s / (tau s + 1) acting on y (no derivative kick on reference steps),
    backward Euler:  d(k) = a d(k-1) - (kd / (tau + Ts)) (y(k) - y(k-1)),  a = tau/(tau+Ts).
    kd V s/m, derivative_filter_tau s (> 0).  Anti-windup as in PIController.
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        sample_period: float,
        u_min: float,
        u_max: float,
        derivative_filter_tau: float,
        feedforward_gain: float = 0.0,
        anti_windup: bool = True,
    ) -> None:
        self.kd = nonnegative_number("kd", kd)
        self.derivative_filter_tau = finite_number("derivative_filter_tau", derivative_filter_tau)
        if self.derivative_filter_tau <= 0.0:
            raise ValueError(f"derivative_filter_tau must be > 0 s, got {derivative_filter_tau!r}")
        super().__init__(kp, ki, sample_period, u_min, u_max, feedforward_gain, anti_windup)
        denom = self.derivative_filter_tau + self.sample_period
        self._d_pole = self.derivative_filter_tau / denom
        self._d_gain = self.kd / denom

    def reset(self) -> None:
        super().reset()
        self.derivative = 0.0
        self._y_prev = math.nan  # first sample: no derivative

    def _derivative_term(self, y: float) -> float:
        if self._y_prev == self._y_prev:  # not NaN: no derivative on the first sample
            self.derivative = self._d_pole * self.derivative - self._d_gain * (y - self._y_prev)
        self._y_prev = y
        return self.derivative

    def to_params(self) -> dict[str, Any]:
        p = super().to_params()
        p["kd"] = self.kd
        p["derivative_filter_tau"] = self.derivative_filter_tau
        return p

    _REQUIRED = (*PIController._REQUIRED, "kd", "derivative_filter_tau")


class SlowingIntegralController:
    """Integral-only hold whose time constant grows with the time since the step.

    ``u(k) = u(k-1) + (Ts / tau(k)) e(k) / plant_gain``,  ``tau(k) = max(tau_min_s,
    lag_fraction * k Ts)``, output clipped to [u_min, u_max] (V); e in m, plant gain in
    m/V.  Creep slows as 1/t, so the loop may slow with it: its lag stays a constant
    fraction of the elapsed time while ever less sensor noise reaches the drive.  A fixed
    fast loop (a PID tuned per sample) holds the displacement as well but makes the
    drive chatter on the sensor noise and quantisation, and on a plant whose small
    hysteresis loops do not close (Bouc-Wen with beta = gamma) that chatter ratchets the
    displacement: the recorded hold voltage then is not the voltage a smooth open-loop
    law could replay.  Non-finite inputs are rejected as in :class:`PIController`.
    """

    def __init__(
        self,
        sample_period: float,
        plant_gain_m_per_v: float,
        lag_fraction: float = 0.1,
        tau_min_s: float = 0.02,
        u_min: float = -math.inf,
        u_max: float = math.inf,
    ) -> None:
        for name, value in (
            ("sample_period", sample_period),
            ("plant_gain_m_per_v", plant_gain_m_per_v),
            ("tau_min_s", tau_min_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
        if not (math.isfinite(lag_fraction) and lag_fraction >= 0):
            raise ValueError(f"lag_fraction: must be finite and >= 0, got {lag_fraction!r}")
        if not u_min < u_max:
            raise ValueError(f"u_min must be < u_max, got {u_min!r} >= {u_max!r}")
        self.sample_period = float(sample_period)
        self.plant_gain = float(plant_gain_m_per_v)
        self.lag_fraction = float(lag_fraction)
        self.tau_min = float(tau_min_s)
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        self.reset()

    def reset(self) -> None:
        self._k = 0
        self._u = 0.0
        self.rejected_count = 0

    def step(self, reference: float, measurement: float) -> float:
        """One sample: reference and measurement (m) -> drive (V)."""
        r, y = float(reference), float(measurement)
        if not (math.isfinite(r) and math.isfinite(y)):
            self.rejected_count += 1
            return self._u
        tau = max(self.tau_min, self.lag_fraction * self._k * self.sample_period)
        self._k += 1
        u = self._u + (self.sample_period / tau) * (r - y) / self.plant_gain
        self._u = min(max(u, self.u_min), self.u_max)
        return self._u


def simulate_closed_loop(
    controller: PIController | SlowingIntegralController,
    plant_step_fn: Callable[[float], float],
    reference: Sequence[float] | np.ndarray,
    initial_measurement: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the sampled loop: u[k] = controller.step(r[k], y[k-1]); y[k] = plant_step_fn(u[k]).

    The measurement used at sample k is the plant output after the previous sample
    (one-sample delay of a sampled loop; y[-1] = initial_measurement, m).  Returns (u V,
    y m) arrays of len(reference).  ``plant_step_fn`` is e.g. a StreamingBlock's ``step``.
    """
    r = np.asarray(reference, dtype=float)
    if r.ndim != 1:
        raise ValueError(f"reference must be a 1-D array, got shape {r.shape}")
    u = np.empty_like(r)
    y = np.empty_like(r)
    meas = float(initial_measurement)
    step = controller.step
    for k in range(r.size):
        u[k] = step(r[k], meas)
        meas = float(plant_step_fn(u[k]))
        y[k] = meas
    return u, y
