"""Creep compensators that need no inversion (docs/models.md s.3), streaming blocks m -> m.

They sit between the input shaper and the hysteresis inverse: input the (shaped)
reference y_r in m, output the modified reference y_r' in m for the hysteresis inverse.

- :class:`LinearCreepCompensator`: cantilever paper s.IV, y_r' = (y_r - Gcr[y_r']) / a.
- :class:`LogCreepCompensator`: bimorph paper eqs. (13)-(17), u = u0(d)(1 - lam_u(d) L).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.block_lti import ChunkedStateSpace
from piezo_openloop.core.creep.kelvin_voigt import KelvinVoigtCreep
from piezo_openloop.core.creep.log_kernel import KERNEL_OPTIONS, LogCreepKernel, LogDecadesKernel
from piezo_openloop.core.creep.log_model import fit_log_form
from piezo_openloop.core.linear import DiscreteTransferFunction

ArrayLike = Sequence[float] | np.ndarray


def creep_model_from_params(params: Mapping[str, Any]) -> StreamingBlock:
    """Creep model block from params.

    ``type``: "kelvin_voigt", "transfer_function", "log_kernel" or "log_decades".
    """
    kind = params.get("type")
    if kind == "kelvin_voigt":
        return KelvinVoigtCreep.from_params(params)
    if kind == "transfer_function":
        return DiscreteTransferFunction.from_params(dict(params))
    if kind == "log_kernel":
        return LogCreepKernel.from_params(params)
    if kind == "log_decades":
        return LogDecadesKernel.from_params(params)
    raise ValueError(f"type: unknown creep model type '{kind}'")


class LinearCreepCompensator(StreamingBlock):
    """Cantilever form y_r'(k) = (y_r(k) - Gcr[y_r'](k)) / a (cantilever paper s.IV-A, eq. (7)).

    For the plant y = (a + Gcr) y_r' (hysteresis-compensated actuator) the compensated
    output equals y_r exactly in the model, with no inverse of Gcr.  ``a`` is the static
    (instantaneous) gain in m/m and ``gcr`` the drift model, a streaming LTI block with
    ``feedthrough`` (its direct term D) and ``free_response()`` (its output for a zero
    input now): KelvinVoigtCreep.creep_part(), a DiscreteTransferFunction, or
    LogCreepKernel.creep_part() (a scaled LogDecadesKernel).  The loop is solved per sample,
    y_r' = (y_r - free) / (a + D), which is the formula above for a strictly proper Gcr
    (D = 0) and stays causal for any proper one with a + D != 0.
    """

    def __init__(self, a: float, gcr: StreamingBlock) -> None:
        if not (np.isfinite(a) and a != 0):
            raise ValueError(f"a: static gain must be finite and nonzero, got {a}")
        if not (hasattr(gcr, "free_response") and hasattr(gcr, "feedthrough")):
            raise ValueError("gcr: needs an LTI block with free_response() and feedthrough")
        self.a = float(a)
        self.gcr = gcr
        den = self.a + float(gcr.feedthrough)  # type: ignore[attr-defined]
        if den == 0:
            raise ValueError("gcr: a + feedthrough of Gcr is zero, the loop has no solution")
        self._inv = 1.0 / den
        self._free = gcr.free_response  # type: ignore[attr-defined]
        self._advance = getattr(gcr, "advance", gcr.step)
        self._chunked: ChunkedStateSpace | None = None  # built on the first process()

    @classmethod
    def from_model(cls, model: KelvinVoigtCreep | LogCreepKernel) -> LinearCreepCompensator:
        """Compensator for a model y = (a + Gcr) u with ``static_gain`` and ``creep_part()``
        (KelvinVoigtCreep from identify_linear_creep, or a LogCreepKernel)."""
        return cls(model.static_gain, model.creep_part())

    def reset(self) -> None:
        self.gcr.reset()

    def step(self, u: float) -> float:
        v = (float(u) - self._free()) * self._inv
        self._advance(v)
        return v

    def process(self, u: ArrayLike) -> np.ndarray:
        """Batch of samples from the current state.  With a Kelvin-Voigt Gcr the loop is
        the linear recursion x' = (P - c w^T / (a + D)) x + c u / (a + D),
        v = (u - w^T x) / (a + D) (P = diag(p_i), c_i = 1 - p_i, w the weights) run over
        blocks by :class:`~piezo_openloop.core.block_lti.ChunkedStateSpace` (equal to
        ``step`` to rounding); other Gcr blocks run ``step`` per sample."""
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {x.shape}")
        gcr = self.gcr
        if not isinstance(gcr, KelvinVoigtCreep):
            return super().process(x)
        if x.size == 0:
            return x.copy()
        if self._chunked is None:
            c, w, inv = gcr.input_gains, gcr.weights, self._inv
            a = np.diag(gcr.poles) - inv * np.outer(c, w)
            self._chunked = ChunkedStateSpace(a, inv * c, -inv * w, inv)
        v, x_end = self._chunked.run(gcr._x, x)
        gcr._x[:] = x_end
        return v

    def to_params(self) -> dict[str, Any]:
        return {"type": "linear", "static_gain": self.a, "gcr": self.gcr.to_params()}  # type: ignore[attr-defined]

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> LinearCreepCompensator:
        try:
            return cls(float(params["static_gain"]), creep_model_from_params(params["gcr"]))
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from linear creep compensator") from None


class LogCreepCompensator(StreamingBlock):
    """Bimorph form u(t) = u0(d) (1 - lam_u(d) log10(t/t0)) (bimorph paper eq. (17)).

    ``u0_coeffs`` and ``lam_u_coeffs`` are polynomials in the target d (m), highest power
    first (``numpy.polyval``): u0(d) in m (the hysteresis-inverse input that gives d at t0)
    and lam_u(d) per decade.  For a reference that is not a single step the log decay
    is superposed over reference increments, with g(d) = u0(d) lam_u(d):

        y_r'(k) = u0(y_r(k)) - L[g(y_r) - g(0)](k)

    where L is the streaming log operator (``LogDecadesKernel``): each change dg of g at t_j
    adds -dg log10(max(t - t_j, t0)/t0), i.e. nothing during the first t0 after an
    increment (the t0 value), then the log decay.  The static part u0 follows the
    reference at once.  A single step 0 -> d from rest gives exactly
    u0(d) - (g(d) - g(0)) log10(t/t0), the hold law when g(0) = 0; y_r held at 0 gives
    u0(0).  The block starts at rest (reference 0 before the first sample).
    """

    def __init__(
        self,
        u0_coeffs: ArrayLike,
        lam_u_coeffs: ArrayLike,
        sample_period: float,
        t0: float = 0.05,
        **kernel_options: float,
    ) -> None:
        self.u0_coeffs = np.atleast_1d(np.asarray(u0_coeffs, dtype=float)).ravel()
        self.lam_u_coeffs = np.atleast_1d(np.asarray(lam_u_coeffs, dtype=float)).ravel()
        for name, c in (("u0_coeffs", self.u0_coeffs), ("lam_u_coeffs", self.lam_u_coeffs)):
            if c.size == 0 or not np.all(np.isfinite(c)):
                raise ValueError(f"{name}: polynomial coefficients must be finite, non-empty")
        unknown = set(kernel_options) - set(KERNEL_OPTIONS)
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: unknown kernel option")
        self.kernel = LogDecadesKernel(sample_period, t0, **kernel_options)
        self.sample_period = self.kernel.sample_period
        self.t0 = self.kernel.t0
        self._u0 = [float(v) for v in self.u0_coeffs]
        self._lam = [float(v) for v in self.lam_u_coeffs]
        self._g0 = self.decay_coefficient(0.0)

    def u0(self, d: float) -> float:
        """u0(d) in m."""
        acc = 0.0
        for c in self._u0:
            acc = acc * d + c
        return acc

    def lam_u(self, d: float) -> float:
        """lam_u(d) per decade."""
        acc = 0.0
        for c in self._lam:
            acc = acc * d + c
        return acc

    def decay_coefficient(self, d: float) -> float:
        """g(d) = u0(d) lam_u(d): the decay of y_r' per decade of hold time (m)."""
        return self.u0(d) * self.lam_u(d)

    def reset(self) -> None:
        self.kernel.reset()

    def step(self, u: float) -> float:
        d = float(u)
        return self.u0(d) - self.kernel.step(self.decay_coefficient(d) - self._g0)

    def process(self, u: ArrayLike) -> np.ndarray:
        d = np.asarray(u, dtype=float)
        if d.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {d.shape}")
        u0 = np.zeros_like(d)
        for c in self._u0:
            u0 = u0 * d + c
        lam = np.zeros_like(d)
        for c in self._lam:
            lam = lam * d + c
        return u0 - self.kernel.process(u0 * lam - self._g0)

    def to_params(self) -> dict[str, Any]:
        return {
            "type": "log",
            "u0_coeffs": [float(v) for v in self.u0_coeffs],
            "lam_u_coeffs": [float(v) for v in self.lam_u_coeffs],
            "t0": self.t0,
            "sample_period": self.sample_period,
            **self.kernel.options,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> LogCreepCompensator:
        try:
            opts = {k: float(params[k]) for k in KERNEL_OPTIONS if k in params}
            return cls(
                params["u0_coeffs"],
                params["lam_u_coeffs"],
                float(params["sample_period"]),
                float(params.get("t0", 0.05)),
                **opts,
            )
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from log creep compensator") from None


def _scaled_polyfit(x: np.ndarray, y: np.ndarray, degree: int) -> np.ndarray:
    """numpy.polyfit in a scaled variable (x in m is ~1e-5), coefficients back in x units."""
    scale = float(np.max(np.abs(x)))
    c = np.polyfit(x / scale, y, degree)
    powers = np.arange(degree, -1, -1)
    return c / scale**powers


def fit_log_creep_compensator(
    targets_m: ArrayLike,
    hold_records: Sequence[tuple[ArrayLike, ArrayLike]],
    sample_period: float | None = None,
    t0: float = 0.05,
    u0_degree: int = 2,
    lam_u_degree: int = 2,
    weighting: str = "log_time",
    **kernel_options: float,
) -> tuple[LogCreepCompensator, np.ndarray]:
    """Fit the bimorph creep controller from closed-loop hold experiments.

    ``targets_m``: the held displacements d (m); ``hold_records``: one (t, u) per target,
    t in s from the start of the hold, u the signal that held d (m, the hysteresis-inverse
    input in this chain; V in the paper).  Each record is fitted with
    u = u0 (1 - lam_u log10(t/t0)) over t >= t0, then u0(d) and lam_u(d) by polynomials of
    the given degrees.  ``weighting`` of the per-record fit as in ``fit_log_form``; the
    default "log_time" (every decade of hold alike) leaves ~10x less drift than uniform
    weighting on a log-creep plant, whose exact hold input is not quite of log form.
    Returns (compensator at ``sample_period``, per-target table with
    rows (d, u0, lam_u, fit %)).  ``sample_period`` (s) defaults to the median sample
    spacing of the first record.
    """
    d = np.asarray(targets_m, dtype=float).ravel()
    if d.size != len(hold_records):
        raise ValueError(f"hold_records: {len(hold_records)} records for {d.size} targets")
    for name, deg in (("u0_degree", u0_degree), ("lam_u_degree", lam_u_degree)):
        if not (isinstance(deg, (int, np.integer)) and 0 <= deg < d.size):
            raise ValueError(f"{name}: need 0 <= degree < number of targets ({d.size})")
    table = np.empty((d.size, 4))
    for i, (t, u) in enumerate(hold_records):
        c, k, fit = fit_log_form(t, u, 0.0, t0, weighting)
        table[i] = (d[i], c, -k, fit)
    if sample_period is None:
        sample_period = float(np.median(np.diff(np.asarray(hold_records[0][0], dtype=float))))
    u0c = _scaled_polyfit(d, table[:, 1], u0_degree)
    lamc = _scaled_polyfit(d, table[:, 2], lam_u_degree)
    return LogCreepCompensator(u0c, lamc, sample_period, t0, **kernel_options), table


def creep_compensator_from_params(params: Mapping[str, Any]) -> StreamingBlock:
    """LinearCreepCompensator (type "linear") or LogCreepCompensator (type "log")."""
    kind = params.get("type")
    if kind == "linear":
        return LinearCreepCompensator.from_params(params)
    if kind == "log":
        return LogCreepCompensator.from_params(params)
    raise ValueError(f"type: unknown creep compensator type '{kind}' (linear, log)")


def at_sample_period(tree: Mapping[str, Any], sample_period: float) -> dict[str, Any]:
    """Copy of a model params tree with every ``sample_period`` key set to ``sample_period``.

    The models are continuous-time (time constants, t0 in s); the sample period stored
    with them is the identification run's and is replaced by the running rate (s).
    """
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out[key] = at_sample_period(value, sample_period)
        elif key == "sample_period":
            out[key] = float(sample_period)
        else:
            out[key] = value
    return out


def creep_model_output(creep: Mapping[str, Any], u: np.ndarray, sample_period: float) -> np.ndarray:
    """Displacement (m) the creep model y = (a + Gcr) u predicts for u (m), from rest.

    ``creep`` is a ``type: linear`` creep compensator params tree (``static_gain`` a,
    ``gcr`` the drift model), run at ``sample_period`` (s).
    """
    gcr = creep_model_from_params(at_sample_period(creep["gcr"], sample_period))
    return float(creep["static_gain"]) * u + gcr.process(u)
