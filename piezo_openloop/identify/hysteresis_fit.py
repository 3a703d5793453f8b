"""Hysteresis fits over several records, each from its own rest state (no ROS import).

docs/models.md s.2: the PI weights solve one linear least-squares problem in the operator
outputs.  :func:`~piezo_openloop.core.hysteresis.identify_pi` and
:func:`~piezo_openloop.core.hysteresis.identify_modified_pi` take one record, whose play
states carry from the first sample to the last.  Separate identification runs (the
30/60/90 V triangles of the bimorph paper, each recorded from rest) must not be joined
that way: the end state of one run is not the start state of the next, and the joined
record shows a loop the actuator never made.  Here each record gets its own play
operator matrix, started from the demagnetised state at its first input sample, and the
rows of all records are stacked into one bounded problem (same parametrisation as the
core fits: cumulative weights W_i >= ``min_slope``; for the modified PI, Kuhnen's
equation-error form P[x] + c = S^-1[y - y_c] with cumulative dead-zone slopes bounded).
With a single record the result equals the core fit.

Units: x in V, y in m (any consistent pair works).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import lsq_linear
from scipy.signal import lfilter, lfilter_zi

from piezo_openloop.core.hysteresis import (
    DeadZoneSuperposition,
    ModifiedPrandtlIshlinskii,
    PrandtlIshlinskii,
    RateDependentPI,
    ShapedPrandtlIshlinskii,
    play_operator_matrix,
)
from piezo_openloop.core.linear import DiscreteTransferFunction
from piezo_openloop.core.metrics import fit_percent

Record = tuple[np.ndarray, np.ndarray]


def _check_records(records: Sequence[Record]) -> list[Record]:
    if len(records) == 0:
        raise ValueError("records: need at least one (x, y) record")
    out = []
    for i, (x, y) in enumerate(records):
        xs = np.asarray(x, dtype=float)
        ys = np.asarray(y, dtype=float)
        if xs.ndim != 1 or xs.shape != ys.shape or xs.size < 2:
            raise ValueError(f"records[{i}]: x and y must be 1-D, of equal length >= 2")
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
            raise ValueError(f"records[{i}]: x and y must be finite")
        out.append((xs, ys))
    return out


def _start(x: np.ndarray, rest: float | None) -> float:
    """Play state at the start of a record: ``rest`` (V, the actuator at rest at that
    voltage before the record) or, for None, x[0] (demagnetised at the first sample)."""
    return float(x[0]) if rest is None else float(rest)


def _cumulative_columns(x: np.ndarray, r: np.ndarray, rest: float | None = None) -> np.ndarray:
    """Regressors of the cumulative weights W_i: z_i - z_{i+1} (z_{n+1} = 0), shape (n, N).

    The play states start at :func:`_start` (x[0] unless ``rest`` is given); z_0 = x.
    """
    z = play_operator_matrix(x, r, _start(x, rest))
    z[0] = x
    return z - np.vstack([z[1:], np.zeros((1, x.size))])


def _solve(
    columns: np.ndarray, rhs: np.ndarray, lower: np.ndarray, ridge: float = 0.0
) -> np.ndarray:
    """Bounded least squares on norm-scaled columns; ``ridge`` adds ridge * |p_scaled|^2
    relative to |rhs|^2 / rows (0: none), which pins columns the data never excites."""
    scale = np.linalg.norm(columns, axis=1)
    scale[scale == 0] = 1.0
    a = (columns / scale[:, None]).T
    b = rhs
    if ridge > 0:
        lam = np.sqrt(ridge) * float(np.linalg.norm(rhs)) / np.sqrt(rhs.size)
        a = np.vstack([a, lam * np.eye(a.shape[1])])
        b = np.concatenate([rhs, np.zeros(a.shape[1])])
    sol = lsq_linear(a, b, bounds=(lower * scale, np.inf))
    return sol.x / scale


def simulate_records(model, records: Sequence[Record]) -> list[np.ndarray]:
    """Model output per record, each from the model's initial state (unit of y)."""
    out = []
    for x, _ in records:
        model.reset()
        out.append(model.process(x))
    model.reset()
    return out


