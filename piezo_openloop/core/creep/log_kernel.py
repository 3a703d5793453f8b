"""Streaming logarithmic creep kernel (docs/models.md s.3, bimorph paper eq. (12)).

The operator L maps an input v to

    L[v](t) = sum_j dv_j log10(max(t - t_j, t0) / t0)

(dv_j the changes of v at t_j): every change contributes nothing for the first t0 and
then log10(age / t0).  Streaming form, no history growth:

    L[v](k) = c v(k - n0) + Gbank[v(k - n0)](k),   n0 = ceil(t0 / Ts),  t_d = n0 Ts,

a pure delay of t_d, a constant c = log10(t_d / t0) (0 when t0 is a multiple of Ts) and a
bank of first-order (Kelvin-Voigt) elements with time constants log-uniform over
[t_min, t_max] whose unit-step response sum w_i (1 - exp(-s/tau_i)) is fitted by
nonnegative least squares to log10(1 + s / t_d), s = age - t_d >= 0.  This shifted log is
smooth with a completely monotone slope, so a positive sum of exponentials fits it well:
the default bank (16 elements over 0.05..5000 s) stays within 0.1 % of the creep over
0.05..2000 s (:func:`kernel_approximation_error`).  For ages in [0, t_d) the output is
exactly the t0 value (0), as docs/models.md asks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.creep.kelvin_voigt import KelvinVoigtCreep, fit_bank_weights
from piezo_openloop.core.creep.log_model import log_decades

ArrayLike = Sequence[float] | np.ndarray

KERNEL_OPTIONS = ("t_min", "t_max", "per_decade", "t_fit_end")


def log_uniform_time_constants(
    t_min: float = 0.05, t_max: float = 5000.0, per_decade: float = 3.0
) -> np.ndarray:
    """Time constants (s) log-uniform from t_min to t_max, ``per_decade`` per decade."""
    if not (0 < t_min < t_max and np.isfinite(t_max)):
        raise ValueError(f"t_max: need 0 < t_min < t_max, got t_min={t_min}, t_max={t_max}")
    if not per_decade > 0:
        raise ValueError(f"per_decade: must be positive, got {per_decade}")
    n = int(np.ceil(np.log10(t_max / t_min) * per_decade - 1e-9)) + 1
    return np.logspace(np.log10(t_min), np.log10(t_max), n)


def fit_shifted_log_weights(
    time_constants: ArrayLike, t_delay: float, t_fit_end: float = 2000.0, n_points: int = 3000
) -> np.ndarray:
    """Weights w >= 0 with sum w_i (1 - exp(-s/tau_i)) ~= log10(1 + s/t_delay).

    Nonnegative least squares (:func:`~.kelvin_voigt.fit_bank_weights`) on s = 0 and
    ``n_points`` log-uniform values of s from t_delay/100 to t_fit_end - t_delay (s).
    """
    tau = np.asarray(time_constants, dtype=float).ravel()
    if not t_fit_end > t_delay > 0:
        raise ValueError(f"t_fit_end: need t_fit_end > t_delay > 0, got {t_fit_end}, {t_delay}")
    s = np.r_[0.0, np.logspace(np.log10(t_delay / 100), np.log10(t_fit_end - t_delay), n_points)]
    _, w = fit_bank_weights(s, np.log10(1 + s / t_delay), tau, maxiter=50 * tau.size)
    return w


def _delay_samples(t0: float, sample_period: float) -> int:
    return max(1, int(np.ceil(t0 / sample_period - 1e-9)))


def kernel_approximation_error(
    t0: float = 0.05,
    t_span: tuple[float, float] = (0.05, 2000.0),
    t_min: float = 0.05,
    t_max: float = 5000.0,
    per_decade: float = 3.0,
    t_fit_end: float = 2000.0,
    sample_period: float | None = None,
) -> float:
    """Max error of the streaming log kernel relative to the creep over ``t_span`` (s).

    Returns max over ages t in t_span of |L_hat(t) - log10(t/t0)| / log10(t_span[1]/t0):
    the worst absolute error divided by the creep accumulated over the span.  It does not
    depend on d0 or lam (creep = d0 lam L), so it holds for every LogCreepKernel and
    LogCreepCompensator built with the same options.  ``sample_period`` None evaluates
    the continuous-time kernel with t_d = t0; otherwise the delay is ceil(t0/Ts) Ts.
    """
    if not t0 <= t_span[0] < t_span[1]:
        raise ValueError(f"t_span: need t0 <= start < end, got {t_span}")
    t_d = t0 if sample_period is None else _delay_samples(t0, sample_period) * sample_period
    tau = log_uniform_time_constants(t_min, t_max, per_decade)
    w = fit_shifted_log_weights(tau, t_d, max(t_fit_end, 2 * t_d))
    ages = np.logspace(np.log10(t_span[0]), np.log10(t_span[1]), 20000)
    ages = ages[ages >= t_d]
    s = ages - t_d
    approx = np.log10(t_d / t0) + np.sum(w * -np.expm1(-s[:, None] / tau), axis=1)
    err = np.max(np.abs(approx - log_decades(ages, t0)))
    return float(err / np.log10(t_span[1] / t0))


class LogDecadesKernel(StreamingBlock):
    """The streaming operator ``scale`` * L (module docstring).

    Output in input units x ``scale`` per decade.  ``sample_period`` Ts and ``t0`` in s;
    kernel options as in
    :func:`log_uniform_time_constants` and :func:`fit_shifted_log_weights`.
    ``feedthrough`` is 0 and :meth:`free_response` the output at the current sample, so
    loops can be closed through it.
    """

    def __init__(
        self,
        sample_period: float,
        t0: float = 0.05,
        t_min: float = 0.05,
        t_max: float = 5000.0,
        per_decade: float = 3.0,
        t_fit_end: float = 2000.0,
        scale: float = 1.0,
    ) -> None:
        if not np.isfinite(scale):
            raise ValueError(f"scale: must be finite, got {scale}")
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"sample_period: must be positive (s), got {sample_period}")
        if not (np.isfinite(t0) and t0 > 0):
            raise ValueError(f"t0: must be positive (s), got {t0}")
        self.sample_period = float(sample_period)
        self.t0 = float(t0)
        self.options = {
            "t_min": float(t_min),
            "t_max": float(t_max),
            "per_decade": float(per_decade),
            "t_fit_end": float(t_fit_end),
        }
        self.delay_samples = _delay_samples(t0, sample_period)
        t_d = self.delay_samples * self.sample_period
        self.scale = float(scale)
        self.offset = self.scale * float(np.log10(t_d / t0))
        tau = log_uniform_time_constants(t_min, t_max, per_decade)
        w = fit_shifted_log_weights(tau, t_d, max(t_fit_end, 2 * t_d))
        self.bank = KelvinVoigtCreep(0.0, self.scale * w, tau, sample_period)
        self.feedthrough = 0.0
        self._buf = [0.0] * self.delay_samples
        self._pos = 0

    def reset(self) -> None:
        self._buf = [0.0] * self.delay_samples
        self._pos = 0
        self.bank.reset()

    def free_response(self) -> float:
        return self.offset * self._buf[self._pos] + self.bank.free_response()

    def step(self, u: float) -> float:
        pos = self._pos
        vd = self._buf[pos]  # v(k - n0)
        self._buf[pos] = float(u)
        self._pos = pos + 1 if pos + 1 < self.delay_samples else 0
        return self.offset * vd + self.bank.step(vd)

    def process(self, u: ArrayLike) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {x.shape}")
        n0 = self.delay_samples
        hist = [self._buf[(self._pos + i) % n0] for i in range(n0)]
        xe = np.concatenate([np.asarray(hist), x])
        vd = xe[: x.size]
        self._buf = [float(v) for v in xe[x.size :]]
        self._pos = 0
        return self.offset * vd + self.bank.process(vd)

    def to_params(self) -> dict[str, Any]:
        return {
            "type": "log_decades",
            "scale": self.scale,
            "t0": self.t0,
            "sample_period": self.sample_period,
            **self.options,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> LogDecadesKernel:
        try:
            opts = {k: float(params[k]) for k in KERNEL_OPTIONS if k in params}
            return cls(
                float(params["sample_period"]),
                float(params.get("t0", 0.05)),
                scale=float(params.get("scale", 1.0)),
                **opts,
            )
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from log kernel parameters") from None


class LogCreepKernel(StreamingBlock):
    """Streaming log creep y = gain (u + lam L[u]) (bimorph paper eq. (12), superposed).

    A step du at t_j gives gain du (1 + lam log10(max(t - t_j, t0)/t0)): ``gain`` is the
    output per unit input t0 after a step (m/V, or m/m after a hysteresis inverse),
    ``lam`` the creep coefficient per decade, ``t0`` and ``sample_period`` in s.
    ``static_gain`` = ``feedthrough`` = gain and :meth:`creep_part` make it usable as the
    plant model of ``LinearCreepCompensator.from_model`` as well (the exact inverse of the
    log plant, to the kernel accuracy).
    """

    def __init__(
        self,
        gain: float,
        lam: float,
        sample_period: float,
        t0: float = 0.05,
        **kernel_options: float,
    ) -> None:
        if not np.isfinite(gain):
            raise ValueError(f"gain: must be finite, got {gain}")
        if not np.isfinite(lam):
            raise ValueError(f"lam: must be finite, got {lam}")
        unknown = set(kernel_options) - set(KERNEL_OPTIONS)
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: unknown kernel option")
        self.gain = float(gain)
        self.lam = float(lam)
        self.kernel = LogDecadesKernel(sample_period, t0, **kernel_options)
        self.sample_period = self.kernel.sample_period
        self.t0 = self.kernel.t0
        self.feedthrough = self.gain
        self.static_gain = self.gain
        self._creep_gain = self.gain * self.lam

    def creep_part(self) -> LogDecadesKernel:
        """Gcr = gain lam L alone (strictly proper), e.g. for LinearCreepCompensator."""
        k = self.kernel
        return LogDecadesKernel(self.sample_period, self.t0, scale=self._creep_gain, **k.options)

    def reset(self) -> None:
        self.kernel.reset()

    def free_response(self) -> float:
        return self._creep_gain * self.kernel.free_response()

    def step(self, u: float) -> float:
        u = float(u)
        return self.gain * u + self._creep_gain * self.kernel.step(u)

    def process(self, u: ArrayLike) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        return self.gain * x + self._creep_gain * self.kernel.process(x)

    def to_params(self) -> dict[str, Any]:
        return {
            "type": "log_kernel",
            "gain": self.gain,
            "lam": self.lam,
            "t0": self.t0,
            "sample_period": self.sample_period,
            **self.kernel.options,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> LogCreepKernel:
        try:
            opts = {k: float(params[k]) for k in KERNEL_OPTIONS if k in params}
            return cls(
                float(params["gain"]),
                float(params["lam"]),
                float(params["sample_period"]),
                float(params.get("t0", 0.05)),
                **opts,
            )
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from log creep kernel parameters") from None
