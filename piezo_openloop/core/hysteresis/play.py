"""Play (backlash) and one-sided dead-zone operators, array in / array out.

Play operator with threshold r >= 0 (docs/models.md s.2, bimorph paper eq. (1)):

    z_r(k) = max( x(k) - r , min( x(k) + r , z_r(k-1) ) ),   z_r(-1) = z0

The batch version is exact, not approximate, in either of two ways, both bit-for-bit the
values of the sample-by-sample recursion:

- *monotone runs* (inputs with few reversals: steps, triangles, sweeps).  After the first
  sample the state lies in [x - r, x + r], so on a stretch where x does not decrease the
  recursion is z(k) = max(x(k) - r, z(k-1)) = max(x(k) - r, z(s)), z(s) the state before
  the stretch, and where x does not increase z(k) = min(x(k) + r, z(s)) (rounding is
  monotone, so this holds in floating point too): one numpy operation per stretch.
- *clamp scan* (any input): each sample applies the clamp
  ``c_k(z) = min(x_k + r, max(x_k - r, z))`` and a composition of clamps is again a clamp
  whose bounds are *selected* (never computed) from the x_k -+ r.  The prefix
  compositions are built by a doubling scan in O(N log N) numpy operations.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

ArrayLike = Sequence[float] | np.ndarray

_CHUNK = 8192  # samples per scan block: bounds memory to ~n_thresholds * 8192 * 8 B * 4
_MIN_RUN = 16  # mean samples per monotone stretch from which the runs are the faster way


def _as_1d(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
    return arr


def _clamp_prefix_scan(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (A_k, B_k) of the composed clamp c_k o ... o c_0 along the last axis.

    ``lo``/``hi`` have shape (m, N) with lo <= hi; composition outer o inner of clamps
    [a_o, b_o] o [a_i, b_i] is the clamp [clamp(a_i, a_o, b_o), clamp(b_i, a_o, b_o)].
    """
    a = lo.copy()
    b = hi.copy()
    n = a.shape[-1]
    shift = 1
    while shift < n:
        a_in, b_in = a[:, :-shift], b[:, :-shift]
        a_out, b_out = a[:, shift:], b[:, shift:]
        new_a = np.minimum(np.maximum(a_in, a_out), b_out)
        new_b = np.minimum(np.maximum(b_in, a_out), b_out)
        a[:, shift:] = new_a
        b[:, shift:] = new_b
        shift *= 2
    return a, b


def _monotone_runs(x: np.ndarray) -> np.ndarray | None:
    """Boundaries of the stretches where x does not reverse, as sample indices
    [1, ..., len(x)] (a flat step belongs to the stretch before it); None when the input
    reverses too often for them to pay off, or is not finite."""
    if x.size < 2 * _MIN_RUN or not np.all(np.isfinite(x)):
        return None
    direction = np.sign(np.diff(x))
    moving = np.flatnonzero(direction)
    if moving.size == 0:
        return np.array([1, x.size])
    # a flat step takes the direction of the last step that moved (the first one's, at the start)
    last = np.maximum.accumulate(np.where(direction != 0, np.arange(direction.size), 0))
    last[: moving[0]] = moving[0]
    direction = direction[last]
    changes = np.flatnonzero(direction[1:] != direction[:-1]) + 1
    if (changes.size + 1) * _MIN_RUN > x.size:
        return None
    return np.concatenate([[1], changes + 1, [x.size]])


def _play_by_runs(x: np.ndarray, r: np.ndarray, z: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Play outputs, shape (len(r), len(x)), one stretch at a time (module docstring)."""
    out = np.empty((r.size, x.size))
    rc = r[:, None]
    out[:, 0] = z = np.maximum(x[0] - r, np.minimum(x[0] + r, z))
    for start, stop in itertools.pairwise(bounds):
        seg = x[None, start:stop]
        if seg[0, -1] >= x[start - 1]:  # not decreasing
            block = np.maximum(seg - rc, z[:, None])
        else:
            block = np.minimum(seg + rc, z[:, None])
        out[:, start:stop] = block
        z = block[:, -1]
    return out


def play_operator_matrix(
    x: ArrayLike, thresholds: ArrayLike, z0: ArrayLike | float = 0.0
) -> np.ndarray:
    """Outputs of play operators for several thresholds, shape (len(thresholds), len(x)).

    Parameters
    ----------
    x : input samples (unit of the input, e.g. V).
    thresholds : play thresholds r_i >= 0 (same unit as x).
    z0 : initial operator states z_{r_i}(-1) (scalar or one per threshold).

    Row i equals ``play_operator(x, thresholds[i], z0[i])`` exactly.
    """
    xs = _as_1d(x, "x")
    r = _as_1d(thresholds, "thresholds")
    if np.any(r < 0) or not np.all(np.isfinite(r)):
        raise ValueError("thresholds must be finite and >= 0")
    z = np.broadcast_to(np.asarray(z0, dtype=float), r.shape).astype(float)
    runs = _monotone_runs(xs)
    if runs is not None:
        return _play_by_runs(xs, r, z, runs)
    out = np.empty((r.size, xs.size))
    rc = r[:, None]
    for start in range(0, xs.size, _CHUNK):
        seg = xs[None, start : start + _CHUNK]
        a, b = _clamp_prefix_scan(seg - rc, seg + rc)
        block = np.minimum(np.maximum(z[:, None], a), b)
        out[:, start : start + seg.shape[1]] = block
        z = block[:, -1].copy()
    return out


def play_operator(x: ArrayLike, r: float, z0: float = 0.0) -> np.ndarray:
    """Play (backlash) operator z_r[x] with threshold ``r`` and initial state ``z0``.

    docs/models.md s.2: z(k) = max(x(k) - r, min(x(k) + r, z(k-1))), z(-1) = z0.
    Units: z has the unit of x (e.g. V); r >= 0 in the same unit.
    """
    if not np.isfinite(r) or r < 0:
        raise ValueError(f"r must be finite and >= 0, got {r!r}")
    return play_operator_matrix(x, [float(r)], [float(z0)])[0]


def dead_zone_operator(v: ArrayLike, h: float) -> np.ndarray:
    """One-sided dead-zone operator of Kuhnen's modified PI model (Kuhnen 2003).

    d_h(v) = max(v - h, 0) for h > 0,  min(v - h, 0) for h < 0,  v for h = 0.
    Memoryless; unit of v.
    """
    vs = np.asarray(v, dtype=float)
    if h > 0:
        return np.maximum(vs - h, 0.0)
    if h < 0:
        return np.minimum(vs - h, 0.0)
    return vs.copy()
