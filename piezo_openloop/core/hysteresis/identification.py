"""Identification of Prandtl-Ishlinskii models from a measured (x, y) record.

docs/models.md s.2 and s.6; bimorph paper section 2 (threshold partition, Fig. 6).

Constraint handling: the least-squares problem is reparametrised in the cumulative
weights W_i = w_0 + ... + w_i (w_0 = W_0, w_i = W_i - W_{i-1}), so "every W_i >= eps"
becomes simple bounds for :func:`scipy.optimize.lsq_linear`; the offset is unbounded.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from piezo_openloop.core.hysteresis.play import _as_1d, play_operator_matrix
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii
from piezo_openloop.core.metrics import fit_percent

ArrayLike = Sequence[float] | np.ndarray


def _check_xy(x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    xs = _as_1d(x, "x")
    ys = _as_1d(y, "y")
    if xs.shape != ys.shape:
        raise ValueError(f"x and y must have the same length, got {xs.size} and {ys.size}")
    if xs.size < 2 or not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
        raise ValueError("x and y must hold at least 2 finite samples")
    return xs, ys


def uniform_thresholds(x_max: float, n: int) -> np.ndarray:
    """n equally spaced thresholds r_i = i * x_max / n, i = 0..n-1 (unit of x).

    ``x_max`` is the largest input excursion from the zero (demagnetised) state, e.g. the
    peak voltage of the identification record.
    """
    if not np.isfinite(x_max) or x_max <= 0:
        raise ValueError(f"x_max must be finite and > 0, got {x_max!r}")
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return np.arange(int(n)) * (float(x_max) / int(n))


def extract_loading_curve(x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The initial loading curve of a record: samples from the start to the first peak.

    The segment ends at the largest x reached before x first falls by more than 0.1 % of
    its range (a reversal); returns (x, y) of that rising segment.
    """
    xs, ys = _check_xy(x, y)
    run_max = np.maximum.accumulate(xs)
    tol = 1e-3 * float(np.ptp(xs))
    drops = np.nonzero(xs < run_max - tol)[0]
    stop = drops[0] if drops.size else xs.size
    end = int(np.argmax(xs[:stop])) + 1
    if end < 2:
        raise ValueError("x: the record does not start with a rising (loading) segment")
    return xs[:end].copy(), ys[:end].copy()


def partition_thresholds(
    x_loading: ArrayLike, y_loading: ArrayLike, n: int, poly_degree: int = 3
) -> np.ndarray:
    """Threshold partition of the bimorph paper (docs/models.md s.2 steps 1-4).

    1. fit a polynomial p(x) of ``poly_degree`` to the initial loading curve;
    2. slope p'(x_k) at each sample (negative slopes clipped to 0) and running sum S;
    3. split the total slope sum into ``n`` equal parts;
    4. r_j = x where S reaches j/n of the total, j = 0..n-1, measured from x_loading[0].

    Returns n strictly increasing thresholds starting at 0 (unit of x).
    """
    xs, ys = _check_xy(x_loading, y_loading)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if int(poly_degree) != poly_degree or poly_degree < 1:
        raise ValueError(f"poly_degree must be an integer >= 1, got {poly_degree!r}")
    if xs.size <= poly_degree:
        raise ValueError(f"x_loading: need more than poly_degree={poly_degree} samples")
    order = np.argsort(xs, kind="stable")
    xs, ys = xs[order], ys[order]
    if xs[-1] <= xs[0]:
        raise ValueError("x_loading must span a positive range")
    poly = np.polynomial.Polynomial.fit(xs, ys, int(poly_degree))
    slopes = np.clip(poly.deriv()(xs), 0.0, None)
    running = np.cumsum(slopes)
    total = running[-1]
    if total <= 0:
        raise ValueError("y_loading does not increase with x_loading: no positive slope")
    targets = np.arange(int(n)) / int(n) * total
    idx = np.searchsorted(running, targets, side="left")
    r = xs[np.minimum(idx, xs.size - 1)] - xs[0]
    r[0] = 0.0
    if np.any(np.diff(r) <= 0):
        raise ValueError(
            f"n={n}: the loading curve has too few samples for {n} distinct thresholds"
        )
    return r


