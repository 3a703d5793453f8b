"""Second-order model of the fast dynamics and its identification (docs/models.md s.4).

G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2); wn in rad/s, zeta dimensionless, K the static
gain in output unit per input unit (m/m after hysteresis and creep compensation).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import optimize, signal

from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.core.metrics import fit_percent


class SecondOrderModel:
    """G(s) = gain wn^2 / (s^2 + 2 zeta wn s + wn^2)."""

    def __init__(self, wn: float, zeta: float, gain: float = 1.0) -> None:
        if not (np.isfinite(wn) and wn > 0):
            raise ValueError(f"wn: natural frequency must be positive (rad/s), got {wn}")
        if not (np.isfinite(zeta) and zeta >= 0):
            raise ValueError(f"zeta: damping ratio must be >= 0, got {zeta}")
        if not np.isfinite(gain):
            raise ValueError(f"gain: must be finite, got {gain}")
        self.wn = float(wn)
        self.zeta = float(zeta)
        self.gain = float(gain)

    @property
    def num(self) -> list[float]:
        return [self.gain * self.wn**2]

    @property
    def den(self) -> list[float]:
        return [1.0, 2 * self.zeta * self.wn, self.wn**2]

    @property
    def damped_frequency(self) -> float:
        """wd = wn sqrt(1 - zeta^2) in rad/s (0 when zeta >= 1)."""
        return self.wn * np.sqrt(max(0.0, 1 - self.zeta**2))

    def to_discrete(self, Ts: float) -> DiscreteTransferFunction:
        """ZOH-exact discretisation at sample period ``Ts`` (s), a streaming block."""
        return DiscreteTransferFunction.from_continuous(self.num, self.den, Ts, "zoh")

    def step_response(self, t: Sequence[float] | np.ndarray) -> np.ndarray:
        """Unit-step response at times ``t`` (s), step at t = 0 (0 for t < 0)."""
        t = np.asarray(t, dtype=float)
        tp = np.clip(t, 0.0, None)
        z, wn = self.zeta, self.wn
        if z < 1:
            wd = wn * np.sqrt(1 - z**2)
            y = 1 - np.exp(-z * wn * tp) * (
                np.cos(wd * tp) + z / np.sqrt(1 - z**2) * np.sin(wd * tp)
            )
        elif z == 1:
            y = 1 - np.exp(-wn * tp) * (1 + wn * tp)
        else:
            r = np.sqrt(z**2 - 1)
            p1, p2 = -wn * (z - r), -wn * (z + r)
            y = 1 + (p2 * np.exp(p1 * tp) - p1 * np.exp(p2 * tp)) / (p1 - p2)
        return np.where(t >= 0, self.gain * y, 0.0)

    def frequency_response(self, w: Sequence[float] | np.ndarray) -> np.ndarray:
        """Complex G(jw) at angular frequencies ``w`` (rad/s)."""
        _, h = signal.freqs(self.num, self.den, worN=np.asarray(w, dtype=float))
        return h

    def to_params(self) -> dict[str, Any]:
        return {"type": "second_order", "wn": self.wn, "zeta": self.zeta, "gain": self.gain}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> SecondOrderModel:
        try:
            return cls(float(params["wn"]), float(params["zeta"]), float(params.get("gain", 1.0)))
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from second-order model parameters") from None


def _uniform_period(t: np.ndarray) -> float:
    dt = np.diff(t)
    ts = float(np.median(dt))
    if ts <= 0 or np.max(np.abs(dt - ts)) > 1e-6 * ts + 1e-12:
        raise ValueError("t: samples must be uniformly spaced")
    return ts


def _initial_guess(t: np.ndarray, u: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """wn, zeta, gain from overshoot and oscillation period of a step response."""
    du = u[-1] - u[0]
    k_step = int(np.argmax(np.abs(u - u[0]) > 0.5 * abs(du)))
    n_tail = max(1, y.size // 10)
    y0 = float(np.mean(y[: max(1, k_step)]))
    yf = float(np.mean(y[-n_tail:]))
    gain = (yf - y0) / du
    e = (y[k_step:] - yf) / (yf - y0)  # normalised, -1 at the step
    tt = t[k_step:] - t[k_step]
    k_peak = int(np.argmax(e))
    peak = float(e[k_peak])
    if peak > 0.005:
        lnm = np.log(peak)
        zeta = float(-lnm / np.sqrt(np.pi**2 + lnm**2))
        # the first (largest) peak of a second-order step response is at Td / 2
        wn = np.pi / (max(tt[k_peak], tt[1]) * np.sqrt(1 - zeta**2))
    else:
        zeta = 0.8
        k63 = int(np.argmax(e > -0.37))
        wn = 2.0 / max(tt[k63], tt[1])
    return float(wn), float(zeta), float(gain)


def identify_second_order(
    t: Sequence[float] | np.ndarray,
    u: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
) -> tuple[SecondOrderModel, float]:
    """Fit G(s) = K wn^2/(s^2 + 2 zeta wn s + wn^2) to a step response; returns (model, fit %).

    ``t`` uniform sample times (s), ``u`` the input (a step, any unit), ``y`` the output.
    Initial guess from the overshoot M (zeta = -ln M / sqrt(pi^2 + ln^2 M)) and the time of
    the first peak (Td/2), both noise-robust; then ``scipy.optimize.least_squares`` on the
    delay-free ZOH-exact simulation of the model driven by ``u`` (starting at rest at
    u[0] with an output offset fitted too).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.size < 10:
        raise ValueError("t: need a 1-D record of at least 10 samples")
    if u.shape != t.shape or y.shape != t.shape:
        raise ValueError("y: t, u and y must have the same length")
    ts = _uniform_period(t)
    if u[-1] == u[0]:
        raise ValueError("u: no step in the input")
    wn0, zeta0, gain0 = _initial_guess(t, u, y)
    u_rel = u - u[0]
    y_off0 = float(y[0])

    def simulate(p: np.ndarray) -> np.ndarray:
        wn, zeta, gain, off = np.exp(p[0]), p[1], p[2], p[3]
        blk = SecondOrderModel(wn, max(zeta, 0.0), gain).to_discrete(ts)
        return off + blk.process(u_rel)

    def residual(p: np.ndarray) -> np.ndarray:
        return simulate(p) - y

    p0 = np.array([np.log(wn0), zeta0, gain0, y_off0])
    lower = [np.log(wn0) - 2.0, 0.0, -np.inf, -np.inf]
    upper = [min(np.log(wn0) + 2.0, np.log(np.pi / ts * 0.999)), 5.0, np.inf, np.inf]
    p0[0] = min(p0[0], upper[0] - 1e-9)
    sol = optimize.least_squares(residual, p0, bounds=(lower, upper), x_scale="jac")
    model = SecondOrderModel(float(np.exp(sol.x[0])), float(sol.x[1]), float(sol.x[2]))
    return model, fit_percent(y, simulate(sol.x))
