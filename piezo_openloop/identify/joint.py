"""Hysteresis and creep weights fitted as one, through the linear dynamics (issue 23).

docs/models.md s.1 "One forward model".  With the linear part L fitted first
(:mod:`piezo_openloop.identify.linear_fit`), every record r it is given (drive x V, sensor
reading y m; ``identify_joint`` gives the hysteresis and creep records) is modelled as

    y_r = L[ H[x_r] + sum_j c_j K_j[H[x_r]] ] + o_r

H the hysteresis (a PI, a shaped PI, a rate-dependent PI behind a fixed lag, or a
Bouc-Wen model of fixed shape: each linear in its weights or output map), K_j first-order
(Kelvin-Voigt) creep elements of fixed time constants ``tau_j`` with gains c_j >= 0, and
o_r the record's sensor offset (``JointRecord.tare``, its mean reading at rest before
the drive moves; free for a record without one; reported, never part of the model),
while H's level at rest is fitted with its weights (docs/models.md "Reference frame").
For a fixed creep input u0 = H_prev[x] the model is linear in all weights, so one
bounded least-squares problem over every record fits them together, each regressor
passed through L (L is linear, so L[sum w z] = sum w L[z]); u0 is then updated from the
new H and the problem solved again
(``CREEP_PASSES`` times: the product of H and creep converges in two or three).

Long records are decimated after filtering (at most ``MAX_ROWS_PER_RECORD`` rows each, so
that a 120 s hold does not outweigh the loops).  Units: x V, y m, time s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.identify.joint_models import (
    JointCandidate,
    JointRecord,
    _Regressors,
    _with_rest,
)
from piezo_openloop.identify.linear_fit import LinearDynamics, kelvin_voigt_states

MAX_ROWS_PER_RECORD = 4000
CREEP_PASSES = 3
CREEP_T0_S = 0.05  # the creep input is scaled to the measured step this long after it
SKIP_S = 0.02  # the first 20 ms of a held-out record are not scored (start transient)
MIN_CREEP_TAU_S = 0.02  # the shortest creep time constant (s)


@dataclass
class JointFit:
    """Result: the hysteresis model (H(rest) = 0), creep gains and time constants (s),
    the record offsets (m) and the fitted candidate."""

    candidate: JointCandidate
    hysteresis: Any
    creep_gains: np.ndarray
    creep_taus: np.ndarray
    offsets: dict[str, float]

    def creep_params(self, ts: float) -> dict[str, Any]:
        """Linear creep compensator params (a = 1, Gcr = the Kelvin-Voigt bank)."""
        return {
            "type": "linear",
            "static_gain": 1.0,
            "gcr": {
                "type": "kelvin_voigt",
                "static_gain": 0.0,
                "weights": [float(v) for v in self.creep_gains],
                "time_constants": [float(v) for v in self.creep_taus],
                "sample_period": float(ts),
            },
        }


def creep_time_constants(records: Sequence[JointRecord]) -> np.ndarray:
    """Creep element time constants (s): log-spaced from ``MIN_CREEP_TAU_S`` to a third of
    the longest record, two per decade."""
    lo = MIN_CREEP_TAU_S
    longest = max(r.x.size * r.ts for r in records)
    hi = max(2.5 * lo, longest / 3.0)
    n = max(1, math.ceil(2 * math.log10(hi / lo)) + 1)
    return np.geomspace(lo, hi, n)


def _solve(columns: np.ndarray, rhs: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """Bounded least squares min |A p - b|, p >= lower, A = columns.T, through the QR of
    the norm-scaled A: the same minimiser as on all rows (|A p - b|^2 = |R p - Q^T b|^2 +
    const), solved on a square system of the columns' size."""
    from scipy.optimize import lsq_linear

    scale = np.linalg.norm(columns, axis=1)
    scale[scale == 0] = 1.0
    q, r = np.linalg.qr((columns / scale[:, None]).T, mode="reduced")
    sol = lsq_linear(r, q.T @ rhs, bounds=(lower * scale, np.inf), method="bvls")
    return sol.x / scale


def _hold_jump(rec: JointRecord) -> int | None:
    """Index of the largest one-sample voltage jump of a creep record (its hold's start),
    None when it has none (more than 20 % of the range within one sample)."""
    dx = np.abs(np.diff(rec.x))
    if dx.size == 0 or float(np.max(dx)) < 0.2 * float(np.ptp(rec.x)):
        return None
    return int(np.argmax(dx)) + 1


