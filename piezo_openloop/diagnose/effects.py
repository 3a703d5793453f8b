"""The catalogue of missing effects: one augmentation of the model per effect.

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

Each effect: ``available`` (can this record show it), ``fit`` (least squares on the
training samples), ``apply`` (the stage), ``n_params`` and ``write`` (into the model
tree: the section of the compensator stage that can use it, or ``diagnosed.<name>``
when the chain has no such stage).  Parameters are ROS-2-parameter-safe dicts (SI).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize
from scipy.signal import lfilter

from piezo_openloop.core.creep import KelvinVoigtCreep
from piezo_openloop.core.hysteresis import scale_hysteresis, static_model
from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.diagnose.events import find_steps
from piezo_openloop.diagnose.predictor import ModelPredictor, second_order_response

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
MAX_MODE_DAMPING = 0.3
DIAGNOSED_KEY = "diagnosed"  # model-tree section for effects without a compensator stage
ELEMENTS_PER_DECADE = 3  # Kelvin-Voigt elements per decade of the creep band
CREEP_SPAN_FACTOR = 10.0  # the creep band may reach this many record durations
SAMPLES_PER_CREEP_TAU = 3.0  # a creep element at least this many samples slow
HYSTERESIS_GN_STEPS = 3  # Gauss-Newton steps of the hysteresis correction
HYSTERESIS_RCOND = 1e-8  # singular values below this x the largest: undetermined weights
ASYMMETRY_SEGMENTS = 8  # linear pieces of the asymmetry's s^2 over the record's range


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


def _sse(y_hat: np.ndarray, rec: Record) -> float:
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


# ----------------------------------------------------------------------------- helpers
def dead_zone_output(x: np.ndarray, h: float) -> np.ndarray:
    """One-sided dead zone (Kuhnen 2003): max(x - h, 0) for h > 0, min(x - h, 0) for h < 0."""
    return np.maximum(x - h, 0.0) if h > 0 else np.minimum(x - h, 0.0)


def piecewise_linear(x: np.ndarray, knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The line through (knots, values) (knots increasing) at x, extended beyond the end
    knots with the end segments' slopes (np.interp holds the end values instead)."""
    x = np.asarray(x, dtype=float)
    out = np.interp(x, knots, values)
    if knots.size < 2:
        return out
    lo_slope = (values[1] - values[0]) / (knots[1] - knots[0])
    hi_slope = (values[-1] - values[-2]) / (knots[-1] - knots[-2])
    out = np.where(x < knots[0], values[0] + lo_slope * (x - knots[0]), out)
    return np.where(x > knots[-1], values[-1] + hi_slope * (x - knots[-1]), out)


def _dead_zone_from_kinks(f: Callable[[np.ndarray], np.ndarray], kinks: np.ndarray) -> dict:
    """Dead-zone superposition params equal to the piecewise-linear f (f(0) = 0, kinks)."""
    h = np.unique(np.concatenate([[0.0], kinks]))
    pos, neg = h[h > 0], h[h < 0][::-1]
    eps = 1e-3 * max(float(np.max(np.abs(h))), 1e-12)

    def slopes(edges: np.ndarray, sign: float) -> np.ndarray:
        pts = np.concatenate([[0.0], edges, [edges[-1] + sign * 2 * eps] if edges.size else []])
        if edges.size == 0:
            pts = np.array([0.0, sign * eps])
        mid_a, mid_b = pts[:-1], pts[1:]
        return (f(mid_b) - f(mid_a)) / (mid_b - mid_a)

    sp = slopes(pos, 1.0)
    sn = slopes(neg, -1.0)
    s0 = float(sp[0])
    w = {0.0: s0}
    for hj, d in zip(pos, np.diff(sp), strict=False):
        w[float(hj)] = float(d)
    for hj, d in zip(neg, np.diff(np.concatenate([[s0], sn[1:]])), strict=False):
        w[float(hj)] = float(d)
    keys = sorted(w)
    return {"thresholds": keys, "weights": [w[k] for k in keys]}


