"""Nonnegative least squares, numpy only (Lawson and Hanson's active-set method).

So that a node process that fits a creep bank when it starts (the plant simulator's
log-law creep, the log-kernel creep compensator) need not import scipy.optimize: 0.5 s
of CPU at its start (benchmarks/bench_startup.py).  The solution of a full-column-rank
problem is unique; this one agrees with ``scipy.optimize.nnls`` to rounding
(test/core/test_nnls.py).
"""

from __future__ import annotations

import numpy as np


def nnls(a: np.ndarray, b: np.ndarray, maxiter: int | None = None) -> tuple[np.ndarray, float]:
    """``x >= 0`` minimising ``||a x - b||_2``; returns ``(x, residual norm)``.

    Lawson and Hanson (1974), "Solving Least Squares Problems", algorithm NNLS (ch. 23):
    the passive set grows by the variable of largest gradient; an infeasible
    least-squares step is cut back to the boundary.  ``maxiter`` (default 3 n, as
    scipy.optimize.nnls) bounds the outer iterations; RuntimeError beyond it.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    m, n = a.shape
    maxiter = 3 * n if maxiter is None else int(maxiter)
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    w = a.T @ (b - a @ x)
    tol = 10.0 * max(m, n) * np.finfo(float).eps  # scipy's: on the gradient a'(b - a x)
    it = 0
    while (~passive).any() and (w[~passive] > tol).any():
        if it >= maxiter:
            raise RuntimeError(f"nnls: no solution within {maxiter} iterations")
        it += 1
        j = int(np.argmax(np.where(passive, -np.inf, w)))
        passive[j] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
            if (z[passive] > 0.0).all():
                break
            # step from x towards z, as far as the first variable that reaches zero
            cut = np.flatnonzero(passive & (z <= 0.0))
            ratios = x[cut] / (x[cut] - z[cut])
            x = x + ratios.min() * (z - x)
            x[cut[np.argmin(ratios)]] = 0.0  # the one that reached the boundary
            passive &= x > 0.0
            x[~passive] = 0.0
        x = z
        w = a.T @ (b - a @ x)
    return x, float(np.linalg.norm(a @ x - b))
