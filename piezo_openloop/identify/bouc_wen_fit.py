"""Fit of the Bouc-Wen (Duhem-class) hysteresis model over several records (no ROS import).

Model: :class:`piezo_openloop.core.hysteresis.bouc_wen.BoucWenHysteresis`,
dw = dx (1 - b sgn(dx) w - g |w|), y = c . (1, x, w, x^2, x w, w^2).  Given (b, g) the
state w of every record follows from its input alone (each record from rest at its
first sample, or at ``rest`` V, with w = 0), and the output map is linear in c: one
least-squares problem.  So (b, g) are searched (variable projection): a coarse grid over
b (scaled by the input span) and g / b, then Nelder-Mead on (log b, atanh(g / b)) from
the best grid point, each evaluation solving for c.  Units: x V, y m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize

from piezo_openloop.core.hysteresis.bouc_wen import BoucWenHysteresis, basis, states
from piezo_openloop.core.metrics import fit_percent

Record = tuple[np.ndarray, np.ndarray]
B_SPAN_GRID = (0.1, 0.3, 1.0, 3.0, 10.0)  # b times the input span
G_RATIO_GRID = (-0.5, 0.0, 0.5, 0.95)  # g / b
MAX_STEP_SHARE = 0.005  # substep of the discretisation: this share of the input span


def _regressors(records, b, g, max_step, rest):
    mats = []
    for x, _ in records:
        x0 = float(x[0]) if rest is None else float(rest)
        mats.append(basis(x, states(x, b, g, max_step, x0)))
    return np.hstack(mats)


def fit_bouc_wen_records(
    records: Sequence[Record], rest: float | None = None, max_iter: int = 120
) -> tuple[BoucWenHysteresis, float]:
    """Bouc-Wen model V -> m fitted to all ``records`` at once; (model, fit %).

    ``rest``: V of the rest state before each record (None: its first sample).  The
    model returned starts from rest at the first record's start.
    """
    if not records:
        raise ValueError("records: need at least one (x, y) record")
    xs = np.concatenate([np.asarray(x, float) for x, _ in records])
    y = np.concatenate([np.asarray(v, float) for _, v in records])
    span = float(np.ptp(xs))
    if span == 0:
        raise ValueError("x is constant: nothing to identify")
    max_step = MAX_STEP_SHARE * span
    ys = float(np.std(y)) or 1.0

    def solve(p):
        b = math.exp(p[0])
        g = b * math.tanh(p[1])
        a = _regressors(records, b, g, max_step, rest)
        scale = np.linalg.norm(a, axis=1)
        scale[scale == 0] = 1.0
        c, *_ = np.linalg.lstsq((a / scale[:, None]).T, y, rcond=None)
        c = c / scale
        r = y - c @ a
        return float(r @ r) / (ys * ys * y.size), b, g, c

    best = None
    for bs in B_SPAN_GRID:
        for gr in G_RATIO_GRID:
            p = np.array([math.log(bs / span), math.atanh(gr)])
            cost = solve(p)[0]
            if best is None or cost < best[0]:
                best = (cost, p)
    res = minimize(
        lambda p: solve(p)[0],
        best[1],
        method="Nelder-Mead",
        options={"maxiter": int(max_iter), "xatol": 1e-4, "fatol": 1e-10},
    )
    p = res.x if res.fun <= best[0] else best[1]
    _, b, g, c = solve(p)
    x0 = float(records[0][0][0]) if rest is None else float(rest)
    lo, hi = float(np.min(xs)), float(np.max(xs))
    model = BoucWenHysteresis(b, g, c, x0, max_step, (lo - span, hi + span))
    y_hat = np.concatenate([_simulate(model, x, rest) for x, _ in records])
    return model, fit_percent(y, y_hat)


def _simulate(model: BoucWenHysteresis, x: np.ndarray, rest: float | None) -> np.ndarray:
    m = BoucWenHysteresis(
        model.b,
        model.g,
        model.c,
        float(x[0]) if rest is None else float(rest),
        model.max_step_v,
        model.x_range,
    )
    return m.process(x)
