"""Linear creep as a bank of first-order (Kelvin-Voigt) elements, streaming.

    y = (a + Gcr) u,   Gcr(s) = sum_i w_i / (tau_i s + 1)

a is the instantaneous (static) part, each element is discretised exactly for an input
held over the sample period (ZOH): x_i(k+1) = p_i x_i(k) + (1 - p_i) u(k),
p_i = exp(-Ts / tau_i), and y(k) = a u(k) + sum_i w_i x_i(k), so the sampled step response
is a + sum_i w_i (1 - exp(-k Ts / tau_i)) exactly and Gcr is strictly proper (docs/models.md
s.3: "the same structure as a linear creep model"; cantilever paper s.IV).

The same bank with log-uniform tau_i and weights fitted by nonnegative least squares
(:func:`fit_bank_weights`, the one NNLS fit of a bank's step response) approximates the
logarithmic creep law: behind a t0 delay, the streaming log kernel of the bimorph paper
(``creep.log_kernel``); as a bounded, physical creep element, the simulated plant's
creep (:meth:`KelvinVoigtCreep.log_law`, :func:`log_creep_kelvin_voigt_fit`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.block_lti import LFILTER_ABOVE, ChunkedStateSpace
from piezo_openloop.core.metrics import fit_percent
from piezo_openloop.core.nnls import nnls

ArrayLike = Sequence[float] | np.ndarray


def fit_bank_weights(
    t: ArrayLike,
    target: ArrayLike,
    time_constants: ArrayLike,
    constant: bool = False,
    maxiter: int | None = None,
) -> tuple[float, np.ndarray]:
    """Nonnegative least squares fit of a bank's unit-step response to ``target``.

    Finds ``c0 >= 0`` (only with ``constant``, else 0) and ``w_i >= 0`` with
    ``c0 + sum_i w_i (1 - exp(-t/tau_i)) ~= target`` at the times ``t`` (s), ``tau_i`` =
    ``time_constants`` (s); ``maxiter`` as in ``scipy.optimize.nnls``
    (:func:`piezo_openloop.core.nnls.nnls`, numpy only).  Returns ``(c0, w)``.
    """
    t = np.asarray(t, dtype=float).ravel()
    tau = np.asarray(time_constants, dtype=float).ravel()
    basis = -np.expm1(-t[:, None] / tau)
    if constant:
        basis = np.column_stack([np.ones_like(t), basis])
    coef, _ = nnls(basis, np.asarray(target, dtype=float), maxiter=maxiter)
    return (float(coef[0]), coef[1:]) if constant else (0.0, coef)


def log_creep_kelvin_voigt_fit(
    lambda_per_decade: float,
    t0_s: float = 0.05,
    tau_min_s: float = 0.05,
    tau_max_s: float = 5000.0,
    n_elements: int = 12,
    fit_t_max_s: float = 2000.0,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Fit ``a + sum c_i (1 - exp(-t/tau_i))`` to ``1 + lam log10(t / t0)`` on [t0, t_fit].

    The bounded creep element of the simulated plant (docs/models.md s.3, bimorph paper eq.
    (12): ``d(t) = d0 (1 + lam log10(t / t0))``): ``n_elements`` time constants ``tau_i``
    log-spread from ``tau_min_s`` to ``tau_max_s`` (s), ``a, c_i >= 0`` by
    :func:`fit_bank_weights` on 600 log-spaced times.  Beyond ``tau_max_s`` creep stops
    (unlike the log law).  Returns ``(a, taus_s, c)``: the instantaneous fraction (-),
    the time constants (s) and the element weights (-).
    """
    if not lambda_per_decade >= 0:
        raise ValueError(f"creep.lambda_per_decade must be >= 0, got {lambda_per_decade!r}")
    if not (t0_s > 0 and tau_min_s > 0 and tau_max_s > tau_min_s and fit_t_max_s > t0_s):
        raise ValueError("creep: need t0_s > 0, 0 < tau_min_s < tau_max_s and fit_t_max_s > t0_s")
    if n_elements < 1:
        raise ValueError(f"creep.n_elements must be >= 1, got {n_elements!r}")
    taus = np.geomspace(tau_min_s, tau_max_s, n_elements)
    t = np.geomspace(t0_s, fit_t_max_s, 600)
    target = 1.0 + lambda_per_decade * np.log10(t / t0_s)
    a, c = fit_bank_weights(t, target, taus, constant=True)
    return a, taus, c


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
        self._chunked: ChunkedStateSpace | None = None  # built on the first short process()

    @classmethod
    def log_law(
        cls,
        lambda_per_decade: float,
        sample_period: float,
        t0_s: float = 0.05,
        tau_min_s: float = 0.05,
        tau_max_s: float = 5000.0,
        n_elements: int = 12,
        fit_t_max_s: float = 2000.0,
    ) -> KelvinVoigtCreep:
        """The simulated plant's creep element: drive ``D`` in, creep excess out.

        With ``K(t) = a + sum c_i (1 - exp(-t/tau_i)) ~= 1 + lam log10(t / t0)`` from
        :func:`log_creep_kelvin_voigt_fit`, the output is the excess ``(K - 1)`` applied
        to the drive increments, ``e = (a - 1) D + sum_i c_i x_i`` with ``tau_i x_i' = D -
        x_i``, so ``D + e`` is the crept displacement and ``e(t0) ~= 0`` after a step (the
        hysteresis output is the displacement t0 after a step, as in the paper's fit).
        The elements are read after the sample's update, ``x_i[k] = p_i x_i[k-1] + (1 -
        p_i) D[k]``: in this block's form a feedthrough ``a - 1 + sum c_i (1 - p_i)`` and
        weights ``c_i p_i`` (the same output in exact arithmetic).
        """
        a, taus, c = log_creep_kelvin_voigt_fit(
            lambda_per_decade, t0_s, tau_min_s, tau_max_s, n_elements, fit_t_max_s
        )
        p = np.exp(-float(sample_period) / taus)
        through = a - 1.0 + float(np.sum(c * -np.expm1(-float(sample_period) / taus)))
        return cls(through, c * p, taus, sample_period)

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
        if x_in.size <= LFILTER_ABOVE:  # blocks: a few matrix products (core/block_lti.py)
            if self._chunked is None:
                a = np.diag(self.poles)
                self._chunked = ChunkedStateSpace(
                    a, self.input_gains, self.weights, self.static_gain
                )
            y, x_end = self._chunked.run(self._x, x_in)
            self._x[:] = x_end
            return y
        from scipy import signal  # here, not at the top: see core/__init__.py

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
    min_time_constant: float | None = None,
) -> tuple[KelvinVoigtCreep, float]:
    """Fit y = (a + Gcr) u with Gcr = sum_{i<=n} w_i/(tau_i s + 1); returns (model, fit %).

    ``t`` uniform sample times (s), ``u`` input (e.g. y_r' in m), ``y`` output (m); the
    record starts at rest (u[0] held before it).  Separable least squares: for given tau
    the model is linear in (a, w, offset), solved exactly; the log tau_i are optimised by
    ``scipy.optimize.least_squares`` from a log-uniform start between 3 samples and a
    third of the record.  ``fit_from`` (s) restricts the cost to t >= fit_from (the drift
    part of a step response, skipping the fast transient; cantilever paper s.IV).  The
    model is returned at ``sample_period`` (default: the record's).  fit % over the
    fitted samples.  ``min_time_constant`` (s, default one sample): the shortest tau_i
    allowed; an element much faster than the first fitted sample after the step is
    settled there and indistinguishable from the direct term a (so a and its weight
    are not determined).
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
    tau_lo = ts if min_time_constant is None else max(ts, float(min_time_constant))
    lo, hi = np.log(tau_lo), np.log(10 * span)
    p0 = np.linspace(np.log(3 * tau_lo), np.log(span / 3), n_elements + 2)[1:-1]
    from scipy import optimize  # here, not at the top: see core/__init__.py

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
