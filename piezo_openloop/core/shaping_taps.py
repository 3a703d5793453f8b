"""Shaper taps on the sample grid that cancel a sampled mode exactly (docs/models.md s.4
"Sampling"; :class:`piezo_openloop.core.shaping.InputShaper` uses them; no ROS import)."""

from __future__ import annotations

import numpy as np


def discrete_taps(
    a: np.ndarray, pos: np.ndarray, wn: float, zeta: float, ts: float, q: int
) -> np.ndarray:
    """Taps on the sample grid matching S(s) at s_p (value + q derivatives) and DC."""
    s_p = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2)) * ts  # per sample
    n_eq = 2 * (q + 1) + 1
    # unknowns: the two samples around each impulse, more after the last if needed
    below = np.floor(pos + 1e-12).astype(int)
    idx = np.unique(np.concatenate([below, below + 1]))
    while idx.size < n_eq:
        idx = np.append(idx, idx[-1] + 1)
    # linear-interpolation split, the starting point
    base = np.zeros(idx.size)
    where = {int(k): i for i, k in enumerate(idx)}
    for ai, pi, k in zip(a, pos, below, strict=True):
        f = pi - k
        base[where[int(k)]] += ai * (1 - f)
        base[where[int(k) + 1]] += ai * f
    rows = []
    rhs = []
    for j in range(q + 1):
        row = (-idx.astype(float)) ** j * np.exp(-s_p * idx)
        val = np.sum(a * (-pos) ** j * np.exp(-s_p * pos))
        rows += [row.real, row.imag]
        rhs += [val.real, val.imag]
    rows.append(np.ones(idx.size))
    rhs.append(float(np.sum(a)))
    m = np.array(rows)
    r = np.array(rhs)
    corr, *_ = np.linalg.lstsq(m, r - m @ base, rcond=None)
    taps = base + corr
    if np.max(np.abs(m @ taps - r)) > 1e-9 * max(1.0, np.max(np.abs(r))):
        raise ValueError("sample_period: mode too close to a multiple of the sampling rate")
    dense = np.zeros(idx[-1] + 1)
    dense[idx] = taps
    return dense


__all__ = ["discrete_taps"]
