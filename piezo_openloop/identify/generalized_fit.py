"""The generalized PI in the joint fit (issue 23 item 2; no ROS import): its envelopes
from the hysteresis records, its regressors (linear in the shape slopes) and its model.

:class:`~piezo_openloop.core.hysteresis.generalized.GeneralizedPrandtlIshlinskii` is
linear in its shape slopes once the envelopes (the range [lo, hi], the curvatures c_u,
c_d and the shape knots) are fixed.  They are chosen here, before the joint least
squares, as the Bouc-Wen shape is: on the hysteresis records alone (thinned to
``SHAPE_SAMPLES`` samples), by the residual of a bounded least-squares fit of the slopes
(operator 0's >= min_slope, the others' >= 0), Kelvin-Voigt creep gains (>= 0, of the
voltage from rest, ``SEARCH_CREEP_TAUS`` time constants from 50 ms to a third of the
longest record: only there so that creep does not pass for a curvature) and one free
offset per record, over a grid of (c_u, c_d) (``COARSE``), then finer grids about the
best (``FINE``).  The knots of each shape are spread evenly over the range its
operator's output covers on the records (as the shaped PI's).  The joint fit then solves
the slopes with creep and the linear dynamics (:mod:`.joint`).

Units: x V, y m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.hysteresis.generalized import GeneralizedPrandtlIshlinskii
from piezo_openloop.identify.hysteresis_fit import _segment_columns

SHAPE_SAMPLES = 6_000
COARSE = np.array([-0.5, -0.25, 0.0, 0.25, 0.5])  # curvature grid (each of c_u, c_d)
FINE = (0.1, 0.05)  # then +-0.1, then +-0.05 about the best so far
SEARCH_CREEP_TAUS = 4  # Kelvin-Voigt time constants of the search's creep (50 ms .. T/3)


@dataclass(frozen=True)
class Envelopes:
    """The envelope range (V), the curvatures (c_u rising, c_d falling) and the shape
    knots (n + 1, K) (V) over the range each operator's output covers."""

    lo: float
    hi: float
    c_u: float
    c_d: float
    knots: np.ndarray

    @property
    def n_knots(self) -> int:
        return int(self.knots.shape[1])


def _flat(r: np.ndarray, lo: float, hi: float, c_u: float, c_d: float, rest: float):
    """A generalized PI of these envelopes with linear shapes (for its operator outputs)."""
    k = np.column_stack([np.full(r.size, lo - 1.0), np.full(r.size, hi + 1.0)])
    return GeneralizedPrandtlIshlinskii(
        r, k, np.ones((r.size, 1)), (lo, hi), (c_u, c_d), initial_state=np.full(r.size, rest)
    )


def _outputs(x: np.ndarray, r: np.ndarray, lo, hi, c_u, c_d, rest: float) -> np.ndarray:
    """[x, z_1 .. z_n] of one record from rest at ``rest`` (V), shape (n + 1, len(x))."""
    return np.vstack([x[None, :], _flat(r, lo, hi, c_u, c_d, rest).operator_outputs(x)])


def make_envelopes(recs: Sequence[Any], r: np.ndarray, lo, hi, c_u, c_d, n_knots: int):
    """Envelopes with the knots spread evenly over each operator's output on ``recs``
    ((x, rest) pairs)."""
    zs = [_outputs(x, r, lo, hi, c_u, c_d, rest) for x, rest in recs]
    z_lo = np.min([z.min(axis=1) for z in zs], axis=0)
    z_hi = np.max([z.max(axis=1) for z in zs], axis=0)
    z_hi = np.maximum(z_hi, z_lo + 1e-3 * (hi - lo))
    knots = np.linspace(z_lo, z_hi, int(n_knots)).T
    return Envelopes(lo, hi, c_u, c_d, knots)


def feasible(r: np.ndarray, env: Envelopes) -> bool:
    """The operators are well defined (g_u - r_1 <= g_d + r_1, core docstring)."""
    if not (abs(env.c_u) < 1 and abs(env.c_d) < 1):
        return False
    return r.size < 2 or max(0.0, env.c_u - env.c_d) * (env.hi - env.lo) / 4 <= 2 * float(r[1])


def columns(x: np.ndarray, r: np.ndarray, env: Envelopes, rest: float) -> np.ndarray:
    """Regressors of the segment slopes, operator by operator, of one record from rest
    at ``rest`` (V), shape ((n + 1)(K - 1), len(x)): y = slopes @ columns + offset."""
    z = _outputs(x, r, env.lo, env.hi, env.c_u, env.c_d, rest)
    return np.vstack([_segment_columns(z[i], env.knots[i]) for i in range(r.size)])


