"""Linear creep as a bank of first-order (Kelvin-Voigt) elements, streaming.

    y = (a + Gcr) u,   Gcr(s) = sum_i w_i / (tau_i s + 1)

a is the instantaneous (static) part, each element is discretised exactly for an input
held over the sample period (ZOH): x_i(k+1) = p_i x_i(k) + (1 - p_i) u(k),
p_i = exp(-Ts / tau_i), and y(k) = a u(k) + sum_i w_i x_i(k), so the sampled step response
is a + sum_i w_i (1 - exp(-k Ts / tau_i)) exactly and Gcr is strictly proper (MODELS.md
s.3: "the same structure as a linear creep model"; cantilever paper s.IV).

The same bank with log-uniform tau_i and fitted weights, behind a t0 delay, approximates
the logarithmic kernel of the bimorph paper (``creep.log_kernel``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import optimize, signal

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.metrics import fit_percent

ArrayLike = Sequence[float] | np.ndarray


class KelvinVoigtCreep(StreamingBlock):
    """y(k) = static_gain u(k) + sum_i w_i x_i(k), exact ZOH first-order elements.

    ``static_gain`` a (output unit per input unit, e.g. m/m), ``weights`` w_i (same unit),
    ``time_constants`` tau_i (s), ``sample_period`` Ts (s).  ``feedthrough`` = a and
    :meth:`free_response` = sum_i w_i x_i(k) let a compensator close a loop through it.
    """

    def __init__(
        self,
        static_gain: float,
        weights: ArrayLike,
        time_constants: ArrayLike,
        sample_period: float,
    ) -> None:
        w = np.atleast_1d(np.asarray(weights, dtype=float)).ravel()
        tau = np.atleast_1d(np.asarray(time_constants, dtype=float)).ravel()
        if w.size != tau.size:
            raise ValueError("time_constants: need one time constant per weight")
        if not np.all(np.isfinite(w)):
            raise ValueError("weights: must be finite")
        if not (np.all(np.isfinite(tau)) and np.all(tau > 0)):
            raise ValueError("time_constants: must be positive (s)")
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"sample_period: must be positive (s), got {sample_period}")
        if not np.isfinite(static_gain):
            raise ValueError(f"static_gain: must be finite, got {static_gain}")
        self.static_gain = float(static_gain)
        self.feedthrough = self.static_gain
        self.weights = w
        self.time_constants = tau
        self.sample_period = float(sample_period)
        self.poles = np.exp(-self.sample_period / tau)
        self.input_gains = -np.expm1(-self.sample_period / tau)  # 1 - p, accurate
        self._x = np.zeros(w.size)
        self._tmp = np.zeros(w.size)

    def dc_gain(self) -> float:
        """a + sum w_i: the final value of the unit-step response."""
        return self.static_gain + float(np.sum(self.weights))

    def step_response(self, t: ArrayLike) -> np.ndarray:
        """Continuous unit-step response a + sum w_i (1 - exp(-t/tau_i)), t in s (0 for t<0)."""
        t = np.asarray(t, dtype=float)
        tp = np.clip(t, 0, None)[..., None]
        y = self.static_gain + np.sum(self.weights * -np.expm1(-tp / self.time_constants), -1)
        return np.where(t >= 0, y, 0.0)

    def creep_part(self) -> KelvinVoigtCreep:
        """Gcr alone (static_gain 0): the strictly proper drift model."""
        return KelvinVoigtCreep(0.0, self.weights, self.time_constants, self.sample_period)

    @property
    def state(self) -> np.ndarray:
        """Element states x_i (input units)."""
        return self._x.copy()

    def set_steady_state(self, u: float) -> None:
        """Equilibrium for an input held at ``u`` forever (all x_i = u)."""
        self._x[:] = float(u)

    def reset(self) -> None:
        self._x[:] = 0.0

    def free_response(self) -> float:
        """Output at the current sample for u = 0: sum_i w_i x_i (no state change)."""
        return float(self.weights @ self._x)

    def advance(self, u: float) -> None:
        """Update the state with input ``u`` without computing the output."""
        x = self._x
        np.multiply(x, self.poles, out=x)
        np.multiply(self.input_gains, float(u), out=self._tmp)
        np.add(x, self._tmp, out=x)

    def step(self, u: float) -> float:
        u = float(u)
        y = self.static_gain * u + float(self.weights @ self._x)
        self.advance(u)
        return y

    def process(self, u: ArrayLike) -> np.ndarray:
        x_in = np.asarray(u, dtype=float)
        if x_in.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {x_in.shape}")
        if x_in.size == 0:
            return x_in.copy()
        states = np.empty((self.weights.size, x_in.size))
        for i, (p, c) in enumerate(zip(self.poles, self.input_gains, strict=True)):
            # x_i(k) sequence: lfilter realises z = c u + p x, the same products as advance()
            states[i], zf = signal.lfilter([0.0, c], [1.0, -p], x_in, zi=[self._x[i]])
            self._x[i] = zf[0]
        return self.static_gain * x_in + self.weights @ states

    def to_params(self) -> dict[str, Any]:
        return {
            "type": "kelvin_voigt",
            "static_gain": self.static_gain,
            "weights": [float(v) for v in self.weights],
            "time_constants": [float(v) for v in self.time_constants],
            "sample_period": self.sample_period,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> KelvinVoigtCreep:
        try:
            return cls(
                float(params["static_gain"]),
                params["weights"],
                params["time_constants"],
                float(params["sample_period"]),
            )
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from Kelvin-Voigt creep parameters") from None


def identify_linear_creep(
    t: ArrayLike,
    u: ArrayLike,
    y: ArrayLike,
    n_elements: int = 3,
    sample_period: float | None = None,
    fit_from: float | None = None,
    fit_offset: bool = True,
) -> tuple[KelvinVoigtCreep, float]:
    """Fit y = (a + Gcr) u with Gcr = sum_{i<=n} w_i/(tau_i s + 1); returns (model, fit %).

    ``t`` uniform sample times (s), ``u`` input (e.g. y_r' in m), ``y`` output (m); the
    record starts at rest (u[0] held before it).  Separable least squares: for given tau
    the model is linear in (a, w, offset), solved exactly; the log tau_i are optimised by
    ``scipy.optimize.least_squares`` from a log-uniform start between 3 samples and a
    third of the record.  ``fit_from`` (s) restricts the cost to t >= fit_from (the drift
    part of a step response, skipping the fast transient; cantilever paper s.IV).  The
    model is returned at ``sample_period`` (default: the record's).  fit % over the
    fitted samples.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.size < 10 or u.shape != t.shape or y.shape != t.shape:
        raise ValueError("y: t, u, y must be 1-D arrays of equal length >= 10")
    if not (isinstance(n_elements, (int, np.integer)) and n_elements >= 1):
        raise ValueError(f"n_elements: must be an integer >= 1, got {n_elements}")
    dt = np.diff(t)
    ts = float(np.median(dt))
    if ts <= 0 or np.max(np.abs(dt - ts)) > 1e-6 * ts + 1e-12:
        raise ValueError("t: samples must be uniformly spaced")
    sel = np.ones(t.size, bool) if fit_from is None else t >= fit_from
    if np.count_nonzero(sel) < n_elements + 3:
        raise ValueError(f"fit_from: too few samples after fit_from = {fit_from}")

    def regressors(log_tau: np.ndarray) -> np.ndarray:
        cols = [u]
        if fit_offset:
            cols.append(np.ones_like(u))
        for lt in log_tau:
            blk = KelvinVoigtCreep(0.0, [1.0], [np.exp(lt)], ts)
            blk.set_steady_state(u[0])
            cols.append(blk.process(u))
        return np.column_stack(cols)[sel]

    def solve(log_tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = regressors(log_tau)
        coef, *_ = np.linalg.lstsq(x, y[sel], rcond=None)
        return coef, x @ coef

    y_scale = float(np.std(y[sel])) or 1.0  # least_squares tolerances are absolute

    def residual(log_tau: np.ndarray) -> np.ndarray:
        return (solve(log_tau)[1] - y[sel]) / y_scale

    span = t[-1] - t[0]
    lo, hi = np.log(ts), np.log(10 * span)
    p0 = np.linspace(np.log(3 * ts), np.log(span / 3), n_elements + 2)[1:-1]
    sol = optimize.least_squares(residual, p0, bounds=(lo, hi))
    order = np.argsort(sol.x)
    log_tau = sol.x[order]
    coef, y_hat = solve(log_tau)
    n_fixed = 2 if fit_offset else 1
    model = KelvinVoigtCreep(
        float(coef[0]),
        coef[n_fixed:],
        np.exp(log_tau),
        ts if sample_period is None else float(sample_period),
    )
    return model, fit_percent(y[sel], y_hat)
