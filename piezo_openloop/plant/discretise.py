"""Exact discretisation of linear continuous-time parts (matrix exponential).

Between two internal sample instants the plant input is the driver output, which
relaxes exponentially (first-order amplifier, time constant ``tau``) from the value at
the previous instant towards the held DAC target.  A signal ``s`` that follows the
driver voltage therefore moves on the interval ``[0, dt]`` as

    s(t) = s0 + (s1 - s0) * phi(t),   phi(t) = (1 - exp(-t/tau)) / (1 - exp(-dt/tau))

("shape hold"; ``tau -> 0`` is the zero-order hold with the new value applied at the
start of the interval).  For ``x' = A x + B s + f`` this gives, exactly,

    x(dt) = Phi x(0) + b_prev s0 + b_cur s1 + f_d

computed here from one matrix exponential of an augmented system (Van Loan's method).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm


def shape_hold(
    a: np.ndarray,
    b: np.ndarray,
    dt: float,
    tau: float = 0.0,
    f: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discretise ``x' = a x + b s + f`` over ``dt`` (s) with the shape hold above.

    Args:
        a: (n, n) system matrix (1/s).
        b: (n,) input vector (state units per input unit per s).
        dt: step (s), > 0.
        tau: time constant of the input transition (s); 0 means zero-order hold.
        f: (n,) constant affine term (state units per s), default zero.

    Returns:
        ``(phi, b_prev, b_cur, f_d)``: (n, n), (n,), (n,), (n,) arrays.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    b = np.asarray(b, dtype=float).reshape(n)
    f = np.zeros(n) if f is None else np.asarray(f, dtype=float).reshape(n)
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if tau < 0.0:
        raise ValueError(f"tau must be >= 0, got {tau!r}")
    # Augmented states: [x, w, s_const, one]; x' = a x + b s_const - b w + f one,
    # w' = -w / tau (w = c (s1 - s0) exp(-t / tau)), s_const' = 0, one' = 0.
    m = np.zeros((n + 3, n + 3))
    m[:n, :n] = a
    m[:n, n + 1] = b
    m[:n, n + 2] = f
    if tau > 0.0:
        m[:n, n] = -b
        m[n, n] = -1.0 / tau
    e = expm(m * dt)
    phi = e[:n, :n].copy()
    g_w = e[:n, n]
    g_s = e[:n, n + 1]
    f_d = e[:n, n + 2].copy()
    if tau > 0.0:
        c = -1.0 / math.expm1(-dt / tau)  # 1 / (1 - exp(-dt / tau))
        # s_const = s0 + c (s1 - s0), w(0) = c (s1 - s0)
        b_prev = (1.0 - c) * g_s - c * g_w
        b_cur = c * g_s + c * g_w
    else:
        b_prev = np.zeros(n)
        b_cur = g_s.copy()
    return phi, b_prev, b_cur, f_d


def shape_fractions(dt: float, tau: float, n_points: int) -> list[float]:
    """phi(t) of :func:`shape_hold` at ``n_points`` equally spaced instants in (0, dt]."""
    ts = [dt * (j + 1) / n_points for j in range(n_points)]
    if tau <= 0.0:
        return [1.0] * n_points
    den = math.expm1(-dt / tau)
    return [math.expm1(-t / tau) / den for t in ts]
