"""Exact discretisation of linear continuous-time parts (matrix exponential).

Between two internal sample instants the plant input is the driver output, which
relaxes exponentially (first-order amplifier, time constant ``tau``) from the value at
the previous instant towards the held DAC target.  A signal ``s`` that follows the
driver voltage therefore moves on the interval ``[0, dt]`` as

    s(t) = s0 + (s1 - s0) * phi(t),   phi(t) = (1 - exp(-t/tau)) / (1 - exp(-dt/tau))

("shape hold"; ``tau -> 0`` is the zero-order hold with the new value applied at the
start of the interval).  For ``x' = A x + B s + f`` this gives, exactly,

    x(dt) = Phi x(0) + b_prev s0 + b_cur s1 + f_d

computed here from one matrix exponential of an augmented system (Van Loan's method),
:func:`expm`: numpy only, so that a plant process does not import scipy.linalg (0.45 s
of CPU at its start; benchmarks/bench_startup.py).
"""

from __future__ import annotations

import math

import numpy as np

# Pade coefficients b_0 .. b_m and the 1-norm bounds theta_m of Higham (2005), "The
# scaling and squaring method for the matrix exponential revisited", Table 2.3
_PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (
        17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
        2162160.0, 110880.0, 3960.0, 90.0, 1.0,
    ),
    13: (
        64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
        1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
        33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0,
    ),
}  # fmt: skip
_THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
          9: 2.097847961257068, 13: 5.371920351148152}  # fmt: skip


def _balance(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(d^-1 a d, d)``, d diagonal, powers of 2 (exact), that make each row and column
    of similar norm (Parlett and Reinsch): a mode ``[[0, 1], [-wn^2, -2 zeta wn]]`` goes
    from a norm of wn^2 to one of about wn, which the scaling and squaring needs."""
    a = a.copy()
    d = np.ones(a.shape[0])
    for _ in range(30):
        changed = False
        for i in range(a.shape[0]):
            c = float(np.abs(a[:, i]).sum() - abs(a[i, i]))
            r = float(np.abs(a[i, :]).sum() - abs(a[i, i]))
            if c == 0.0 or r == 0.0:
                continue
            f = 2.0 ** round(0.5 * math.log2(r / c))
            if f != 1.0 and (c * f + r / f) < 0.95 * (c + r):
                a[:, i] *= f
                a[i, :] /= f
                d[i] *= f
                changed = True
        if not changed:
            break
    return a, d


def expm(a: np.ndarray) -> np.ndarray:
    """The matrix exponential of a square matrix: balanced (:func:`_balance`), then
    scaling and squaring with a Pade approximant of degree 3 .. 13 chosen from the
    1-norm (Higham 2005, Algorithm 2.3); numpy only.  Agrees with scipy.linalg.expm to
    rounding, and with closed forms (test/plant/test_discretise.py)."""
    a, d = _balance(np.asarray(a, dtype=float))
    return _expm_pade(a) * d[:, None] / d[None, :]


def _expm_pade(a: np.ndarray) -> np.ndarray:
    n = a.shape[0]
    eye = np.eye(n)
    norm = float(np.abs(a).sum(axis=0).max()) if n else 0.0
    s = 0
    for m in (3, 5, 7, 9):
        if norm <= _THETA[m]:
            break
    else:
        m = 13
        if norm > _THETA[13]:
            s = max(0, math.ceil(math.log2(norm / _THETA[13])))
            a = a / 2.0**s
    b = _PADE[m]
    a2 = a @ a
    if m == 13:
        a4 = a2 @ a2
        a6 = a4 @ a2
        u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4
                 + b[3] * a2 + b[1] * eye)  # fmt: skip
        v = (a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4
             + b[2] * a2 + b[0] * eye)  # fmt: skip
    else:
        powers = [eye, a2]
        while len(powers) < (m + 1) // 2:
            powers.append(powers[-1] @ a2)
        u = a @ sum(b[2 * j + 1] * p for j, p in enumerate(powers))
        v = sum(b[2 * j] * p for j, p in enumerate(powers))
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r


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