def lower(n: int, n_knots: int, min_slope: float) -> np.ndarray:
    """Bounds of the slopes: operator 0's >= min_slope, the others' >= 0."""
    low = np.zeros(n * (n_knots - 1))
    low[: n_knots - 1] = min_slope
    return low


def model(
    p: np.ndarray, r: np.ndarray, env: Envelopes, rest: float
) -> GeneralizedPrandtlIshlinskii:
    """The model of the slopes ``p`` (bounds enforced against rounding), state at rest."""
    s = np.maximum(np.asarray(p, dtype=float), 0.0).reshape(r.size, -1)
    s[0] = np.maximum(s[0], 1e-300)
    return GeneralizedPrandtlIshlinskii(
        r, env.knots, s, (env.lo, env.hi), (env.c_u, env.c_d), initial_state=np.full(r.size, rest)
    )


def _rss(recs: Sequence[Any], r: np.ndarray, env: Envelopes, min_slope: float) -> float:
    from scipy.optimize import lsq_linear

    blocks, rhs = [], []
    for j, (x, y, rest, creep) in enumerate(recs):
        off = np.zeros((len(recs), x.size))
        off[j] = 1.0
        blocks.append(np.vstack([columns(x, r, env, rest), creep, off]))
        rhs.append(y)
    a = np.hstack(blocks)
    b = np.concatenate(rhs)
    scale = np.linalg.norm(a, axis=1)
    scale[scale == 0] = 1.0
    q, rr = np.linalg.qr((a / scale[:, None]).T, mode="reduced")
    n_creep = recs[0][3].shape[0]
    low = np.r_[
        lower(r.size, env.n_knots, min_slope), np.zeros(n_creep), np.full(len(recs), -np.inf)
    ]
    low = low * scale
    sol = lsq_linear(rr, q.T @ b, bounds=(low, np.inf), method="bvls")
    return float(np.sum((a.T @ (sol.x / scale) - b) ** 2))


def envelopes(records: Sequence[Any], r: np.ndarray, n_knots: int) -> Envelopes:
    """The envelopes of the generalized PI for thresholds ``r`` and ``n_knots`` knots
    per shape (module docstring); ``records``:
    :class:`~piezo_openloop.identify.joint_models.JointRecord`."""
    hyst = [rec for rec in records if rec.part == "hysteresis"] or list(records)
    x_all = np.concatenate([rec.x for rec in records])
    lo, hi = float(np.min(x_all)), float(np.max(x_all))
    if not hi > lo:
        raise ValueError("x is constant: nothing to identify")
    total = sum(rec.x.size for rec in hyst)
    step = max(1, math.ceil(total / SHAPE_SAMPLES))
    from piezo_openloop.identify.linear_fit import kelvin_voigt_states

    longest = max(rec.x.size * rec.ts for rec in hyst)
    taus = np.geomspace(0.05, max(0.1, longest / 3), SEARCH_CREEP_TAUS)
    recs = []
    for rec in hyst:
        u = rec.x - rec.rest
        creep = kelvin_voigt_states(u, taus, rec.ts) - u[0]
        recs.append((rec.x[::step], rec.y[::step], rec.rest, creep[:, ::step]))
    y_span = float(np.ptp(np.concatenate([y for _, y, _, _ in recs])))
    min_slope = 1e-3 * y_span / (hi - lo)
    scores: dict[tuple[float, float], float] = {}

    pairs = [(x, rest) for x, _, rest, _ in recs]

    def score(c_u: float, c_d: float) -> float:
        key = (round(c_u, 10), round(c_d, 10))
        if key not in scores:
            env = Envelopes(lo, hi, *key, np.zeros((r.size, 2)))
            if feasible(r, env):
                env = make_envelopes(pairs, r, lo, hi, *key, n_knots)
                scores[key] = _rss(recs, r, env, min_slope)
            else:
                scores[key] = math.inf
        return scores[key]

    best = min(((cu, cd) for cu in COARSE for cd in COARSE), key=lambda c: score(*c))
    for d in FINE:
        fine = [(best[0] + du, best[1] + dd) for du in (-d, 0.0, d) for dd in (-d, 0.0, d)]
        best = min(fine, key=lambda c: score(*c))
    if not math.isfinite(score(*best)):
        best = (0.0, 0.0)
    full = [(rec.x, rec.rest) for rec in records]
    return make_envelopes(full, r, lo, hi, round(best[0], 10), round(best[1], 10), n_knots)


__all__ = ["Envelopes", "columns", "envelopes", "feasible", "lower", "make_envelopes", "model"]