# ----------------------------------------------------------------------------- catalogue
class Creep(Effect):
    """Slow drift after steps: a log-uniform band of Kelvin-Voigt elements added to the
    creep model (docs/models.md s.3: the log law d0 (1 + lam log10(t / t0)) of the bimorph
    paper is a relaxation spectrum uniform in log tau; in the cantilever paper's form
    y_c = (a + Gcr)[u], u the static model output about rest, m).

    Three parameters: the creep rate ``lambda_per_decade`` (displacement gained per decade
    of time, per unit of the static step; one sign for every element, so the drift always
    follows (or, for an over-estimated nominal creep, opposes) the step) and the band
    ``t_start_s`` .. ``t_end_s`` holding ``ELEMENTS_PER_DECADE`` equally weighted elements.
    ``t_start_s`` is at least :func:`fastest_creep_time_constant` (above the sample
    period and the mechanical and electrical time scales, where a creep element would
    be a gain or a lag) and the band spans at least one decade (a drift, not a second
    gain).  The rate is fitted by least squares for each band of a grid.  Available only
    when the drive has steps: the drift within its holds is the signature.  Written into
    the ``creep`` section (the creep compensator uses it).
    """

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "creep"
    stage = "creep"
    summary = "drift that follows log time since the last step"

    def nominal(self, x, rec):
        return rec.predictor.creep(x)

    def _grid(self, rec: Record) -> np.ndarray | None:
        """Candidate time constants (s): log-spaced from the fastest allowed on."""
        lo = max(rec.fast_time_constant_s, SAMPLES_PER_CREEP_TAU * rec.sample_period)
        hi = CREEP_SPAN_FACTOR * rec.duration
        if rec.duration < 10.0 * lo:  # not a decade of drift to see
            return None
        n = int(np.ceil(ELEMENTS_PER_DECADE * np.log10(hi / lo))) + 1
        return np.geomspace(lo, hi, n)

    def available(self, rec):
        if find_steps(rec.v).size == 0:
            # its drift at a constant drive is creep's signature (evidence.creep_signature);
            # on a drive that always moves, a bank of slow elements is one more lag or
            # loop shape, which the model's own error on a new signal also draws
            return "no steps in the drive: no hold to show creep's drift"
        return None if self._grid(rec) is not None else "record too short for creep"

    def apply(self, x, params, rec):
        u = x - x[0]
        bank = KelvinVoigtCreep(
            float(params["instantaneous_gain"]),
            params["weights"],
            params["time_constants"],
            rec.sample_period,
        )
        return self.nominal(x, rec) + bank.process(u)

    def n_params(self, params):
        return 4  # rate, t_start, t_end, reference time

    fit_local = True  # the drift's shape within the event units, then its level

    def fit(self, x, tail, rec):
        taus = self._grid(rec)
        if taus is None:
            return None
        u = x - x[0]
        base = tail(self.nominal(x, rec))
        zero = tail(np.zeros_like(x))
        raw = np.column_stack(
            [
                tail(KelvinVoigtCreep(0.0, [1.0], [tau], rec.sample_period).process(u)) - zero
                for tau in taus
            ]
        )
        cols = rec.centred(raw)
        col_u = rec.centred(tail(u) - zero)
        cum = np.concatenate([np.zeros((cols.shape[0], 1)), np.cumsum(cols, axis=1)], axis=1)
        target = rec.centred(rec.y - base)
        n_dec = int(ELEMENTS_PER_DECADE)
        starts = np.nonzero(taus <= 0.1 * rec.duration)[0]
        # the band reaches past the record: creep still drifts at its end (a band that
        # settles inside the record is a gain and a lag, not creep)
        first_end = int(np.searchsorted(taus, rec.duration)) + 1
        best: tuple[float, int, int, float, float] | None = None
        for i in starts:
            refs = taus[i : i + 2 * n_dec + 1]
            refs = refs[refs <= 0.1 * rec.duration]
            for j in range(max(i + n_dec + 1, first_end), taus.size + 1):
                band = taus[i:j]
                for t_ref in refs:
                    g = float(np.sum(-np.expm1(-t_ref / band)))
                    phi = cum[:, j] - cum[:, i] - g * col_u
                    den = float(phi @ phi)
                    if den <= 0:
                        continue
                    w = float(phi @ target) / den
                    e = target - w * phi
                    sse = float(e @ e)
                    if best is None or sse < best[0]:
                        best = (sse, int(i), int(j), w, float(t_ref))
        if best is None:
            return None
        _, i, j, w, t_ref = best
        if rec.local and rec.units is not None:
            # the shape came from the drift within the event units, where the level
            # (t_ref) does not show: choose t_ref on the levels, the rate kept
            t_ref = self._reference_time(raw, tail(u) - zero, rec.y - base, taus, i, j, w, rec)
        band = taus[i:j]
        g = float(np.sum(-np.expm1(-t_ref / band)))
        return {
            "lambda_per_decade": float(w * ELEMENTS_PER_DECADE),
            "t_start_s": float(band[0]),
            "t_end_s": float(band[-1]),
            "reference_time_s": t_ref,
            "instantaneous_gain": float(-w * g),
            "time_constants": [float(t) for t in band],
            "weights": [float(w)] * int(band.size),
        }

    @staticmethod
    def _reference_time(raw, col_u, target, taus, i, j, w, rec) -> float:
        """t_ref (s) of the band taus[i:j] with rate w that fits the levels best (the
        uncentred training samples): the time after a step at which the creep model is
        at the static model's level."""
        raw, col_u, target = raw[rec.train], col_u[rec.train], target[rec.train]
        band_sum = raw[:, i:j].sum(axis=1)
        # from one sample (the drift starts with the step) to a tenth of the record
        lo, hi = rec.sample_period, max(0.1 * rec.duration, 2 * rec.sample_period)
        refs = np.geomspace(lo, hi, int(np.ceil(ELEMENTS_PER_DECADE * np.log10(hi / lo))) + 1)
        sse = []
        for t_ref in refs:
            g = float(np.sum(-np.expm1(-t_ref / taus[i:j])))
            e = target - w * (band_sum - g * col_u)
            sse.append(float(e @ e))
        return float(refs[int(np.argmin(sse))])

    def write(self, model, params, rec):
        creep = model.get("creep")
        if creep is None:
            model["creep"] = {
                "type": "linear",
                "static_gain": 1.0 + float(params["instantaneous_gain"]),
                "gcr": {
                    "type": "kelvin_voigt",
                    "static_gain": 0.0,
                    "weights": [float(w) for w in params["weights"]],
                    "time_constants": [float(t) for t in params["time_constants"]],
                    "sample_period": rec.sample_period,
                },
            }
            return "creep"
        gcr = creep.get("gcr", {})
        if creep.get("type") == "linear" and gcr.get("type") == "kelvin_voigt":
            creep["static_gain"] = float(creep["static_gain"]) + float(params["instantaneous_gain"])
            gcr["weights"] = [float(w) for w in gcr["weights"]] + list(params["weights"])
            gcr["time_constants"] = [float(t) for t in gcr["time_constants"]] + list(
                params["time_constants"]
            )
            return "creep"
        return super().write(model, params, rec)


