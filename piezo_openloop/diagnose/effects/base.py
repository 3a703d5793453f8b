"""The base of the catalogue: the measured record, the stage chain, the Effect classes.

The augmented model is the nominal prediction (:mod:`.predictor`) with one optional
stage per effect, in this order (drive voltage V in, displacement m out)::

    saturation -> hysteresis -> hysteresis_asymmetry -> static_gain -> rate_dependence
      -> creep -> vibration -> thermal_drift -> time_delay

``hysteresis``, ``creep`` and ``vibration`` are the nominal model's stages (the static
model, the creep model, the mode), which their effect extends or replaces; the others
are the identity until their effect is added.  Every stage after ``hysteresis`` is a
linear map of its input (the creep and mode stages act about their first sample), so an
effect whose augmentation is linear in its parameters is fitted by one linear least
squares problem through the rest of the chain; the others (a cutoff, a mode, a delay,
clipping levels) by a grid search refined with scipy.optimize.

Each effect (one module of this package): ``available`` (can this record show it),
``fit`` (least squares on the training samples), ``apply`` (the stage), ``n_params`` and
``write`` (into the model tree: the section of the compensator stage that can use it,
or ``diagnosed.<name>`` when the chain has no such stage).  Parameters are
ROS-2-parameter-safe dicts (SI).  Each effect also has ``signature`` (its evidence
test, :mod:`..evidence`), the reason it is ``not_compensable`` when written under
``diagnosed.<name>``, and an ``action``: what to record, measure or identify when no
stage of the chain compensates it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.diagnose.evidence import _result, _z
from piezo_openloop.diagnose.predictor import ModelPredictor

STAGES = (
    "saturation",
    "hysteresis",
    "hysteresis_asymmetry",
    "static_gain",
    "rate_dependence",
    "creep",
    "vibration",
    "thermal_drift",
    "time_delay",
)
# a lightly damped mode: a refined zeta beyond this is a well-damped low-pass, which
# mimics a lag or a delay of the output (phase 2 zeta omega / wn) rather than a ringing
DIAGNOSED_KEY = "diagnosed"  # model-tree section for effects without a compensator stage
SAMPLES_PER_CREEP_TAU = 3.0  # a creep element at least this many samples slow


@dataclass
class Record:
    """One measured record and the nominal model, for the effects.

    t (s), v drive voltage (V), y measured displacement (m), temperature (degC or None),
    sample_period (s), train: boolean mask of the samples the fits may use,
    fast_time_constant_s: the fastest creep element allowed (s, see
    :func:`fastest_creep_time_constant`; 0 means SAMPLES_PER_CREEP_TAU samples).
    """

    t: np.ndarray
    v: np.ndarray
    y: np.ndarray
    temperature: np.ndarray | None
    sample_period: float
    predictor: ModelPredictor
    train: np.ndarray
    fast_time_constant_s: float = 0.0
    units: np.ndarray | None = None
    local: bool = False
    nuisance: np.ndarray | None = None
    project: bool = False
    event_mask: np.ndarray | None = None  # samples inside the events' windows (.local)
    event_gain: bool = False  # a local effect's size free per event window (event_gains)
    _bases: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) + self.sample_period

    def centred(self, a: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """a[mask] (mask: the training samples by default), with the mean of each event
        unit removed when the fit is ``local`` and the record has units (see
        :func:`centre_units`), and, when ``project`` is set and the record has a
        ``nuisance`` basis (n x k: what a refit of the static model can draw, see
        :func:`.workflow.static_refit_basis`), with its least-squares projection on that
        basis (over the same samples) removed; else a[mask] as is."""
        mask = self.train if mask is None else mask
        out = a[mask]
        labels = self.units[mask] if self.local and self.units is not None else None
        if labels is not None:
            out = centre_units(out, labels)
        if self.project and self.nuisance is not None:
            q = self._basis(mask, labels)
            out = out - q @ (q.T @ out)
        return out

    def _basis(self, mask: np.ndarray, labels: np.ndarray | None) -> np.ndarray:
        """Orthonormal basis of the nuisance columns over ``mask`` (cached)."""
        key = (id(self.nuisance), labels is not None, np.packbits(mask).tobytes())
        q = self._bases.get(key)
        if q is None:
            b = self.nuisance[mask]
            if labels is not None:
                b = centre_units(b, labels)
            u, s, _ = np.linalg.svd(b, full_matrices=False)
            q = u[:, s > 1e-9 * s.max()] if s.size and s.max() > 0 else u[:, :0]
            self._bases[key] = q
        return q


def centre_units(a: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``a`` (n samples, or n x k columns) minus its mean over each label's samples.

    The event units of a record with steps (:mod:`.events`): the model's own error of a
    rate-independent static model is a constant per hold, so a local (time-dependent)
    effect is fitted and judged on the shape within each unit, not on its level.
    """
    _, inv = np.unique(labels, return_inverse=True)
    cnt = np.bincount(inv).astype(float)
    if a.ndim == 1:
        return a - (np.bincount(inv, a) / cnt)[inv]
    sums = np.zeros((cnt.size, a.shape[1]))
    np.add.at(sums, inv, a)
    return a - (sums / cnt[:, None])[inv]


