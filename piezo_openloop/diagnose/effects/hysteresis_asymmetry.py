"""``hysteresis_asymmetry``: rising and falling branches differ (a bend of the static output)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from piezo_openloop.diagnose.effects.base import LinearEffect

ASYMMETRY_SEGMENTS = 8  # linear pieces of the asymmetry's s^2 over the record's range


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
    not_compensable = "the corrected dead-zone map is not monotone, so it has no inverse"
    action = (
        "identify the hysteresis with an asymmetric model class: `identify --parts "
        "hysteresis --option hysteresis_model=modified_pi` (a dead-zone output map), or "
        "`--option hysteresis_model=shaped_pi` (rising and falling branches shaped apart), "
        "on a record that covers the run's range"
    )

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
