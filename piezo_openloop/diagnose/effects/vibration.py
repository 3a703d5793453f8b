"""``vibration``: a lightly damped mode, ringing after the edges of the drive."""

from __future__ import annotations

import numpy as np
from scipy import optimize

from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.diagnose.effects.base import Effect, Record, _sse
from piezo_openloop.diagnose.evidence import vibration_signature
from piezo_openloop.diagnose.predictor import second_order_response

# a lightly damped mode: a refined zeta beyond this is a well-damped low-pass, which
# mimics a lag or a delay of the output (phase 2 zeta omega / wn) rather than a ringing
MAX_MODE_DAMPING = 0.3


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

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        if not params:
            return super().signature(t, v, r, y_hat, change, temperature, params, fs)
        wn, zeta = float(params["wn"]), float(params["zeta"])
        return vibration_signature(v, r, y_hat, fs, wn / (2 * np.pi), zeta)