def records_fit_percent(model, records: Sequence[Record]) -> float:
    """fit % (docs/models.md s.6) of ``model`` over all records, each simulated from rest."""
    y = np.concatenate([r[1] for r in records])
    return fit_percent(y, np.concatenate(simulate_records(model, records)))


def _min_slope(records: Sequence[Record]) -> float:
    x = np.concatenate([r[0] for r in records])
    y = np.concatenate([r[1] for r in records])
    span = float(np.ptp(x))
    if span == 0:
        raise ValueError("x is constant: nothing to identify")
    return 1e-3 * float(np.ptp(y)) / span


def fit_pi_records(
    records: Sequence[Record],
    thresholds: Sequence[float] | np.ndarray,
    rest: float | None = None,
) -> tuple[PrandtlIshlinskii, float]:
    """PI model V -> m (with offset) fitted to all ``records`` at once; (model, fit %).

    Each record (x V, y m) starts from the demagnetised state at its first sample (or,
    with ``rest`` (V), from the actuator at rest at that voltage); the model returned
    starts from that state of the first record.  Bounds and offset as
    :func:`piezo_openloop.core.hysteresis.identify_pi`.
    """
    recs = _check_records(records)
    r = np.asarray(thresholds, dtype=float)
    PrandtlIshlinskii(r, np.ones_like(r))  # validates the thresholds
    lower = np.append(np.full(r.size, _min_slope(recs)), -np.inf)
    cols = np.hstack(
        [np.vstack([_cumulative_columns(x, r, rest), np.ones(x.size)]) for x, _ in recs]
    )
    rhs = np.concatenate([y for _, y in recs])
    model = _pi_from_cumulative(r, _solve(cols, rhs, lower), _start(recs[0][0], rest))
    return model, records_fit_percent(model, recs)


def _pi_from_cumulative(r: np.ndarray, p: np.ndarray, x0: float) -> PrandtlIshlinskii:
    """The PI of a cumulative-column solution ``p`` (cumulative weights, then the
    offset), its operators at rest at ``x0`` (V)."""
    return PrandtlIshlinskii(
        r,
        np.diff(p[: r.size], prepend=0.0),
        offset=float(p[r.size]),
        initial_state=np.full(r.size, x0),
    )


def fit_modified_pi_records(
    records: Sequence[Record],
    thresholds: Sequence[float] | np.ndarray,
    n_dead_zones: int = 3,
    min_dead_zone_slope: float = 1e-2,
    rest: float | None = None,
) -> tuple[ModifiedPrandtlIshlinskii, float]:
    """Kuhnen's modified PI y = y_c + S[P[x]] fitted to all ``records``; (model, fit %).

    Same problem as :func:`piezo_openloop.core.hysteresis.identify_modified_pi` (dead-zone
    thresholds of S^-1 equally spaced inside the half range of y about its mid-range
    y_c, ``n_dead_zones`` per side), with the PI rows of each record from its own rest
    state.  Units: x V, y m.
    """
    recs = _check_records(records)
    if int(n_dead_zones) != n_dead_zones or n_dead_zones < 0:
        raise ValueError(f"n_dead_zones: must be an integer >= 0, got {n_dead_zones!r}")
    r = np.asarray(thresholds, dtype=float)
    PrandtlIshlinskii(r, np.ones_like(r))
    y_all = np.concatenate([y for _, y in recs])
    y_c = 0.5 * (float(np.max(y_all)) + float(np.min(y_all)))
    half = 0.5 * float(np.ptp(y_all))
    if half == 0:
        raise ValueError("y is constant: nothing to identify")
    h = np.arange(1, int(n_dead_zones) + 1) * (half / (n_dead_zones + 1))
    u = y_all - y_c
    pi_cols = np.hstack(
        [np.vstack([_cumulative_columns(x, r, rest), np.ones(x.size)]) for x, _ in recs]
    )
    cols = [pi_cols]
    lower = [np.full(r.size, _min_slope(recs)), np.array([-np.inf])]
    rhs = u.copy()
    for side in (h, -h):
        if side.size == 0:
            continue
        d = np.array([np.maximum(u - s, 0.0) if s > 0 else np.minimum(u - s, 0.0) for s in side])
        cols.append(-(d - np.vstack([d[1:], np.zeros((1, u.size))])))
        lower.append(np.full(side.size, float(min_dead_zone_slope)))
        rhs = rhs - d[0]
    p = _solve(np.vstack(cols), rhs, np.concatenate(lower))
    n_r = r.size
    q_pos = p[n_r + 1 : n_r + 1 + h.size]
    q_neg = p[n_r + 1 + h.size :]
    x0 = _start(recs[0][0], rest)
    pi = PrandtlIshlinskii(
        r, np.diff(p[:n_r], prepend=0.0), offset=float(p[n_r]), initial_state=np.full(n_r, x0)
    )
    h_inv = np.concatenate([-h[::-1], [0.0], h])
    s_inv = np.concatenate([np.diff(q_neg, prepend=1.0)[::-1], [1.0], np.diff(q_pos, prepend=1.0)])
    model = ModifiedPrandtlIshlinskii(pi, DeadZoneSuperposition(h_inv, s_inv).inverse(), y_c)
    return model, records_fit_percent(model, recs)