Tail = Callable[[np.ndarray], np.ndarray]


def window_labels(mask: np.ndarray) -> np.ndarray:
    """Label per sample: 0 outside ``mask``, k >= 1 inside its k-th contiguous run."""
    mask = np.asarray(mask, dtype=bool)
    starts = mask & ~np.concatenate([[False], mask[:-1]])
    return np.cumsum(starts) * mask


def event_gains(rec: Record, base: np.ndarray, y_hat: np.ndarray) -> tuple[np.ndarray, int]:
    """(base + g_k (y_hat - base) + c_k inside each event window k, the count of gains) (m).

    g_k >= 0 and c_k are the least-squares gain of the change y_hat - base and the level
    on the training samples of window k: a ringing's amplitude follows the measured
    jump, whose size and level are the static model's (a level error of the model at
    the event is not the mode's), so a local effect is judged on its shape (frequency,
    damping, decay), its size per event free.  Outside the windows: y_hat."""
    if rec.event_mask is None:
        return y_hat, 0
    labels = window_labels(rec.event_mask)
    d = y_hat - base
    r = rec.y - base
    out = np.array(y_hat, dtype=float)
    count = 0
    for k in range(1, int(labels.max()) + 1):
        sel = labels == k
        fit = sel & rec.train
        if fit.sum() < 2:
            continue
        dk, rk = d[fit] - d[fit].mean(), r[fit] - r[fit].mean()
        den = float(dk @ dk)
        g = max(0.0, float(dk @ rk) / den) if den > 0 else 0.0
        level = float(r[fit].mean()) - g * float(d[fit].mean())  # the window's own level
        out[sel] = base[sel] + g * d[sel] + level
        count += 1
    return out, count


def fastest_creep_time_constant(
    model: Mapping[str, Any], effects: Mapping[str, Mapping[str, Any]], sample_period: float
) -> float:
    """Smallest creep time constant (s) that is not a gain, a lag or a mode in disguise.

    The largest of SAMPLES_PER_CREEP_TAU sample periods, the decay time 1 / (zeta wn) of
    the mode (the model's ``shaper`` or a diagnosed ``vibration``), the time constant
    1 / (2 pi fc) of a diagnosed ``rate_dependence`` lag (or the slowest pole of the
    model's rate-dependent linear part) and a diagnosed ``time_delay``: below these the
    mechanics and electronics, not creep, shape the response.
    """
    ts = float(sample_period)
    scales = [SAMPLES_PER_CREEP_TAU * ts]
    modes = [model.get("shaper"), effects.get("vibration")]
    for m in modes:
        if m and float(m.get("wn", 0.0)) > 0 and float(m.get("zeta", 0.0)) > 0:
            scales.append(1.0 / (float(m["zeta"]) * float(m["wn"])))
    rate = effects.get("rate_dependence")
    if rate and float(rate.get("cutoff_hz", 0.0)) > 0:
        scales.append(1.0 / (2.0 * np.pi * float(rate["cutoff_hz"])))
    h = model.get("hysteresis") or {}
    lin = h.get("linear") if h.get("type") == "rate_dependent_pi" else None
    if lin and len(lin.get("a", [])) > 1:
        poles = np.abs(np.roots(np.asarray(lin["a"], dtype=float)))
        poles = poles[(poles > 0) & (poles < 1)]
        if poles.size:
            scales.append(float(-float(lin.get("sample_period", ts)) / np.log(poles.max())))
    delay = effects.get("time_delay")
    if delay:
        scales.append(float(delay.get("delay_s", 0.0)))
    return float(max(scales))


