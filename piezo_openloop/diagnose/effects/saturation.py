"""``saturation``: the drive clipped (amplifier limits) before the actuator."""

from __future__ import annotations

import numpy as np
from scipy import optimize

from piezo_openloop.diagnose.effects.base import DIAGNOSED_KEY, Effect, _sse
from piezo_openloop.diagnose.evidence import saturation_signature


class Saturation(Effect):
    """The drive voltage is clipped (amplifier limits) to [v_min, v_max] before the
    actuator.  The chain cannot exceed the limits; written under
    ``diagnosed.saturation`` (set the driver limits inside them)."""

    name = "saturation"
    stage = "saturation"
    summary = "displacement stops growing above (below) a voltage"
    not_compensable = "the chain cannot drive beyond the amplifier's limits"
    action = (
        "set the actuator_driver limits (v_min, v_max) inside the fitted v_min..v_max, or "
        "keep the reference inside the stroke the amplifier reaches"
    )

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

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        if not params:
            return super().signature(t, v, r, y_hat, change, temperature, params, fs)
        return saturation_signature(v, r, y_hat, params)