def _segment_columns(z: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Regressors of the segment slopes of one shape function, shape (K - 1, N).

    Column j is the length of segment j that z has covered beyond knot j (clipped to the
    segment); the first segment extends below the first knot, the last above the last.
    """
    n_seg = knots.size - 1
    cols = np.empty((n_seg, z.size))
    for j in range(n_seg):
        lo = -np.inf if j == 0 else 0.0
        hi = np.inf if j == n_seg - 1 else knots[j + 1] - knots[j]
        cols[j] = np.clip(z - knots[j], lo, hi)
    return cols


def fit_shaped_pi_records(
    records: Sequence[Record],
    thresholds: Sequence[float] | np.ndarray,
    n_knots: int = 10,
    ridge: float = 1e-8,
    rest: float | None = None,
) -> tuple[ShapedPrandtlIshlinskii, float]:
    """Shaped PI y = offset + sum_i G_i(z_i) fitted to all ``records``; (model, fit %).

    Each record (x V, y m) starts from the demagnetised state at its first sample.  The
    ``n_knots`` knots of G_i are spaced evenly over the range its play output z_i covers
    in the records; the slopes solve one bounded least-squares problem (operator 0's
    >= 1e-3 ptp(y)/ptp(x), the others >= 0) with a tiny ``ridge`` for segments no record
    reaches.  The model returned starts from the demagnetised state at the first
    record's x[0] (or at ``rest``, V, as :func:`fit_pi_records`).
    """
    recs = _check_records(records)
    if int(n_knots) != n_knots or n_knots < 2:
        raise ValueError(f"n_knots: must be an integer >= 2, got {n_knots!r}")
    r = np.asarray(thresholds, dtype=float)
    PrandtlIshlinskii(r, np.ones_like(r))  # validates the thresholds
    zs = [play_operator_matrix(x, r, _start(x, rest)) for x, _ in recs]
    span = float(np.ptp(np.concatenate([x for x, _ in recs])))
    knots = np.empty((r.size, int(n_knots)))
    for i in range(r.size):
        zi = np.concatenate([z[i] for z in zs])
        lo, hi = float(np.min(zi)), float(np.max(zi))
        hi = max(hi, lo + 1e-3 * span)
        knots[i] = np.linspace(lo, hi, int(n_knots))
    cols = np.hstack(
        [
            np.vstack(
                [*(_segment_columns(z[i], knots[i]) for i in range(r.size)), np.ones(z.shape[1])]
            )
            for z in zs
        ]
    )
    rhs = np.concatenate([y for _, y in recs])
    n_seg = int(n_knots) - 1
    lower = np.zeros(r.size * n_seg + 1)
    lower[:n_seg] = _min_slope(recs)
    lower[-1] = -np.inf
    p = _solve(cols, rhs, lower, ridge)
    x0 = _start(recs[0][0], rest)
    model = ShapedPrandtlIshlinskii(
        r,
        knots,
        np.maximum(p[:-1], lower[:-1]).reshape(r.size, n_seg),
        offset=float(p[-1]),
        initial_state=np.full(r.size, x0),
    )
    return model, records_fit_percent(model, recs)


def lag_filter(delay: int, pole: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of G(z) = z^-delay (1 - pole) / (1 - pole z^-1): unit DC gain, ``delay``
    samples of dead time and one real pole (0 <= pole < 1; 0: a pure delay)."""
    if int(delay) != delay or delay < 0:
        raise ValueError(f"delay: must be an integer >= 0 (samples), got {delay!r}")
    if not 0.0 <= pole < 1.0:
        raise ValueError(f"pole: must be in [0, 1), got {pole!r}")
    b = np.concatenate([np.zeros(int(delay)), [1.0 - pole]])
    return b, np.array([1.0, -float(pole)])


def _settled_filter(
    b: np.ndarray, a: np.ndarray, rows: np.ndarray, before: np.ndarray
) -> np.ndarray:
    """G applied along each row, started in the equilibrium for ``before`` (one value per
    row: the row's value in the state before its first sample)."""
    n = max(b.size, a.size)
    bp, ap = np.pad(b, (0, n - b.size)), np.pad(a, (0, n - a.size))
    if n == 1:
        return bp[0] * rows
    zi = lfilter_zi(bp, ap)
    return lfilter(bp, ap, rows, axis=-1, zi=zi[None, :] * before[:, None])[0]


def _rest_columns(n: int, x_start: float) -> np.ndarray:
    """Cumulative-weight regressors in the start state (all z_i = x_start): 0 .. 0, x_start."""
    out = np.zeros(n)
    out[-1] = x_start
    return out


def fit_rate_dependent_pi_records(
    records: Sequence[Record],
    thresholds: Sequence[float] | np.ndarray,
    sample_period: float,
    delay: int,
    pole: float,
    rest: float | None = None,
    cache: dict | None = None,
) -> tuple[RateDependentPI, float]:
    """Rate-dependent PI y = G[P[x]] (docs/models.md s.2 "Rate dependence") fitted jointly.

    G = :func:`lag_filter` (``delay`` samples, ``pole``) is fixed, so y is linear in the
    PI weights and offset: y = offset + sum_i W_i G[z_i - z_{i+1}] with G started at
    rest; one bounded least-squares problem as :func:`fit_pi_records` on the filtered
    regressors (no ARX bias from fitting P first).  ``sample_period`` Ts (s).  The model
    returned is ``settled`` (G starts in the equilibrium of P's rest output).
    ``cache``: optional dict kept by the caller across calls on the same records, which
    reuses the play regressors of equal thresholds (a search over delay and pole).
    """
    recs = _check_records(records)
    r = np.asarray(thresholds, dtype=float)
    PrandtlIshlinskii(r, np.ones_like(r))
    b, a = lag_filter(delay, pole)
    lower = np.append(np.full(r.size, _min_slope(recs)), -np.inf)
    key = (r.tobytes(), rest, tuple(x.size for x, _ in recs))
    plain = cache.get(key) if cache is not None else None
    if plain is None:
        plain = [_cumulative_columns(x, r, rest) for x, _ in recs]
        if cache is not None:
            cache[key] = plain
    cols = np.hstack(
        [
            np.vstack(
                [_settled_filter(b, a, c, _rest_columns(r.size, _start(x, rest))), np.ones(x.size)]
            )
            for c, (x, _) in zip(plain, recs, strict=True)
        ]
    )
    rhs = np.concatenate([y for _, y in recs])
    pi = _pi_from_cumulative(r, _solve(cols, rhs, lower), _start(recs[0][0], rest))
    linear = DiscreteTransferFunction(b, a, float(sample_period))
    model = RateDependentPI(pi, linear, settled=True)
    return model, records_fit_percent(model, recs)
