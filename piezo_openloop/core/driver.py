"""Safety logic of the actuator driver, as a pure core block (no ROS).

The ``actuator_driver`` node is a thin adapter: every incoming ``voltage_command`` sample
goes through :meth:`SafeDriver.step`; a timer calls :meth:`SafeDriver.idle` for sample
periods in which nothing arrived; the output is published as ``drive_voltage``.

Per sample, in this order (each clamping reason has its own counter):

1. *Reject* a command that is not a finite real number (NaN, +-inf, a huge int beyond
   float range, None, bool, str), or one at a time that is not finite: a fault, the driver
   goes to the safe state at once (state "watchdog": ramp to ``safe_voltage`` at the slew
   limit, then "safe"), never holds -- ``rejected_count`` (``watchdog_count`` counts the
   trip).
2. *Range*: clip the target to [v_min, v_max] -- ``range_count``.
3. *Frequency/amplitude guard* (optional, docs/models.md s.5: benders broke at 120 um and
   150 Hz): a swing detector on the clipped command.  A swing is a reversal of at least
   2 * max_amplitude_v (peak to peak) from the last extreme; a sine of amplitude A > max
   amplitude gives one swing per half period.  Two swings closer than
   1 / (2 max_frequency_hz) mean an oscillation above max_frequency_hz at more than the
   amplitude limit: the guard trips (``guard_trips``) and, until ``guard_hold_s`` after
   the last offending swing, the target is held at the centre of the last swing
   (``guard_count`` counts the held samples, state "frequency_guard").  Oscillations
   smaller than max_amplitude_v or slower than max_frequency_hz pass untouched.
4. *Soft start* (``soft_start_s`` > 0): when a command arrives in state "safe" or
   "watchdog" (the first command of a run, from rest, or the first after a fault), the
   output moves from where it is towards the target at most
   (v_max - v_min) * sample_period / soft_start_s per sample (the full range in
   soft_start_s; never faster than the slew limit) until it first reaches the target;
   from then on only the slew limit applies -- ``soft_start_count``.  A chain output
   that starts at rest is not touched; one that starts away from it (a reference not at
   rest, the 1 / (1 - pole) jump of a rate-dependent inverse) is ramped to instead of
   jumped to (docs/models.md s.1 "Soft start").
5. *Slew*: the output moves at most slew_rate_v_per_s * sample_period per sample --
   ``slew_count``.  (A sine of amplitude A at f has peak rate 2 pi f A, so the slew limit
   is itself an amplitude x frequency limit; the guard removes what the slew limit would
   only distort into a triangle wave.)

Watchdog: when no *accepted* command has arrived for ``watchdog_timeout_s`` (checked in
:meth:`check_watchdog`, :meth:`idle` and on rejected samples), the driver enters state
"watchdog" and ramps at the slew limit to ``safe_voltage``; once there it is "safe".
The watchdog compares times of one clock: the node calls it on a monotonic clock, so a
sample clock that stops (``use_sim_time``) or a NaN time cannot keep it from firing (a
non-finite time is itself a fault).  The next accepted command resumes
"running" (the soft start, or without it the slew limit, applies to the way back).
Initial state: "safe", output at safe_voltage.

Guarantees for any input sequence: v_min <= v_out <= v_max and
|v_out(k) - v_out(k-1)| <= slew_rate_v_per_s * sample_period (to rounding, ~1 ulp); in
the soft start, <= (v_max - v_min) * sample_period / soft_start_s.
Times are in s (any clock, e.g. the sample stamps); without ``t`` a call advances the
driver's own clock by one sample period.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.checks import finite_number

STATES = ("safe", "running", "frequency_guard", "watchdog")


def _as_float(x: Any) -> float:
    """A real number as float; NaN for anything else (None, bool, str, an int beyond the
    float range, ...)."""
    if type(x) is float:
        return x
    if isinstance(x, numbers.Real) and not isinstance(x, bool):
        try:
            return float(x)
        except (OverflowError, ValueError, TypeError):
            return math.nan
    return math.nan


def _optional_positive(name: str, value: Any) -> float | None:
    """None or <= 0 -> disabled (None); ROS params have no null, so 0.0 means 'off'."""
    if value is None:
        return None
    v = finite_number(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0 (0 = disabled), got {value!r}")
    return v if v > 0.0 else None


@dataclass(frozen=True)
class DriverLimits:
    """Limits of one drive channel (SI: V, V/s, Hz, s).

    ``max_frequency_hz`` and ``max_amplitude_v`` enable the frequency/amplitude guard
    together (both None/0 = off); ``guard_hold_s`` defaults to 2 / max_frequency_hz.
    ``soft_start_s``: the soft start's time for the full range (s; None/0 = off, the
    default here; the node's default is the parameter schema's).
    """

    v_min: float
    v_max: float
    slew_rate_v_per_s: float
    max_frequency_hz: float | None = None
    max_amplitude_v: float | None = None
    safe_voltage: float = 0.0
    watchdog_timeout_s: float = 0.1
    guard_hold_s: float | None = None
    soft_start_s: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "v_min", finite_number("v_min", self.v_min))
        set_(self, "v_max", finite_number("v_max", self.v_max))
        if not self.v_min < self.v_max:
            raise ValueError(f"v_max ({self.v_max}) must be greater than v_min ({self.v_min})")
        set_(self, "slew_rate_v_per_s", finite_number("slew_rate_v_per_s", self.slew_rate_v_per_s))
        if self.slew_rate_v_per_s <= 0.0:
            raise ValueError(f"slew_rate_v_per_s must be > 0, got {self.slew_rate_v_per_s}")
        set_(
            self, "max_frequency_hz", _optional_positive("max_frequency_hz", self.max_frequency_hz)
        )
        set_(self, "max_amplitude_v", _optional_positive("max_amplitude_v", self.max_amplitude_v))
        if (self.max_frequency_hz is None) != (self.max_amplitude_v is None):
            missing = "max_amplitude_v" if self.max_amplitude_v is None else "max_frequency_hz"
            raise ValueError(
                f"{missing} must be set too: the guard needs a frequency and an amplitude"
            )
        set_(self, "safe_voltage", finite_number("safe_voltage", self.safe_voltage))
        if not self.v_min <= self.safe_voltage <= self.v_max:
            raise ValueError(f"safe_voltage ({self.safe_voltage}) must lie in [v_min, v_max]")
        set_(
            self, "watchdog_timeout_s", finite_number("watchdog_timeout_s", self.watchdog_timeout_s)
        )
        if self.watchdog_timeout_s <= 0.0:
            raise ValueError(f"watchdog_timeout_s must be > 0, got {self.watchdog_timeout_s}")
        hold = _optional_positive("guard_hold_s", self.guard_hold_s)
        if hold is None and self.max_frequency_hz is not None:
            hold = 2.0 / self.max_frequency_hz
        set_(self, "guard_hold_s", hold)
        set_(self, "soft_start_s", _optional_positive("soft_start_s", self.soft_start_s))

    @property
    def guard_enabled(self) -> bool:
        return self.max_frequency_hz is not None

    def to_params(self) -> dict[str, Any]:
        """ROS-2-safe dict; a disabled guard is written as 0.0."""
        return {k: (0.0 if v is None else float(v)) for k, v in asdict(self).items()}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> DriverLimits:
        known = set(cls.__dataclass_fields__)
        unknown = set(params) - known
        if unknown:
            raise ValueError(f"driver limits: unknown parameter(s) {sorted(unknown)}")
        for name in ("v_min", "v_max", "slew_rate_v_per_s"):
            if name not in params:
                raise ValueError(f"driver limits: missing '{name}'")
        return cls(**dict(params))


class SafeDriver:
    """One drive channel's safety filter: commands (V) in, safe drive voltage (V) out."""

    def __init__(self, limits: DriverLimits, sample_period: float) -> None:
        if not isinstance(limits, DriverLimits):
            raise ValueError(f"limits must be a DriverLimits, got {type(limits).__name__}")
        self.limits = limits
        self.sample_period = finite_number("sample_period", sample_period)
        if self.sample_period <= 0.0:
            raise ValueError(f"sample_period must be > 0 s, got {sample_period!r}")
        self._v_min = limits.v_min
        self._v_max = limits.v_max
        self._dv = limits.slew_rate_v_per_s * self.sample_period
        self._safe = limits.safe_voltage
        self._timeout = limits.watchdog_timeout_s
        self._guard = limits.guard_enabled
        soft = limits.soft_start_s
        # the soft start's step per sample (V), never above the slew limit's
        span = limits.v_max - limits.v_min
        self._soft_dv = None if soft is None else min(self._dv, span * self.sample_period / soft)
        if self._guard:
            self._swing_pp = 2.0 * float(limits.max_amplitude_v)
            self._min_half_period = 0.5 / float(limits.max_frequency_hz)
            self._hold = float(limits.guard_hold_s)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: output at safe_voltage, state 'safe', counters zero."""
        self.v_out = self._safe
        self.state = "safe"
        self.t = -self.sample_period  # the first call without t is at t = 0
        self.last_input_t = -math.inf
        self.rejected_count = 0
        self.range_count = 0
        self.slew_count = 0
        self.guard_count = 0
        self.guard_trips = 0
        self.watchdog_count = 0
        self.soft_start_count = 0
        self._soft = False  # in the soft start (armed when a command leaves rest)
        self._reset_guard()

    def _reset_guard(self) -> None:
        self._dir = 1.0
        self._ext = math.nan  # extreme of the current swing
        self._last_ext = math.nan  # extreme of the previous swing
        self._t_swing = -math.inf
        self._guard_until = -math.inf
        self._centre = self._safe

    def counters(self) -> dict[str, int]:
        """All clamping counters (for diagnostics)."""
        return {
            "rejected": self.rejected_count,
            "range": self.range_count,
            "slew": self.slew_count,
            "guard_samples": self.guard_count,
            "guard_trips": self.guard_trips,
            "watchdog_trips": self.watchdog_count,
            "soft_start": self.soft_start_count,
        }

    def check_watchdog(self, now_s: float) -> bool:
        """Trip the watchdog if no command was accepted for watchdog_timeout_s (or
        ``now_s`` is not a finite time).

        Returns True while the driver is in the watchdog ramp or has reached the safe state.
        """
        if self.state in ("running", "frequency_guard"):
            now_s = _as_float(now_s)
            if not now_s - self.last_input_t <= self._timeout:  # NaN trips too
                self.state = "watchdog"
                self.watchdog_count += 1
                self._reset_guard()
        return self.state in ("watchdog", "safe")

    def _slew_to(self, target: float) -> float:
        v = self.v_out
        d = target - v
        dv = self._dv
        if d > dv:
            v = v + dv
            self.slew_count += 1
        elif d < -dv:
            v = v - dv
            self.slew_count += 1
        else:
            v = target
        v = min(max(v, self._v_min), self._v_max)
        self.v_out = v
        return v

    def _soft_start(self, target: float) -> float:
        """Step 4 of the module docstring: towards ``target`` at the soft start's rate,
        until the output first reaches it."""
        v = self.v_out
        sdv = self._soft_dv
        if target - v > sdv:
            self.soft_start_count += 1
            return v + sdv
        if v - target > sdv:
            self.soft_start_count += 1
            return v - sdv
        self._soft = False  # joined: only the slew limit from here on
        return target

    def _frequency_guard(self, v: float, t: float) -> float:
        """Swing detector (module docstring, step 3); returns the guarded target."""
        ext = self._ext
        if ext != ext:  # NaN: first sample after a reset
            self._ext = v
        elif (v - ext) * self._dir >= 0.0:
            self._ext = v
        elif (ext - v) * self._dir >= self._swing_pp:
            # a reversal of at least 2 * max_amplitude_v: one half period completed
            if t - self._t_swing < self._min_half_period:
                if t >= self._guard_until:
                    self.guard_trips += 1
                last = self._last_ext
                self._centre = 0.5 * (ext + last) if last == last else 0.5 * (ext + v)
                self._guard_until = t + self._hold
            self._t_swing = t
            self._last_ext = ext
            self._ext = v
            self._dir = -self._dir
        if t < self._guard_until:
            self.guard_count += 1
            self.state = "frequency_guard"
            return self._centre
        self.state = "running"
        return v

    def _time(self, t: Any) -> float:
        """The sample's time (s): own clock without ``t``; NaN for a time that is not a
        finite real number (the clock is left where it was)."""
        if t is None:
            self.t += self.sample_period
            return self.t
        t = _as_float(t)
        if math.isfinite(t):
            self.t = t
        return t

    def _to_safe_state(self) -> float:
        """A fault: ramp to safe_voltage at the slew limit (state "watchdog", then "safe")."""
        if self.state in ("running", "frequency_guard"):
            self.state = "watchdog"
            self.watchdog_count += 1
            self._reset_guard()
        v = self._slew_to(self._safe)
        if v == self._safe:
            self.state = "safe"
        return v

    def step(self, v_command: Any, t: float | None = None) -> float:
        """One command sample (V) at time t (s) -> drive voltage (V)."""
        t = self._time(t)
        v = _as_float(v_command)
        if not (math.isfinite(v) and math.isfinite(t)):
            self.rejected_count += 1
            return self._to_safe_state()
        self.last_input_t = t
        if self.state in ("safe", "watchdog"):  # a start from rest (or from a fault)
            self._soft = self._soft_dv is not None
        if v > self._v_max:
            v = self._v_max
            self.range_count += 1
        elif v < self._v_min:
            v = self._v_min
            self.range_count += 1
        if self._guard:
            v = self._frequency_guard(v, t)
        else:
            self.state = "running"
        if self._soft:
            v = self._soft_start(v)
        return self._slew_to(v)

    def idle(self, t: float | None = None) -> float:
        """A sample period without a command: hold, or ramp to safe_voltage on watchdog."""
        t = self._time(t)
        if not math.isfinite(t):
            return self._to_safe_state()
        if self.check_watchdog(t):
            v = self._slew_to(self._safe)
            if v == self._safe:
                self.state = "safe"
            return v
        return self._slew_to(self.v_out)

    def process(
        self, v_command: Sequence[float] | np.ndarray, t: Sequence[float] | np.ndarray | None = None
    ) -> np.ndarray:
        """A batch of commands (V), optional sample times (s) -> drive voltages; equals stepping."""
        x = np.asarray(v_command, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"v_command must be a 1-D array, got shape {x.shape}")
        step = self.step
        if t is None:  # Python floats: the same values as numpy scalars, faster to step
            return np.array(self._steps(x.tolist()), dtype=float).reshape(x.shape)
        tt = np.asarray(t, dtype=float)
        if tt.shape != x.shape:
            raise ValueError(f"t must have the shape of v_command {x.shape}, got {tt.shape}")
        out = [step(v, tk) for v, tk in zip(x.tolist(), tt.tolist(), strict=True)]
        return np.array(out, dtype=float).reshape(x.shape)

    def _steps(self, commands: list[float]) -> list[float]:
        """:meth:`step` of each command (floats) on the driver's own clock, inlined: the
        same arithmetic, states and counters (the node's hot path: a call per sample
        cost 1.4-2.9 us, about 2x this).  A sample that is not finite, or whose time
        would not be, goes through :meth:`step` itself."""
        out: list[float] = []
        append = out.append
        isfinite = math.isfinite
        period, v_min, v_max, dv = self.sample_period, self._v_min, self._v_max, self._dv
        guard, soft_start = self._guard, self._soft_dv is not None
        for v in commands:
            t = self.t + period  # _time(None)
            if not (isfinite(v) and isfinite(t)):
                append(self.step(v))
                continue
            self.t = self.last_input_t = t
            if self.state in ("safe", "watchdog"):  # a start from rest (or from a fault)
                self._soft = soft_start
            if v > v_max:
                v = v_max
                self.range_count += 1
            elif v < v_min:
                v = v_min
                self.range_count += 1
            if guard:
                v = self._frequency_guard(v, t)
            else:
                self.state = "running"
            if self._soft:
                v = self._soft_start(v)
            vo = self.v_out  # _slew_to(v)
            if v - vo > dv:
                v = vo + dv
                self.slew_count += 1
            elif v - vo < -dv:
                v = vo - dv
                self.slew_count += 1
            v = min(max(v, v_min), v_max)
            self.v_out = v
            append(v)
        return out

    def end_ramp(self, max_samples: int) -> np.ndarray:
        """The end of a run by design (not a fault): up to ``max_samples`` drive values
        (V), one per sample period, from the last output to ``safe_voltage`` at the slew
        limit.  Call it until it returns an empty array; the driver is then in state
        "safe" (no counter moves: it is neither a watchdog trip nor a clamp)."""
        out = []
        v, safe, dv = self.v_out, self._safe, self._dv
        while v != safe and len(out) < max_samples:
            step = safe if abs(safe - v) <= dv else v + math.copysign(dv, safe - v)
            step = min(max(step, self._v_min), self._v_max)
            if step == v:  # safe_voltage beyond the range: the nearest limit is the end
                safe = v
                break
            v = step
            out.append(v)
        self.v_out = v
        if v == safe:
            self.state = "safe"
            self._reset_guard()
        return np.asarray(out, dtype=float)

    def to_params(self) -> dict[str, Any]:
        return {"sample_period": self.sample_period, "limits": self.limits.to_params()}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> SafeDriver:
        if "sample_period" not in params or "limits" not in params:
            raise ValueError("safe driver params: need 'sample_period' and 'limits'")
        return cls(DriverLimits.from_params(params["limits"]), params["sample_period"])
