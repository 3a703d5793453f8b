"""The hysteresis classes of the joint fit (issue 23; no ROS import): their regressors
(linear in the weights: PI cumulative columns, shaped-PI segments, the Bouc-Wen output map
on a fixed shape), their thresholds, and the model of a solution, 0 at rest.

Units: x V, y m, time s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis import (
    PrandtlIshlinskii,
    RateDependentPI,
    ShapedPrandtlIshlinskii,
    play_operator_matrix,
)
from piezo_openloop.core.hysteresis.bouc_wen import N_COEFFS, BoucWenHysteresis, basis, states
from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.identify.hysteresis_fit import (
    _cumulative_columns,
    _segment_columns,
    lag_filter,
)
from piezo_openloop.identify.linear_fit import settled_lfilter


@dataclass
class JointRecord:
    """One record of the joint fit: name, drive x (V), reading y (m), sample period (s),
    its part label and the rest voltage its play states start from (V)."""

    name: str
    x: np.ndarray
    y: np.ndarray
    ts: float
    part: str
    rest: float
    tare: float | None = None  # the reading at rest before the drive moves (m), if any
    anchored: bool = True  # the fit takes ``tare`` as the offset (else a free offset)


@dataclass(frozen=True)
class JointCandidate:
    """A hysteresis class to fit jointly: ``pi`` (uniform thresholds), ``shaped_pi``,
    ``rate_dependent_pi`` (a PI behind a unit-gain lag of ``lag_s`` seconds),
    ``bouc_wen`` or ``generalized_pi`` (rising and falling envelopes:
    :mod:`piezo_openloop.identify.generalized_fit`)."""

    model: str
    n_operators: int
    knots: int = 0
    lag_s: float = 0.0
    delay: int = 0  # samples of dead time before the lag (rate_dependent_pi)
    thresholds: str = "uniform"  # or "partition" (the bimorph paper's, from the loading curve)

    def label(self) -> str:
        if self.model == "bouc_wen":
            return "bouc_wen"
        out = f"{self.model} n={self.n_operators}"
        if self.model in ("shaped_pi", "generalized_pi"):
            out += f" x {self.knots} knots"
        if self.model == "rate_dependent_pi":
            out += f" delay={self.delay} lag={1e3 * self.lag_s:.3g} ms"
        if self.thresholds != "uniform":
            out += f" ({self.thresholds})"
        return out

    def n_params(self) -> int:
        if self.model == "bouc_wen":
            return 2 + N_COEFFS - 1
        if self.model == "shaped_pi":
            return self.n_operators * (self.knots - 1)
        if self.model == "generalized_pi":  # the shapes' slopes and the two curvatures
            return self.n_operators * (self.knots - 1) + 2
        rate = self.model == "rate_dependent_pi"
        return self.n_operators + int(rate and self.lag_s > 0) + int(rate and self.delay > 0)


def _thresholds(records: Sequence[JointRecord], n: int, method: str = "uniform") -> np.ndarray:
    """n thresholds (V), r_0 = 0: uniform over the largest excursion from rest, or the
    bimorph paper's partition of the initial loading curve (the samples where x reaches a
    new maximum from rest, over the hysteresis records)."""
    if n <= 0:
        return np.zeros(0)
    reach = max(float(np.max(np.abs(r.x - r.rest))) for r in records)
    if method == "partition":
        xs, ys = [], []
        for r in records:
            if r.part != "hysteresis":
                continue
            prev = np.maximum.accumulate(np.concatenate([[r.rest], r.x[:-1]]))
            new = r.x > prev
            xs.append(r.x[new] - r.rest)
            ys.append(r.y[new])
        if xs and sum(a.size for a in xs) > 4 * n:
            from piezo_openloop.core.hysteresis import partition_thresholds

            x = np.concatenate(xs)
            order = np.argsort(x, kind="stable")
            try:
                return partition_thresholds(x[order], np.concatenate(ys)[order], n)
            except ValueError:
                pass
    return np.arange(n) * (reach / n)


class _Regressors:
    """The unfiltered hysteresis regressors of every record for one candidate (the
    rate-dependent PI's lag at the first record's sample period)."""

    def __init__(self, cand: JointCandidate, records: Sequence[JointRecord]) -> None:
        self.cand = cand
        self.ts = records[0].ts
        self.r = _thresholds(records, cand.n_operators, cand.thresholds)
        self.knots: np.ndarray | None = None
        self.bw: Any = None
        if cand.model == "generalized_pi":
            from piezo_openloop.identify import generalized_fit as gfit

            self.bw = gfit.envelopes(records, self.r, cand.knots)
            self.cols = [gfit.columns(rec.x, self.r, self.bw, rec.rest) for rec in records]
        elif cand.model == "bouc_wen":
            self.bw = _bouc_wen_shape(records)
            self.cols = [
                basis(rec.x, states(rec.x, self.bw.b, self.bw.g, self.bw.max_step_v, rec.rest))[1:]
                for rec in records
            ]
        elif cand.model == "shaped_pi":
            zs = [play_operator_matrix(rec.x, self.r, rec.rest) for rec in records]
            span = float(np.ptp(np.concatenate([rec.x for rec in records])))
            knots = np.empty((self.r.size, cand.knots))
            for i in range(self.r.size):
                zi = np.concatenate([z[i] for z in zs])
                lo, hi = float(np.min(zi)), float(np.max(zi))
                knots[i] = np.linspace(lo, max(hi, lo + 1e-3 * span), cand.knots)
            self.knots = knots
            self.cols = [
                np.vstack([_segment_columns(z[i], knots[i]) for i in range(self.r.size)])
                for z in zs
            ]
        else:
            self.cols = [_cumulative_columns(rec.x, self.r, rec.rest) for rec in records]
        if cand.model == "rate_dependent_pi":
            self.cols = [
                _lag(c, cand.lag_s, rec.ts, cand.delay)
                for c, rec in zip(self.cols, records, strict=True)
            ]

    def lower(self, min_slope: float) -> np.ndarray:
        if self.cand.model == "generalized_pi":
            from piezo_openloop.identify.generalized_fit import lower

            return lower(self.r.size, self.cand.knots, min_slope)
        if self.cand.model == "bouc_wen":
            return np.full(N_COEFFS - 1, -np.inf)  # the output map is free
        n = self.r.size * (self.cand.knots - 1) if self.cand.model == "shaped_pi" else self.r.size
        low = np.full(n, min_slope) if self.cand.model != "shaped_pi" else np.zeros(n)
        if self.cand.model == "shaped_pi":
            low[: self.cand.knots - 1] = min_slope
        return low

    def model(self, p: np.ndarray, rest: float, level: float | None = None) -> tuple[Any, float]:
        """(H, h0): the hysteresis model of the weights ``p`` with its regressors' own value
        at rest h0 = H_raw(rest) (m) removed (``level`` None: H(rest) = 0) or with
        ``level`` added (H = H_raw + level: the fitted level of the tared records)."""
        n = self.r.size
        if self.cand.model == "generalized_pi":
            from piezo_openloop.identify.generalized_fit import model

            m: Any = model(p, self.r, self.bw, rest)
        elif self.cand.model == "bouc_wen":
            bw = self.bw
            m = BoucWenHysteresis(
                bw.b, bw.g, np.concatenate([[0.0], p]), rest, bw.max_step_v, bw.x_range
            )
        elif self.cand.model == "shaped_pi":
            assert self.knots is not None
            k = self.cand.knots - 1
            m = ShapedPrandtlIshlinskii(
                self.r, self.knots, np.maximum(p, 0.0).reshape(n, k),
                initial_state=np.full(n, rest),
            )  # fmt: skip
        else:
            w = np.diff(p[:n], prepend=0.0)
            m = PrandtlIshlinskii(self.r, w, initial_state=np.full(n, rest))
            if self.cand.model == "rate_dependent_pi":
                b, a = _lag_ba(self.cand.lag_s, self.ts, self.cand.delay)
                m = RateDependentPI(m, DiscreteTransferFunction(b, a, self.ts), settled=True)
        h0 = _at_rest(m, rest)
        add = -h0 if level is None else float(level)
        if self.cand.model == "bouc_wen":
            bw = self.bw
            coeffs = np.concatenate([[add], p])
            return BoucWenHysteresis(bw.b, bw.g, coeffs, rest, bw.max_step_v, bw.x_range), h0
        return _with_offset(m, add), h0


BW_FIT_SAMPLES = 5_000  # the Bouc-Wen shape search runs on the hysteresis records thinned


def _bouc_wen_shape(records: Sequence[JointRecord]) -> Any:
    """The Bouc-Wen shape (b, g) fitted on the hysteresis records (the model is rate
    independent, so the records are thinned to ``BW_FIT_SAMPLES`` samples for the search)."""
    from piezo_openloop.identify.bouc_wen_fit import fit_bouc_wen_records

    hyst = [r for r in records if r.part == "hysteresis"] or list(records)
    total = sum(r.x.size for r in hyst)
    step = max(1, math.ceil(total / BW_FIT_SAMPLES))
    model, _ = fit_bouc_wen_records([(r.x[::step], r.y[::step]) for r in hyst], hyst[0].rest)
    return model


def _lag_ba(lag_s: float, ts: float, delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    pole = math.exp(-ts / lag_s) if lag_s > 0 else 0.0
    return lag_filter(delay, pole)


def _lag(rows: np.ndarray, lag_s: float, ts: float, delay: int = 0) -> np.ndarray:
    b, a = _lag_ba(lag_s, ts, delay)
    return settled_lfilter(b, a, rows)


def _at_rest(model: Any, rest: float) -> float:
    model.reset()
    out = float(model.process(np.array([rest]))[0])
    model.reset()
    return out


def _with_offset(model: Any, offset: float) -> Any:
    from piezo_openloop.core.hysteresis import hysteresis_from_params

    params = model.to_params()
    target = params["pi"] if params["type"] == "rate_dependent_pi" else params
    target["offset"] = float(target.get("offset", 0.0)) + offset
    return hysteresis_from_params(params)


def _with_rest(model: Any, rest: float) -> Any:
    """The model with its state at rest at ``rest`` (V)."""
    from piezo_openloop.core.hysteresis import hysteresis_from_params

    params = model.to_params()
    if params["type"] == "bouc_wen":
        params["x0_v"] = float(rest)
        return hysteresis_from_params(params)
    target = params["pi"] if params["type"] == "rate_dependent_pi" else params
    target["initial_state"] = [float(rest)] * len(target["thresholds"])
    return hysteresis_from_params(params)


#: classes only the joint path fits: ``hysteresis_model=<one of them>`` takes that path
#: with that class alone
JOINT_ONLY = ("generalized_pi",)


def forced(cands: Sequence[JointCandidate], opts: Any) -> list[JointCandidate]:
    """The candidates of ``opts.hysteresis_model`` when it names a class of
    ``JOINT_ONLY``, else all of ``cands`` (``auto``)."""
    wanted = getattr(opts, "hysteresis_model", "auto")
    if wanted not in JOINT_ONLY:
        return list(cands)
    return [c for c in cands if c.model == wanted] or [JointCandidate(wanted, 8, 6)]
