"""``hysteresis``: the loop's shape differs from the model's (play operators added)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis import static_model
from piezo_openloop.diagnose.effects.base import Effect, Record, _sse

HYSTERESIS_GN_STEPS = 3  # Gauss-Newton steps of the hysteresis correction
HYSTERESIS_RCOND = 1e-8  # singular values below this x the largest: undetermined weights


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
    not_compensable = (
        "the corrected loading curve is not monotone (or its initial state not "
        "admissible), so the inverse stage cannot run it; its play weights are determined only "
        "along the record's path (a staircase: its few levels), and a monotone PI re-identified "
        "from it tracked worse (bimorph staircase: 2.8 -> 21 um RMS), so it is not written"
    )
    action = (
        "identify the hysteresis again on a record that covers the run's amplitudes and "
        "reversals (`identify --parts hysteresis` on triangles of decreasing amplitude), "
        "with another model class: `--option hysteresis_model=shaped_pi` (or bouc_wen "
        "for a loop without return-point memory)"
    )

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