def _scaled_to_measured(rec: JointRecord, u: np.ndarray, j: int) -> np.ndarray:
    """u with its change over the jump at ``j`` scaled to the measured displacement's
    change ``CREEP_T0_S`` after it (the step's level from the record, its creep shape
    from the model)."""
    n0 = min(rec.x.size - 1, j + max(1, round(CREEP_T0_S / rec.ts)))
    du = float(u[n0] - u[j - 1])
    dy = float(
        np.mean(rec.y[n0 : n0 + max(1, round(0.01 / rec.ts))]) - np.mean(rec.y[max(0, j - 20) : j])
    )
    if du == 0 or not np.isfinite(dy / du) or dy / du <= 0:
        return u
    out = u.copy()
    out[j:] = u[j - 1] + (u[j:] - u[j - 1]) * (dy / du)
    return out


def _keep(n: int) -> np.ndarray:
    step = max(1, math.ceil(n / MAX_ROWS_PER_RECORD))
    return np.arange(0, n, step)


def _creep_cols(u: np.ndarray, taus: np.ndarray, ts: float) -> np.ndarray:
    """Kelvin-Voigt element states less u[0]: 0 at the record's start."""
    return kelvin_voigt_states(u, taus, ts) - u[0]


class JointProblem:
    """The regressors of one candidate over every record, built once (filtered through L
    and decimated), so that the held-out folds and the creep passes only re-solve."""

    def __init__(
        self, cand: JointCandidate, records: Sequence[JointRecord], dynamics: LinearDynamics | None
    ) -> None:
        self.cand = cand
        self.records = list(records)
        self.regs = _Regressors(cand, records)
        self.dyn = [None if dynamics is None else dynamics.at(rec.ts) for rec in records]
        self.keeps = [_keep(rec.x.size) for rec in records]
        self.filt = [
            (c if d is None else d.apply(c))[:, k]
            for c, d, k in zip(self.regs.cols, self.dyn, self.keeps, strict=True)
        ]
        self.regs.cols = []  # the full-rate regressors are not needed again (memory)
        # a creep record's hold: its level is free (a step column at the jump), so that
        # the hold shapes the creep and a jump the loops never made does not bend H
        self.jumps = [_hold_jump(rec) if rec.part == "creep" else None for rec in records]
        self.own = []
        for rec, d, k, j in zip(records, self.dyn, self.keeps, self.jumps, strict=True):
            if j is None:
                self.own.append(np.zeros((0, k.size)))
                continue
            col = (np.arange(rec.x.size) >= j).astype(float)[None, :]
            self.own.append((col if d is None else d.apply(col))[:, k])
        x_all = np.concatenate([rec.x for rec in records])
        y_all = np.concatenate([rec.y for rec in records])
        span = float(np.ptp(x_all))
        if span == 0:
            raise ValueError("x is constant: nothing to identify")
        self.gain = float(np.ptp(y_all)) / span
        self.min_slope = 1e-3 * self.gain

    def linear_u(self) -> list[np.ndarray]:
        """The straight-line creep input k (x - rest) per record (m)."""
        return [self.gain * (rec.x - rec.rest) for rec in self.records]

    def creep_columns(self, u: Sequence[np.ndarray], taus: np.ndarray) -> list[np.ndarray]:
        out = []
        for rec, ur, d, k, j in zip(self.records, u, self.dyn, self.keeps, self.jumps, strict=True):
            if j is not None:  # the hold's creep input scaled to its measured step
                ur = _scaled_to_measured(rec, ur, j)
            cc = _creep_cols(ur, taus, rec.ts)
            out.append((cc if d is None else d.apply(cc))[:, k])
        return out

    def solve(
        self,
        taus: np.ndarray,
        creep_cols: Sequence[np.ndarray] | None,
        use: Sequence[int] | None = None,
        cut: tuple[int, int] | None = None,
    ) -> JointFit:
        """One bounded least-squares solve over the records ``use`` (default all); ``cut``
        (record index, first sample left out) truncates one record (a time split)."""
        use = list(range(len(self.records))) if use is None else list(use)
        n_h = self.filt[0].shape[0]
        n_own = sum(self.own[i].shape[0] for i in use)
        # offsets: one shared level c of H for the tared records (their readings less
        # their tare), a free offset for each record that has no rest to tare on
        free = [i for i in use if not _anchored(self.records[i])]
        n_off = 1 + len(free)
        at = 0
        blocks, rhs = [], []
        for i in use:
            rec = self.records[i]
            k = self.keeps[i]
            sel = slice(None) if cut is None or cut[0] != i else k < cut[1]
            cc = creep_cols[i] if creep_cols is not None else np.zeros((0, k.size))
            off = np.zeros((n_off, k.size))
            off[0 if _anchored(rec) else 1 + free.index(i)] = 1.0
            own = np.zeros((n_own, k.size))
            own[at : at + self.own[i].shape[0]] = self.own[i]
            at += self.own[i].shape[0]
            blocks.append(np.vstack([self.filt[i], cc, off, own])[:, sel])
            rhs.append((rec.y[k] - (rec.tare if _anchored(rec) else 0.0))[sel])
        low = np.concatenate(
            [
                self.regs.lower(self.min_slope),
                np.zeros(taus.size),
                np.full(n_off, -np.inf),
                np.full(n_own, -np.inf),
            ]
        )
        p = _solve(np.hstack(blocks), np.concatenate(rhs), low)
        o = p[n_h + taus.size : n_h + taus.size + n_off]
        anchored = len(free) < len(use)
        level = float(o[0]) if anchored else None
        h, h0 = self.regs.model(p[:n_h], self.records[0].rest, level)
        # y = H_raw + o: the sensor offset is o less the level (anchored frame) or o plus
        # H_raw(rest) (free frame, H(rest) = 0)
        shift = -float(o[0]) if anchored else h0
        offsets = {}
        for i in use:
            rec = self.records[i]
            tare = rec.tare if _anchored(rec) else float(o[1 + free.index(i)]) + shift
            offsets[rec.name] = float(tare)
        return JointFit(self.cand, h, np.maximum(p[n_h : n_h + taus.size], 0.0), taus, offsets)

    def fit(
        self, creep: bool, u0: Sequence[np.ndarray] | None = None, passes: int = CREEP_PASSES
    ) -> tuple[JointFit, list[np.ndarray]]:
        """Fit on every record with the creep passes (module docstring)."""
        taus = creep_time_constants(self.records) if creep else np.zeros(0)
        u = list(u0) if u0 is not None else self.linear_u()
        fit = self.solve(np.zeros(0), None)
        for _ in range(max(1, passes) if creep else 0):
            fit = self.solve(taus, self.creep_columns(u, taus))
            u = [_run(fit.hysteresis, rec) for rec in self.records]
        if not creep:
            u = [_run(fit.hysteresis, rec) for rec in self.records]
        return fit, u