def _spectral_peaks(rec: Record, x: np.ndarray, f_lo: float, count: int = 4) -> np.ndarray:
    """Frequencies (Hz) of the largest peaks of the residual spectrum above f_lo."""
    from scipy.signal import find_peaks, welch

    r = rec.y - x
    fs = 1.0 / rec.sample_period
    f, p = welch(np.diff(r), fs=fs, nperseg=int(min(r.size - 1, 1024)))
    sel = f > f_lo
    f, p = f[sel], p[sel]
    if f.size < 3:
        return np.empty(0)
    idx, _ = find_peaks(p)
    idx = idx[np.argsort(p[idx])[::-1][:count]]
    return f[idx]


class Vibration(Effect):
    """Lightly damped mode: the second-order stage wn^2 / (s^2 + 2 zeta wn s + wn^2)
    (docs/models.md s.4) added, or re-fitted when the model has one.  Written into the
    ``shaper`` section (the input shaper is designed for it)."""

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "vibration"
    stage = "vibration"
    summary = "ringing: a lightly damped mode"

    def nominal(self, x, rec):
        return rec.predictor.dynamics(x)

    def available(self, rec):
        if 0.45 / rec.sample_period <= 20.0 / rec.duration:
            return "record too short or sampled too slowly for a mode"
        return None

    def apply(self, x, params, rec):
        return second_order_response(
            x, float(params["wn"]), float(params["zeta"]), rec.sample_period
        )

    def n_params(self, params):
        return 2

    def fit(self, x, tail, rec):
        fs = 1.0 / rec.sample_period
        f_lo = max(20.0 / rec.duration, 1e-3)
        f_hi = 0.45 * fs
        best = (np.inf, None)
        # a grid fine enough (4 % in frequency) that a short ring-down, which dephases
        # within a few cycles at a wrong frequency, still starts near its minimum
        n_f = int(np.ceil(np.log(f_hi / f_lo) / np.log(1.04))) + 1
        for f in np.concatenate([np.geomspace(f_lo, f_hi, n_f), _spectral_peaks(rec, x, f_lo)]):
            for z in (0.01, 0.03, 0.1, MAX_MODE_DAMPING):
                p = {"wn": 2 * np.pi * f, "zeta": z}
                e = _sse(tail(self.apply(x, p, rec)), rec)
                if e < best[0]:
                    best = (e, p)
        p0 = best[1]
        if p0 is None:
            return None
        w_lo, w_hi = np.log(2 * np.pi * f_lo), np.log(2 * np.pi * f_hi)
        # residuals in units of the grid optimum's RMS: in metres (~1e-6) the gradient is
        # below least_squares' absolute gtol at once, and the grid point was returned as is
        scale = float(np.sqrt(best[0] / max(1, rec.y.size))) or 1.0

        def res(q: np.ndarray) -> np.ndarray:
            p = {"wn": float(np.exp(q[0])), "zeta": float(q[1])}
            return rec.centred(rec.y - tail(self.apply(x, p, rec))) / scale

        q0 = np.array([np.log(p0["wn"]), p0["zeta"]])
        try:
            sol = optimize.least_squares(
                res,
                q0,
                bounds=([w_lo, 1e-4], [w_hi, MAX_MODE_DAMPING]),
                x_scale=[0.1, 0.05],
                max_nfev=60,
            )
            q = sol.x
        except ValueError:
            q = q0
        return {"wn": float(np.exp(q[0])), "zeta": float(q[1])}

    def write(self, model, params, rec):
        old = model.get("shaper", {})
        shaper = {"type": str(old.get("type", "zvd")), "wn": params["wn"], "zeta": params["zeta"]}
        try:
            shaper_from_params(shaper)
        except ValueError:
            return super().write(model, params, rec)
        model["shaper"] = shaper
        return "shaper"


