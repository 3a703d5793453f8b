"""Rate-dependent modified PI fitted over several records (no ROS import).

docs/models.md s.2 "Rate-dependent modified PI"::

    y = G[ c + S[P[x]] ],   S[v] = v + sum_j q_j max(v - s_j, 0)

P a PI (cumulative weights W_i >= min slope), S Kuhnen's dead-zone output map with
one-sided dead zones only (levels s_j > 0 inside the range P covers, its cumulative slopes
1 + q_1 + ... + q_j >= ``MIN_DEAD_ZONE_SLOPE``), G the fixed unit-gain lag of the
rate-dependent PI (:func:`~piezo_openloop.identify.hysteresis_fit.lag_filter`).  S bends
the rising and the falling branch differently (a PI's branches are point-symmetric
copies of its loading curve), G lags the loop as the rate-dependent PI does.

For a fixed S-input u0 = P_prev[x] the model is linear in W, q and c, so each pass is one
bounded least-squares problem over every record, the regressors passed through G; u0 is
then updated from the new P and the problem solved again (``PASSES`` times, starting from
the rate-dependent PI's P).  The levels s_j are the quantiles j / (m + 1) of u0 over the
records.  The model is rebuilt from the final weights and scored on the simulated output.

Units: x V, y m; ``sample_period`` s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.hysteresis import (
    DeadZoneSuperposition,
    ModifiedPrandtlIshlinskii,
    PrandtlIshlinskii,
    RateDependentPI,
)
from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.identify.hysteresis_fit import (
    _check_records,
    _cumulative_columns,
    _min_slope,
    _rest_columns,
    _settled_filter,
    _solve,
    _start,
    fit_rate_dependent_pi_records,
    lag_filter,
    records_fit_percent,
)

Record = tuple[np.ndarray, np.ndarray]

PASSES = 3
MIN_DEAD_ZONE_SLOPE = 0.05  # S's slope on every segment, relative to its linear part


def fit_rate_dependent_modified_pi_records(
    records: Sequence[Record],
    thresholds: Sequence[float] | np.ndarray,
    sample_period: float,
    delay: int,
    pole: float,
    n_dead_zones: int = 3,
    rest: float | None = None,
    cache: dict | None = None,
) -> tuple[RateDependentPI, float]:
    """G[c + S[P[x]]] (module docstring) fitted to all ``records``; (model, fit %).

    ``thresholds`` of P (V), G = ``lag_filter(delay, pole)`` at ``sample_period`` (s),
    ``n_dead_zones`` >= 1 levels of S, each record from ``rest`` (V; None: its first
    sample).  ``cache`` as :func:`fit_rate_dependent_pi_records`.
    """
    recs = _check_records(records)
    if int(n_dead_zones) != n_dead_zones or n_dead_zones < 1:
        raise ValueError(f"n_dead_zones: must be an integer >= 1, got {n_dead_zones!r}")
    r = np.asarray(thresholds, dtype=float)
    first, _ = fit_rate_dependent_pi_records(
        recs, r, sample_period, delay, pole, rest=rest, cache=cache
    )
    b, a = lag_filter(delay, pole)
    plain = [_cumulative_columns(x, r, rest) for x, _ in recs]
    w_cum = np.cumsum(first.pi.weights)  # cumulative weights W_i of the first P
    lower_w = np.full(r.size, _min_slope(recs))
    m = int(n_dead_zones)
    for _ in range(PASSES):
        u0 = [w_cum @ c for c in plain]  # P without its offset, per record
        u_all = np.concatenate(u0)
        v_min = float(np.min(u_all))
        levels = np.quantile(u_all - v_min, np.arange(1, m + 1) / (m + 1))
        if np.any(np.diff(levels) <= 0) or levels[0] <= 0:
            raise ValueError("the PI output covers too small a range for the dead zones")
        blocks, rhs = [], []
        for c, u, (x, y) in zip(plain, u0, recs, strict=True):
            v = u - v_min
            d = np.array([np.maximum(v - s, 0.0) for s in levels])
            d_cols = d - np.vstack([d[1:], np.zeros((1, v.size))])  # cumulative slopes
            rest_c = _rest_columns(r.size, _start(x, rest))
            v_rest = float(w_cum @ rest_c) - v_min
            d_rest = np.maximum(v_rest - levels, 0.0)
            d_rest_cols = d_rest - np.append(d_rest[1:], 0.0)
            blocks.append(
                np.vstack(
                    [
                        _settled_filter(b, a, c, rest_c),
                        _settled_filter(b, a, d_cols, d_rest_cols),
                        np.ones(x.size),
                    ]
                )
            )
            # S's linear part (slope 1) is in P; the q_j = sigma_j - sigma_{j-1} with
            # sigma_0 = 1 leave -d_1 on the right-hand side
            rhs.append(y + _settled_filter(b, a, d[:1], d_rest[:1])[0])
        lower = np.concatenate([lower_w, np.full(m, MIN_DEAD_ZONE_SLOPE), [-np.inf]])
        p = _solve(np.hstack(blocks), np.concatenate(rhs), lower)
        w_cum = np.maximum(p[: r.size], lower_w)
        sigma = np.maximum(p[r.size : r.size + m], MIN_DEAD_ZONE_SLOPE)
        offset = float(p[-1]) + v_min  # y = G[S[v]] + v_min + c: v = P[x] - v_min
    x0 = _start(recs[0][0], rest)
    weights = np.diff(w_cum, prepend=0.0)
    pi = PrandtlIshlinskii(r, weights, offset=-v_min, initial_state=np.full(r.size, x0))
    q = np.diff(np.concatenate([[1.0], sigma]))
    dz = DeadZoneSuperposition(np.concatenate([[0.0], levels]), np.concatenate([[1.0], q]))
    model = RateDependentPI(
        ModifiedPrandtlIshlinskii(pi, dz, offset),
        DiscreteTransferFunction(b, a, float(sample_period)),
        settled=True,
    )
    return model, records_fit_percent(model, recs)


__all__ = ["MIN_DEAD_ZONE_SLOPE", "fit_rate_dependent_modified_pi_records"]
