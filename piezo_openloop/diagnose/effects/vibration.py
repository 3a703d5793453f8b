"""``vibration``: a lightly damped mode, ringing after the edges of the drive."""

from __future__ import annotations

import numpy as np
from scipy import optimize

from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.diagnose.effects.base import (
    DIAGNOSED_KEY,
    Effect,
    Record,
    _sse,
    event_gains,
)
from piezo_openloop.diagnose.evidence import vibration_signature
from piezo_openloop.diagnose.local import local_events
from piezo_openloop.diagnose.predictor import second_order_response

# a lightly damped mode: a refined zeta beyond this is a well-damped low-pass, which
# mimics a lag or a delay of the output (phase 2 zeta omega / wn) rather than a ringing
MAX_MODE_DAMPING = 0.3
MAX_MODE_DELAY_SAMPLES = 2.0  # the mode's latency (delay_s) at most this many samples
MIN_MODE_DELAY_SAMPLES = 0.05  # below this, no latency parameter
LOCAL_BAND = 0.15  # judged on the events: the mode within this fraction of a local peak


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
    (docs/models.md s.4) added, or re-fitted when the model has one; judged on the
    events' windows (:mod:`..local`), with a latency ``delay_s`` of up to
    MAX_MODE_DELAY_SAMPLES samples (a ZOH plant's response starts a sample after its
    drive; the parameter is dropped below MIN_MODE_DELAY_SAMPLES).
    Written into the ``shaper`` section (the input shaper is designed for wn, zeta)."""

    local = True  # judged within event units (Record.centred)
    event_local = True  # fitted and judged inside the events' windows (.local)
    beyond_static = True
    name = "vibration"
    stage = "vibration"
    summary = "ringing: a lightly damped mode"
    not_compensable = "the fitted mode gives no valid shaper"
    action = (
        "record a step response sampled at four times the mode frequency or more and "
        "identify the mode: `identify --parts dynamics` (the input shaper is designed for it)"
    )

    def nominal(self, x, rec):
        return rec.predictor.dynamics(x)

    def available(self, rec):
        if 0.45 / rec.sample_period <= 20.0 / rec.duration:
            return "record too short or sampled too slowly for a mode"
        return None

    def apply(self, x, params, rec):
        y = second_order_response(x, float(params["wn"]), float(params["zeta"]), rec.sample_period)
        delay = float(params.get("delay_s", 0.0))
        return np.interp(rec.t - delay, rec.t, y) if delay > 0 else y

    def n_params(self, params):
        return 3 if "delay_s" in params else 2

    def _frequencies(self, rec: Record, x: np.ndarray, f_lo: float, f_hi: float) -> np.ndarray:
        """The grid (Hz): 4 % steps and the residual's spectral peaks."""
        # a grid fine enough (4 % in frequency) that a short ring-down, which dephases
        # within a few cycles at a wrong frequency, still starts near its minimum
        n_f = int(np.ceil(np.log(f_hi / f_lo) / np.log(1.04))) + 1
        return np.concatenate([np.geomspace(f_lo, f_hi, n_f), _spectral_peaks(rec, x, f_lo)])

    @staticmethod
    def local_rings(rec: Record, x: np.ndarray, f_lo: float, f_hi: float) -> list[dict]:
        """The events after which the residual rings (:func:`..local.local_events`, with
        ``x`` as the prediction), their local peak in f_lo..f_hi (Hz)."""
        fs = 1.0 / rec.sample_period
        events = local_events(rec.t, rec.v, rec.y, x, fs)
        return [e for e in events if e["rings"] and f_lo <= e["peak_hz"] <= f_hi]

    def fit(self, x, tail, rec):
        fs = 1.0 / rec.sample_period
        f_lo = max(20.0 / rec.duration, 1e-3)
        f_hi = 0.45 * fs
        best = (np.inf, None)
        base = tail(self.nominal(x, rec))  # without the mode (a local fit's size is free)
        freqs, zetas = None, [0.01, 0.03, 0.1, MAX_MODE_DAMPING]
        rings = self.local_rings(rec, x, f_lo, f_hi) if rec.event_gain else []
        if rings:  # judged on the events: the frequency and decay from the events themselves
            peaks = np.array([e["peak_hz"] for e in rings])
            freqs = np.concatenate([f * np.linspace(0.9, 1.1, 11) for f in peaks])
            f_lo = max(f_lo, (1 - LOCAL_BAND) * float(peaks.min()))
            f_hi = min(f_hi, (1 + LOCAL_BAND) * float(peaks.max()))
            for e in rings:
                if np.isfinite(e["decay_s"]) and e["decay_s"] > 0:
                    zetas.append(1.0 / (e["decay_s"] * 2 * np.pi * e["peak_hz"]))
            zetas = [float(np.clip(z, 1e-3, MAX_MODE_DAMPING)) for z in zetas]
        else:
            freqs = self._frequencies(rec, x, f_lo, f_hi)
        # the mode's latency: 0 or 1 sample on the grid (a ZOH plant's response starts one
        # sample after the drive's; at a few samples per period that is a large phase)
        for f in freqs:
            for z in zetas:
                for d in (0.0, 1.0) if rec.event_gain else (0.0,):
                    p = {"wn": 2 * np.pi * f, "zeta": z, "delay_s": d * rec.sample_period}
                    e = _sse(tail(self.apply(x, p, rec)), rec, base)
                    if e < best[0]:
                        best = (e, p)
        p0 = best[1]
        if p0 is None:
            return None
        w_lo, w_hi = np.log(2 * np.pi * f_lo), np.log(2 * np.pi * f_hi)
        # residuals in units of the grid optimum's RMS: in metres (~1e-6) the gradient is
        # below least_squares' absolute gtol at once, and the grid point was returned as is
        scale = float(np.sqrt(best[0] / max(1, rec.y.size))) or 1.0
        ts = rec.sample_period

        # the latency only where the mode is judged on the events (its phase after a jump);
        # over a whole record a delayed mode is a delay of the output (time_delay)
        lat = bool(rec.event_gain)

        def res(q: np.ndarray) -> np.ndarray:
            p = {"wn": float(np.exp(q[0])), "zeta": float(q[1])}
            p["delay_s"] = float(q[2]) * ts if lat else 0.0
            y_hat = tail(self.apply(x, p, rec))
            if rec.event_gain:
                y_hat = event_gains(rec, base, y_hat)[0]
            return rec.centred(rec.y - y_hat) / scale

        q0 = np.array([np.log(p0["wn"]), p0["zeta"], p0["delay_s"] / ts][: 3 if lat else 2])
        lo, hi = [w_lo, 1e-4, 0.0], [w_hi, MAX_MODE_DAMPING, MAX_MODE_DELAY_SAMPLES]
        try:
            sol = optimize.least_squares(
                res,
                q0,
                bounds=(lo[: q0.size], hi[: q0.size]),
                x_scale=[0.1, 0.05, 0.2][: q0.size],
                max_nfev=60,
            )
            q = sol.x
        except ValueError:
            q = q0
        out = {"wn": float(np.exp(q[0])), "zeta": float(q[1])}
        if lat and q[2] >= MIN_MODE_DELAY_SAMPLES:
            out["delay_s"] = float(q[2]) * ts
        return out

    def write(self, model, params, rec):
        old = model.get("shaper", {})
        shaper = {"type": str(old.get("type", "zvd")), "wn": params["wn"], "zeta": params["zeta"]}
        try:
            shaper_from_params(shaper)
        except ValueError:
            return super().write(model, params, rec)
        model["shaper"] = shaper
        if float(params.get("delay_s", 0.0)) > 0:  # the latency: no stage needs it, the
            # forward prediction does (predictor.ModelPredictor reads it back)
            model.setdefault(DIAGNOSED_KEY, {})[self.name] = {"delay_s": float(params["delay_s"])}
        return "shaper"

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        if not params:
            return super().signature(t, v, r, y_hat, change, temperature, params, fs)
        wn, zeta = float(params["wn"]), float(params["zeta"])
        return vibration_signature(v, r, y_hat, fs, wn / (2 * np.pi), zeta)
