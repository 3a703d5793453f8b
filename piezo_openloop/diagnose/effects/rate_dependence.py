"""``rate_dependence``: a lag after the static model that grows with the input rate."""

from __future__ import annotations

import numpy as np
from scipy import optimize
from scipy.signal import lfilter

from piezo_openloop.diagnose.effects.base import DIAGNOSED_KEY, Effect, _sse
from piezo_openloop.diagnose.evidence import lag_signature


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
    not_compensable = "the inverse runs a rate-dependent model only over a plain PI"
    action = (
        "identify the hysteresis as a rate-dependent model: `identify --parts hysteresis "
        "--option hysteresis_model=rate_dependent_pi` on triangles at several rates"
    )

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

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        return lag_signature(r, y_hat)
