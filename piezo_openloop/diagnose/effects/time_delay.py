"""``time_delay``: the measurement lags the model by a pure delay."""

from __future__ import annotations

import numpy as np
from scipy import optimize

from piezo_openloop.diagnose.effects.base import Effect, _sse
from piezo_openloop.diagnose.evidence import lag_signature


class TimeDelay(Effect):
    """The measurement lags the model by a pure delay tau >= 0 (s, fractional samples by
    linear interpolation).  Feedforward cannot undo a delay without preview of the
    reference: written under ``diagnosed.time_delay`` (delay_s)."""

    local = True  # judged within event units (Record.centred)
    beyond_static = True
    name = "time_delay"
    stage = "time_delay"
    summary = "the measurement lags the model"
    not_compensable = "a feedforward chain cannot undo a delay without preview of the reference"
    action = (
        "measure the delay from drive to sensor (a step with both channels time-stamped by "
        "one clock) and give the chain the reference delay_s earlier (preview), or correct "
        "the sensor's time stamps"
    )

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

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        return lag_signature(r, y_hat)