def identify_pi(
    x: ArrayLike,
    y: ArrayLike,
    thresholds: ArrayLike,
    offset: bool = True,
    min_slope: float | None = None,
    initial_state: ArrayLike | float = 0.0,
) -> tuple[PrandtlIshlinskii, float]:
    """Least-squares PI weights with every cumulative weight W_i >= ``min_slope``.

    Parameters
    ----------
    x, y : input (e.g. V) and output (e.g. m) records, same length, identified at a rate
        slow enough that creep and dynamics do not distort the loop (docs/models.md s.2).
    thresholds : 0 = r_0 < r_1 < ... (unit of x).
    offset : fit a constant output offset (unit of y).
    min_slope : lower bound on every W_i (unit y/x); default 1e-3 * ptp(y)/ptp(x), which
        keeps the inverse slope below 1000 times the mean slope.
    initial_state : play states before the first sample (default 0, demagnetised).

    Returns ``(model, fit_percent)``; bounded problem solved by ``lsq_linear`` in W.
    """
    xs, ys = _check_xy(x, y)
    r = _as_1d(thresholds, "thresholds")
    z0 = np.broadcast_to(np.asarray(initial_state, dtype=float), r.shape).astype(float)
    if min_slope is None:
        span = float(np.ptp(xs))
        if span == 0:
            raise ValueError("x is constant: nothing to identify")
        min_slope = 1e-3 * abs(float(np.ptp(ys))) / span
    if not np.isfinite(min_slope) or min_slope <= 0:
        raise ValueError(f"min_slope must be finite and > 0, got {min_slope!r}")
    PrandtlIshlinskii(r, np.ones_like(r))  # validates the thresholds
    z = play_operator_matrix(xs, r, z0)
    z[0] = xs
    # Columns for W: y = sum_i w_i z_i = sum_i W_i (z_i - z_{i+1}), with z_{n+1} = 0.
    cols = z - np.vstack([z[1:], np.zeros((1, xs.size))])
    lower = np.full(r.size, float(min_slope))
    upper = np.full(r.size, np.inf)
    if offset:
        cols = np.vstack([cols, np.ones(xs.size)])
        lower = np.append(lower, -np.inf)
        upper = np.append(upper, np.inf)
    scale = np.linalg.norm(cols, axis=1)
    scale[scale == 0] = 1.0
    from scipy.optimize import lsq_linear  # here, not at the top: see core/__init__.py

    sol = lsq_linear((cols / scale[:, None]).T, ys, bounds=(lower * scale, upper * scale))
    params = sol.x / scale
    big_w = params[: r.size]
    c = float(params[r.size]) if offset else 0.0
    weights = np.diff(big_w, prepend=0.0)
    model = PrandtlIshlinskii(r, weights, offset=c, initial_state=z0)
    y_hat = model.process(xs)
    model.reset()
    return model, fit_percent(ys, y_hat)


def select_operator_count(
    x: ArrayLike,
    y: ArrayLike,
    n_range: Iterable[int],
    method: str = "partition",
    poly_degree: int = 3,
    rel_tol: float = 0.05,
) -> tuple[int, dict[int, float]]:
    """Pick the operator count where the model error stops improving (bimorph Fig. 6).

    For each n in ``n_range`` the thresholds come from ``method`` ("partition": the
    paper's partition of the record's initial loading curve; "uniform": n equal steps up
    to max|x|), the PI is fitted with :func:`identify_pi` and its mean absolute error
    (unit of y) recorded.  The chosen n is the smallest one whose error is within
    ``rel_tol`` (relative) of the best error at any larger or equal n.

    Returns ``(n, {n: mean_abs_error})``.
    """
    xs, ys = _check_xy(x, y)
    counts = sorted({int(n) for n in n_range})
    if not counts or counts[0] < 1:
        raise ValueError("n_range must hold integers >= 1")
    if method not in ("partition", "uniform"):
        raise ValueError(f"method must be 'partition' or 'uniform', got {method!r}")
    if rel_tol < 0:
        raise ValueError(f"rel_tol must be >= 0, got {rel_tol!r}")
    if method == "partition":
        x_load, y_load = extract_loading_curve(xs, ys)
    errors: dict[int, float] = {}
    for n in counts:
        if method == "partition":
            r = partition_thresholds(x_load, y_load, n, poly_degree=poly_degree)
        else:
            r = uniform_thresholds(float(np.max(np.abs(xs))), n)
        model, _ = identify_pi(xs, ys, r)
        errors[n] = float(np.mean(np.abs(ys - model.process(xs))))
    for i, n in enumerate(counts):
        best_after = min(errors[m] for m in counts[i:])
        if errors[n] <= (1.0 + rel_tol) * best_after:
            return n, errors
    return counts[-1], errors  # pragma: no cover - the last n always qualifies