def _anchored(rec: JointRecord) -> bool:
    return rec.anchored and rec.tare is not None


def _run(h: Any, rec: JointRecord) -> np.ndarray:
    hr = _with_rest(h, rec.rest)
    hr.reset()
    return hr.process(rec.x)


def fit_joint(
    cand: JointCandidate,
    records: Sequence[JointRecord],
    dynamics: LinearDynamics | None,
    creep: bool = True,
    u0: Sequence[np.ndarray] | None = None,
    passes: int = CREEP_PASSES,
) -> tuple[JointFit, list[np.ndarray]]:
    """Fit ``cand`` jointly on ``records`` (module docstring); (fit, H output per record).

    ``dynamics``: L at the first record's sample period (None: L = 1); ``creep``: fit the
    creep elements; ``u0``: the creep input per record to start from (default: the
    straight line through the data)."""
    return JointProblem(cand, records, dynamics).fit(creep, u0, passes)


def predict(fit: JointFit, rec: JointRecord, dynamics: LinearDynamics | None) -> np.ndarray:
    """The joint model's reading for record ``rec`` without its offset (m)."""
    h = _with_rest(fit.hysteresis, rec.rest)
    h.reset()
    u = h.process(rec.x)
    y = u.copy()
    if fit.creep_taus.size:
        y = y + fit.creep_gains @ _creep_cols(u, fit.creep_taus, rec.ts)
    if dynamics is not None:
        y = dynamics.at(rec.ts).apply(y[None, :])[0]
    return y


def held_out_error_pct(
    fit: JointFit, rec: JointRecord, dynamics: LinearDynamics | None, anchored: bool = False
) -> float:
    """Max |error| (% of the record's stroke) of the prediction of a record the fit did
    not see, its offset taken as the median residual, or (``anchored``, when the record
    has a tare) as its tare: the displacement from rest, as compensation sees it; the
    first ``SKIP_S`` seconds not scored."""
    e = rec.y - predict(fit, rec, dynamics)
    e = e - (rec.tare if anchored and rec.tare is not None else float(np.median(e)))
    skip = min(rec.x.size - 1, round(SKIP_S / rec.ts))
    stroke = float(np.ptp(rec.y)) or 1.0
    return float(100.0 * np.max(np.abs(e[skip:])) / stroke)


__all__ = [
    "JointCandidate",
    "JointFit",
    "JointRecord",
    "creep_time_constants",
    "fit_joint",
    "held_out_error_pct",
    "predict",
]