def _sse(y_hat: np.ndarray, rec: Record, base: np.ndarray | None = None) -> float:
    """Training SSE of prediction y_hat (m^2); with ``base`` (the prediction without the
    effect) and ``rec.event_gain``, the effect's size free per event (:func:`event_gains`)."""
    if base is not None and rec.event_gain:
        y_hat = event_gains(rec, base, y_hat)[0]
    e = rec.centred(rec.y - y_hat)
    return float(e @ e)


class Effect:
    """Base class: one catalogue entry (see the module docstring)."""

    name = ""
    stage = ""
    summary = ""
    local = False  # a time-dependent effect: judged within event units (Record.centred)
    fit_local = False  # and fitted there too
    # a time- or rate-dependent effect: with a nuisance basis (reference records given),
    # fitted and judged beyond what a refit of the static model draws (Record.centred)
    beyond_static = False
    # a local event's effect: fitted and judged inside the events' windows (.local)
    event_local = False
    not_compensable = "no stage reads it"  # why, when written under diagnosed.<name>
    action = ""  # what to record, measure or identify when no stage compensates it

    def available(self, rec: Record) -> str | None:
        """None if this record can show the effect, else the reason it cannot."""
        return None

    def nominal(self, x: np.ndarray, rec: Record) -> np.ndarray:
        """The stage without the effect (identity, or the nominal model's stage)."""
        return x

    def fit(self, x: np.ndarray, tail: Tail, rec: Record) -> dict[str, Any] | None:
        raise NotImplementedError

    def apply(self, x: np.ndarray, params: Mapping[str, Any], rec: Record) -> np.ndarray:
        raise NotImplementedError

    def n_params(self, params: Mapping[str, Any]) -> int:
        raise NotImplementedError

    def write(self, model: dict[str, Any], params: Mapping[str, Any], rec: Record) -> str:
        """Put the effect into ``model`` (in place); returns the section written."""
        model.setdefault(DIAGNOSED_KEY, {})[self.name] = dict(params)
        return f"{DIAGNOSED_KEY}.{self.name}"

    def signature(
        self,
        t: np.ndarray,
        v: np.ndarray,
        r: np.ndarray,
        y_hat: np.ndarray,
        change: np.ndarray,
        temperature: np.ndarray | None,
        params: Mapping[str, Any] | None,
        fs: float,
    ) -> dict[str, Any]:
        """The evidence (:mod:`..evidence`) on residual r = measured - y_hat (m), t (s),
        v (V), ``change`` the candidate's contribution (m), fs (Hz): by default the
        correlation with its contribution."""
        c, z = _z(r, change)
        return _result("correlation with its contribution", c, z)


class LinearEffect(Effect):
    """Stage output = nominal(x) + sum_j theta_j phi_j(x): fitted by linear least squares."""

    def design(self, x: np.ndarray, rec: Record) -> dict[str, Any] | None:
        """Fixed structure of the regressors (thresholds, time constants...), from x."""
        return {}

    def regressors(self, x: np.ndarray, rec: Record, meta: Mapping[str, Any]) -> list:
        raise NotImplementedError

    def pack(self, meta: Mapping[str, Any], theta: np.ndarray) -> dict[str, Any]:
        raise NotImplementedError

    def unpack(self, params: Mapping[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def fit(self, x: np.ndarray, tail: Tail, rec: Record) -> dict[str, Any] | None:
        meta = self.design(x, rec)
        if meta is None:
            return None
        base = tail(self.nominal(x, rec))
        zero = tail(np.zeros_like(x))
        cols = [tail(phi) - zero for phi in self.regressors(x, rec, meta)]
        a = rec.centred(np.column_stack(cols))
        scale = np.sqrt(np.sum(a * a, axis=0))
        if np.any(scale == 0):
            return None
        theta, *_ = np.linalg.lstsq(a / scale, rec.centred(rec.y - base), rcond=None)
        return self.pack(meta, theta / scale)

    def apply(self, x: np.ndarray, params: Mapping[str, Any], rec: Record) -> np.ndarray:
        out = self.nominal(x, rec)
        for th, phi in zip(self.unpack(params), self.regressors(x, rec, params), strict=True):
            out = out + th * phi
        return out

    def n_params(self, params: Mapping[str, Any]) -> int:
        return int(np.size(self.unpack(params)))