class RateDependence(Effect):
    """Lag that grows with the input rate, no resonance: a first-order stage
    G(z) = (1 - p) / (1 - p z^-1), p = exp(-2 pi fc Ts), after the static model: the
    rate-dependent PI y = G[P[x]] of the bimorph paper (docs/models.md s.2).  Written as the
    ``hysteresis`` section of type ``rate_dependent_pi`` (whose inverse the hysteresis
    stage runs) when the model's hysteresis is a plain PI."""

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "rate_dependence"
    stage = "rate_dependence"
    summary = "loop or lag growing with input rate"

    @staticmethod
    def coefficients(cutoff_hz: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
        p = float(np.exp(-2 * np.pi * cutoff_hz * ts))
        return np.array([1.0 - p]), np.array([1.0, -p])

    def apply(self, x, params, rec):
        b, a = self.coefficients(float(params["cutoff_hz"]), rec.sample_period)
        x0 = x[0]
        return lfilter(b, a, x - x0) + x0

    def n_params(self, params):
        return 1

    def fit(self, x, tail, rec):
        fs = 1.0 / rec.sample_period
        lo, hi = np.log(max(1e-3, fs / 5000.0)), np.log(0.5 * fs)

        def cost(q: float) -> float:
            return _sse(tail(self.apply(x, {"cutoff_hz": float(np.exp(q))}, rec)), rec)

        grid = np.linspace(lo, hi, 30)
        costs = [cost(q) for q in grid]
        i = int(np.argmin(costs))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        sol = optimize.minimize_scalar(cost, bounds=(a, b), method="bounded")
        q = float(sol.x) if sol.fun < costs[i] else float(grid[i])
        return {"cutoff_hz": float(np.exp(q))}

    def write(self, model, params, rec):
        h = model.get("hysteresis")
        if h is None or h.get("type") != "pi":
            return super().write(model, params, rec)
        b, a = self.coefficients(float(params["cutoff_hz"]), rec.sample_period)
        model["hysteresis"] = {
            "type": "rate_dependent_pi",
            "pi": h,
            "linear": {
                "type": "transfer_function",
                "b": b.tolist(),
                "a": a.tolist(),
                "sample_period": rec.sample_period,
            },
            "max_zero_radius": 0.9,
        }
        model.setdefault(DIAGNOSED_KEY, {})[self.name] = dict(params)
        return "hysteresis"


class HysteresisAsymmetry(LinearEffect):
    """Rising and falling branches differ: a memoryless output map S after the static
    model's centrally symmetric loop (the idea of Kuhnen's modified PI, Kuhnen 2003;
    docs/models.md s.2 "Asymmetric loops"), to second order in its output s (m) about
    the rest s = 0:

        S(s) = s + k s + c q(s),   q(s) = s^2 interpolated linearly between knots, q(0) = 0,

    the knots ``knots_m`` at ``ASYMMETRY_SEGMENTS`` equal segments of the record's range
    of s and at 0 when the rest is outside it (q is exactly the map the inverse stage
    runs: a dead-zone superposition).  k s is a gain; k s + c s^2 with k = -c s_1 is a
    bend, zero at both ends 0 and s_1 of the range (the foreign plants' y + g b (s^2 - s),
    s = y / g; the project plant's y + c y^2 is a bend and a gain): a gain scales the
    whole loop, a bend leaves both ends where they were.  Two parameters, ``gain`` (k, 1) and
    ``quadratic_per_m`` (c, 1/m); ``static_gain`` is its one-parameter special case
    (c = 0), so a gain alone is named ``static_gain`` by the criterion.  Written as a
    ``modified_pi`` ``hysteresis`` section (its inverse is analytic) when S is monotone.
    """

    name = "hysteresis_asymmetry"
    stage = "hysteresis_asymmetry"
    summary = "rising and falling branches differ"

    def design(self, x, rec):
        lo, hi = float(np.min(x)), float(np.max(x))
        if not hi > lo:
            return None
        knots = np.linspace(lo, hi, ASYMMETRY_SEGMENTS + 1)
        if lo < 0.0 < hi:  # the rest inside a segment (a dead-zone map has no kink there)
            knots = knots[np.abs(knots) > 1e-9 * (hi - lo)]
        else:  # or a knot
            knots = np.unique(np.concatenate([[0.0], knots]))
        return {"knots_m": [float(k) for k in knots]}

    @staticmethod
    def bend(s: np.ndarray, knots_m) -> np.ndarray:
        """q(s) (m^2): s^2 interpolated linearly between the knots, q(0) = 0."""
        knots = np.asarray(knots_m, dtype=float)
        sq = knots * knots
        return piecewise_linear(s, knots, sq) - piecewise_linear(np.zeros(1), knots, sq)[0]

    def regressors(self, x, rec, meta):
        return [x, self.bend(x, meta["knots_m"])]

    def pack(self, meta, theta):
        return {"gain": float(theta[0]), "quadratic_per_m": float(theta[1]),
                "knots_m": list(meta["knots_m"])}  # fmt: skip

    def unpack(self, params):
        return np.array([float(params["gain"]), float(params["quadratic_per_m"])])

    def map(self, params: Mapping[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
        k, c = float(params["gain"]), float(params["quadratic_per_m"])

        def f(s: np.ndarray) -> np.ndarray:
            s = np.asarray(s, dtype=float)
            return (1.0 + k) * s + c * self.bend(s, params["knots_m"])

        return f

    def write(self, model, params, rec):
        from piezo_openloop.core.hysteresis import DeadZoneSuperposition

        h = model.get("hysteresis")
        new = self.map(params)
        kinks = np.asarray(params["knots_m"], dtype=float)
        kinks = kinks[kinks != 0]
        try:
            if h is not None and h.get("type") == "pi":
                dz = _dead_zone_from_kinks(new, kinks)
                DeadZoneSuperposition(dz["thresholds"], dz["weights"])
                model["hysteresis"] = {
                    "type": "modified_pi",
                    "pi": h,
                    "dead_zone": dz,
                    "offset": 0.0,
                }
                return "hysteresis"
            if h is not None and h.get("type") == "modified_pi" and not h.get("offset", 0.0):
                old = DeadZoneSuperposition.from_params(h["dead_zone"])
                kinks_v = old.inverse().evaluate(kinks)  # where S_old reaches each knot

                def composed(v: np.ndarray) -> np.ndarray:
                    return new(old.evaluate(v))

                all_k = np.concatenate([old.thresholds, kinks_v])
                dz = _dead_zone_from_kinks(composed, all_k[all_k != 0])
                DeadZoneSuperposition(dz["thresholds"], dz["weights"])
                model["hysteresis"] = {**h, "dead_zone": dz}
                return "hysteresis"
        except ValueError:
            pass  # not monotone: the inverse would not exist
        return super().write(model, params, rec)


class StaticGain(LinearEffect):
    """Gain error: the static model output scaled by k (one parameter).  Written by
    scaling the ``hysteresis`` model and ``static_gain_m_per_v``."""

    name = "static_gain"
    stage = "static_gain"
    summary = "displacement off by a constant factor"

    def regressors(self, x, rec, meta):
        return [x]

    def pack(self, meta, theta):
        return {"gain": float(1.0 + theta[0])}

    def unpack(self, params):
        return np.array([float(params["gain"]) - 1.0])

    def write(self, model, params, rec):
        k = float(params["gain"])
        if not k > 0:
            return super().write(model, params, rec)
        if "hysteresis" in model:
            model["hysteresis"] = scale_hysteresis(model["hysteresis"], k)
        if "static_gain_m_per_v" in model:
            model["static_gain_m_per_v"] = k * float(model["static_gain_m_per_v"])
        return "hysteresis" if "hysteresis" in model else "static_gain_m_per_v"


def _nominal_pi(model: Mapping[str, Any], x0: float) -> dict[str, Any] | None:
    """The model's PI part (thresholds V, weights m/V) as a ``pi`` tree, or None.

    ``pi``: itself; ``modified_pi``: its inner PI (the dead-zone map S stays after it);
    no hysteresis: the straight line ``static_gain_m_per_v`` as a one-operator PI.
    """
    h = model.get("hysteresis")
    if h is None:
        k = float(model["static_gain_m_per_v"])
        return {"type": "pi", "thresholds": [0.0], "weights": [k], "offset": 0.0,
                "initial_state": [x0]}  # fmt: skip
    if h.get("type") == "pi":
        return dict(h)
    if h.get("type") == "modified_pi":
        return dict(h["pi"])
    return None


def _pi_plus(pi: Mapping[str, Any], thresholds, weights, x0: float) -> dict[str, Any]:
    """PI tree of P + dP, dP the play operators ``thresholds`` (V) with ``weights``
    (m/V) from state x0 (V): PI models with the same input add operator by operator."""
    r_old = [float(r) for r in pi["thresholds"]]
    w_old = [float(w) for w in pi["weights"]]
    z_old = list(pi.get("initial_state") or [0.0] * len(r_old))
    table = {r: [w, float(z)] for r, w, z in zip(r_old, w_old, z_old, strict=True)}
    for r, w in zip(thresholds, weights, strict=True):
        r = float(r)
        if r in table:
            table[r][0] += float(w)
        else:
            table[r] = [float(w), float(x0)]
    keys = sorted(table)
    return {
        **dict(pi),
        "thresholds": keys,
        "weights": [table[r][0] for r in keys],
        "initial_state": [table[r][1] for r in keys],
    }


class Hysteresis(Effect):
    """The loop shape differs from the model's (or the model has no loop): play
    operators dP added to the model's PI part, P -> P + dP (docs/models.md s.2), thresholds
    r_j = j/5 of the voltage excursion, j = 0..4 (j = 0 the linear operator), weights
    by Gauss-Newton (exact linear least squares for a plain PI; through the dead-zone
    map of a modified PI, y = S[(P + dP)[x]], Kuhnen 2003).  Explains a hysteresis of
    another family (Bouc-Wen, a PHS model) that the PI part fitted elsewhere bends
    differently; a pure gain error is ``static_gain`` (one parameter, so preferred by
    the criterion when that is all).  Written as the ``hysteresis`` section (same type,
    the inverse stage runs it) when the new PI keeps a monotone loading curve, else
    under ``diagnosed.hysteresis``."""

    name = "hysteresis"
    stage = "hysteresis"
    summary = "the loop's shape differs from the model's"

    def nominal(self, x, rec):
        return rec.predictor.static(x)

    def available(self, rec):
        if _nominal_pi(rec.predictor.params, 0.0) is None:
            return "the model's hysteresis type has no PI part to extend"
        return None

    def tree(self, params: Mapping[str, Any], rec: Record) -> dict[str, Any]:
        """The augmented ``hysteresis`` tree."""
        model = rec.predictor.params
        x0 = float(params["initial_state"])
        pi = _pi_plus(_nominal_pi(model, x0), params["thresholds"], params["weights"], x0)
        h = model.get("hysteresis")
        if h is not None and h.get("type") == "modified_pi":
            return {**dict(h), "pi": pi}
        return pi

    def apply(self, x, params, rec):
        return np.asarray(static_model({"hysteresis": self.tree(params, rec)}).process(x))

    def n_params(self, params):
        return len(params["weights"])

    def fit(self, x, tail, rec):
        span = float(np.max(np.abs(x - x[0])))
        if span <= 0:
            return None
        r = [span * j / 5.0 for j in range(5)]
        p = {"thresholds": r, "weights": [0.0] * len(r), "initial_state": float(x[0])}
        w = np.zeros(len(r))
        scale = max(abs(float(rec.predictor.static(np.array([x[0], x[0] + span]))[1]
                    - rec.predictor.static(np.array([x[0]]))[0])) / span, 1e-30)  # fmt: skip
        y_cur = tail(self.apply(x, p, rec))
        sse = _sse(y_cur, rec)
        for _ in range(HYSTERESIS_GN_STEPS):
            h = 1e-3 * scale
            cols = []
            for j in range(w.size):
                wj = w.copy()
                wj[j] += h
                cols.append((tail(self.apply(x, {**p, "weights": wj.tolist()}, rec)) - y_cur) / h)
            a = np.column_stack(cols)[rec.train]
            norm = np.sqrt(np.sum(a * a, axis=0))
            if np.any(norm == 0):
                return None
            # weights the record's path does not determine (plays that move together on a
            # staircase's few levels) get no step: a near-singular solve cancels huge ones
            step, *_ = np.linalg.lstsq(a / norm, (rec.y - y_cur)[rec.train], rcond=HYSTERESIS_RCOND)
            w_new = w + step / norm
            y_new = tail(self.apply(x, {**p, "weights": w_new.tolist()}, rec))
            sse_new = _sse(y_new, rec)
            if not sse_new < sse:
                break
            w, y_cur, sse = w_new, y_new, sse_new
        if not np.any(w):
            return None
        return {**p, "weights": w.tolist()}

    def write(self, model, params, rec):
        tree = self.tree(params, rec)
        pi = tree["pi"] if tree.get("type") == "modified_pi" else tree
        if np.all(np.cumsum(pi["weights"]) > 0):  # monotone loading curve: invertible
            from piezo_openloop.core.hysteresis import HysteresisCompensator

            try:  # and a state the inverse accepts (admissible: some input history has it)
                HysteresisCompensator.from_params(tree)
            except ValueError:
                return super().write(model, params, rec)
            model["hysteresis"] = tree
            return "hysteresis"
        return super().write(model, params, rec)


class ThermalDrift(LinearEffect):
    """Displacement that follows the temperature channel: y' = (1 + g dT) y + o dT,
    dT = T - T(0) (the plant's thermal law).  No compensator stage reads a temperature:
    written under ``diagnosed.thermal_drift`` (reference_c degC, gain_per_k 1/K,
    offset_m_per_k m/K)."""

    beyond_static = True
    name = "thermal_drift"
    stage = "thermal_drift"
    summary = "follows the temperature channel"

    def available(self, rec):
        temp = rec.temperature
        if temp is None or not np.all(np.isfinite(temp)) or np.ptp(temp) <= 0:
            return "no varying temperature channel"
        return None

    def design(self, x, rec):
        return {"reference_c": float(rec.temperature[0])}

    def regressors(self, x, rec, meta):
        dt = rec.temperature - float(meta["reference_c"])
        return [x * dt, dt]

    def pack(self, meta, theta):
        return {**meta, "gain_per_k": float(theta[0]), "offset_m_per_k": float(theta[1])}

    def unpack(self, params):
        return np.array([float(params["gain_per_k"]), float(params["offset_m_per_k"])])


class TimeDelay(Effect):
    """The measurement lags the model by a pure delay tau >= 0 (s, fractional samples by
    linear interpolation).  Feedforward cannot undo a delay without preview of the
    reference: written under ``diagnosed.time_delay`` (delay_s)."""

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "time_delay"
    stage = "time_delay"
    summary = "the measurement lags the model"

    def apply(self, x, params, rec):
        tau = float(params["delay_s"])
        return np.interp(rec.t - tau, rec.t, x)

    def n_params(self, params):
        return 1

    def fit(self, x, tail, rec):
        max_d = int(min(200, max(1, x.size // 20)))
        ts = rec.sample_period

        def cost(d: float) -> float:
            return _sse(tail(self.apply(x, {"delay_s": d * ts}, rec)), rec)

        costs = [cost(float(d)) for d in range(max_d + 1)]
        i = int(np.argmin(costs))
        sol = optimize.minimize_scalar(cost, bounds=(max(i - 1, 0), i + 1), method="bounded")
        d = float(sol.x) if sol.fun < costs[i] else float(i)
        return {"delay_s": d * ts, "delay_samples": d}


class Saturation(Effect):
    """The drive voltage is clipped (amplifier limits) to [v_min, v_max] before the
    actuator.  The chain cannot exceed the limits; written under
    ``diagnosed.saturation`` (set the driver limits inside them)."""

    name = "saturation"
    stage = "saturation"
    summary = "displacement stops growing above (below) a voltage"

    def apply(self, x, params, rec):
        return np.clip(x, float(params["v_min"]), float(params["v_max"]))

    def n_params(self, params):
        lo, hi = float(np.min(params["_range"])), float(np.max(params["_range"]))
        return int(params["v_min"] > lo) + int(params["v_max"] < hi)

    def fit(self, x, tail, rec):
        lo, hi = float(np.min(x)), float(np.max(x))
        if hi <= lo:
            return None
        p = {"v_min": lo, "v_max": hi, "_range": [lo, hi]}
        base = _sse(tail(x), rec)
        for key, qs in (
            ("v_max", np.linspace(0.5, 0.995, 24)),
            ("v_min", np.linspace(0.005, 0.5, 24)),
        ):
            levels = np.quantile(x, qs)
            costs = [_sse(tail(self.apply(x, {**p, key: float(q)}, rec)), rec) for q in levels]
            i = int(np.argmin(costs))
            if not costs[i] < base:
                continue
            # refined between the neighbouring quantiles (the grid is coarse in volts)
            a, b = levels[max(i - 1, 0)], levels[min(i + 1, levels.size - 1)]
            best = (costs[i], float(levels[i]))
            if b > a:
                sol = optimize.minimize_scalar(
                    lambda q, key=key: _sse(tail(self.apply(x, {**p, key: float(q)}, rec)), rec),
                    bounds=(float(a), float(b)),
                    method="bounded",
                    options={"xatol": 1e-3 * (hi - lo)},
                )
                if sol.fun < best[0]:
                    best = (float(sol.fun), float(sol.x))
            p[key] = best[1]
            base = best[0]
        if self.n_params(p) == 0:
            return None
        return p

    def write(self, model, params, rec):
        clean = {"v_min": float(params["v_min"]), "v_max": float(params["v_max"])}
        model.setdefault(DIAGNOSED_KEY, {})[self.name] = clean
        return f"{DIAGNOSED_KEY}.{self.name}"


CATALOGUE: dict[str, Effect] = {
    e.name: e
    for e in (
        Creep(),
        Vibration(),
        RateDependence(),
        HysteresisAsymmetry(),
        ThermalDrift(),
        TimeDelay(),
        StaticGain(),
        Saturation(),
        Hysteresis(),
    )
}
EFFECT_NAMES = tuple(CATALOGUE)
