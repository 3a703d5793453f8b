"""Closed-loop PI baseline of the thesis: pole placement, global stability.

All functions follow docs/models.md s.5 and chapter 3 of the thesis (seed ``001_*``).  The
plant they are designed on, the PHS model's reduced transfer function (eq. 3.9,
:func:`~piezo_openloop.core.phs.reduce_phs_model`) and linearised state space (eq. 3.29,
:func:`~piezo_openloop.core.phs.linearised_phs_state_space`), is
:mod:`piezo_openloop.core.phs`.

Plant conventions: a transfer function is a pair ``(num, den)`` of polynomial coefficient
arrays in descending powers of s (scipy.signal style), input the drive voltage (V), output
the displacement (m).  PI gains: ``Kp`` in V/m, ``Ki`` in V/(m s), control law
``u = Kp e + Ki int(e) dt`` with ``e = r - q`` (thesis eq. 3.1 / 3.11).

Reproduction notes (see the tests):

- eq. 3.9 (45.64 / (s^2 + 22017 s + 2.422e7)) and the Lyapunov numbers of eq. 3.31
  (eig(PG) = 0.022653084, 1.4584647e-6) are reproduced to all printed digits.
- The pole lists of eq. 3.10 and eq. 3.13 both sum to -21885, not -22017: the plant in
  the thesis's MATLAB design tool had a slightly different s-coefficient than eq. 3.9,
  and (from the product of the poles of eq. 3.13 with the printed Ki) a numerator about
  0.27 % below alpha/M.  With eq. 3.9 and the printed gains the closed-loop poles land
  within 1.3 % of eq. 3.13; placing the printed poles on eq. 3.9 gives gains within 0.3 %
  of the printed ones.  Nothing better is possible: a PI on a second-order plant sets
  only two of the three closed-loop coefficients (the pole sum is fixed at -a1).
- Design 2 (eq. 3.16) publishes gains but no poles ("after some trials" in the tool);
  its closed-loop poles are -1109.5 +- 2819.8j and -336.0 rad/s (a dominant real pole,
  no overshoot), obtained with :func:`closed_loop_poles`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Thesis eqs. 3.14-3.16: design 1 on the reduced PHS model, design 2 on the
# step-identified model 16.78 / (s^2 + 2555 s + 9.539e6) (m/V).
THESIS_DESIGN1_GAINS = (8.5811e5, 9.6755e8)  # (Kp V/m, Ki V/(m s))
THESIS_DESIGN1_POLES = (-1.8612e4, -2.195e3, -1.078e3)  # rad/s, eq. 3.13
THESIS_STEP_MODEL = (np.array([16.78]), np.array([1.0, 2555.0, 9.539e6]))
THESIS_DESIGN2_GAINS = (2.3164e4, 1.8384e8)


def _second_order_plant(num: Sequence[float], den: Sequence[float]) -> tuple[float, float, float]:
    """(n, a1, a0) of n / (s^2 + a1 s + a0) from (num, den); ValueError otherwise."""
    d = np.atleast_1d(np.asarray(den, dtype=float))
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    if d.ndim != 1 or d.size != 3 or d[0] == 0.0 or not np.all(np.isfinite(d)):
        raise ValueError(f"den must be 3 finite coefficients [a2, a1, a0], a2 != 0; got {den!r}")
    if n.size != 1 or not np.isfinite(n[0]) or n[0] == 0.0:
        raise ValueError(f"num must be one finite non-zero constant (no plant zeros); got {num!r}")
    return float(n[0] / d[0]), float(d[1] / d[0]), float(d[2] / d[0])


def second_order_params(num: Sequence[float], den: Sequence[float]) -> tuple[float, float, float]:
    """(wn rad/s, zeta, static gain) of n / (s^2 + a1 s + a0) (thesis eq. 3.25).

    wn = sqrt(a0), zeta = a1 / (2 wn), gain = n / a0 (m/V for the piezo models).
    """
    n, a1, a0 = _second_order_plant(num, den)
    if a0 <= 0.0:
        raise ValueError(f"den constant term must be > 0 for a natural frequency, got {a0!r}")
    wn = float(np.sqrt(a0))
    return wn, a1 / (2.0 * wn), n / a0


def pi_closed_loop_tf(
    num: Sequence[float], den: Sequence[float], Kp: float, Ki: float
) -> tuple[np.ndarray, np.ndarray]:
    """Reference-to-output transfer function of the unity-feedback PI loop.

    T(s) = G C / (1 + G C) with C(s) = Kp + Ki/s; returns (num_cl, den_cl) in powers of s.
    """
    n_, d_ = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    c_num = np.array([float(Kp), float(Ki)])
    open_num = np.polymul(n_, c_num)
    char = np.polyadd(np.polymul(d_, [1.0, 0.0]), open_num)
    return np.trim_zeros(open_num, "f"), char


def closed_loop_poles(
    num: Sequence[float], den: Sequence[float], Kp: float, Ki: float
) -> np.ndarray:
    """Poles (rad/s) of the PI loop: roots of s den(s) + num(s) (Kp s + Ki) (eq. 3.12).

    Sorted by real part, most negative first (the thesis's p1, p2, p3 order).
    """
    for name, v in (("Kp", Kp), ("Ki", Ki)):
        if not np.isfinite(float(v)):
            raise ValueError(f"{name} must be finite, got {v!r}")
    _, char = pi_closed_loop_tf(num, den, Kp, Ki)
    roots = np.roots(char)
    return roots[np.lexsort((roots.imag, roots.real))]


def place_pi_poles(
    num: Sequence[float], den: Sequence[float], poles: Sequence[complex], sum_rtol: float = 0.02
) -> tuple[float, float]:
    """PI gains (Kp V/m, Ki V/(m s)) putting the closed loop of n/(s^2+a1 s+a0) at ``poles``.

    The characteristic polynomial is s^3 + a1 s^2 + (a0 + n Kp) s + n Ki, so only the two
    lower coefficients are set by the gains: Kp = (c1 - a0)/n, Ki = c0/n where
    s^3 + c2 s^2 + c1 s + c0 = prod(s - p_i).  The pole sum is fixed at -a1 by the plant;
    ``poles`` whose sum differs from -a1 by more than ``sum_rtol * |a1|`` are rejected
    (ValueError).  Within that tolerance c2 is ignored (thesis eq. 3.13 sums to -21885 on
    a plant with a1 = 22017).  Complex poles must come in conjugate pairs.
    """
    n, a1, a0 = _second_order_plant(num, den)
    p = np.asarray(poles, dtype=complex)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(
            f"poles must be 3 finite values for a PI on a 2nd-order plant; got {poles!r}"
        )
    c = np.poly(p)
    if np.max(np.abs(c.imag)) > 1e-9 * np.max(np.abs(c)):
        raise ValueError(f"poles must be real or conjugate pairs; got {poles!r}")
    c = c.real
    if abs(c[1] - a1) > sum_rtol * abs(a1):
        raise ValueError(
            f"poles sum to {-c[1]:.6g} but the plant fixes the closed-loop pole sum at {-a1:.6g} "
            f"(sum_rtol={sum_rtol}); a PI sets only two of the three coefficients"
        )
    return float((c[2] - a0) / n), float(c[3] / n)


def pi_augmented_matrix(A: np.ndarray, B: np.ndarray, Kp: float, Ki: float) -> np.ndarray:
    """Closed-loop matrix [[A - B K1, -B K2], [Mq, 0]] of thesis eq. 3.29.

    K1 = [0 .. Kp 0] and Mq = [0 .. 1 0] pick q, the second-to-last state; the last state
    is the integral of q (regulation about r = 0).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    m = A.shape[0]
    if A.ndim != 2 or A.shape != (m, m) or m < 3:
        raise ValueError(f"A must be square with at least 3 states, got shape {A.shape}")
    if B.shape != (m, 1):
        raise ValueError(f"B must have {m} rows and one column, got shape {B.shape}")
    Mq = np.zeros((1, m))
    Mq[0, m - 2] = 1.0
    top = np.hstack([A - B @ (float(Kp) * Mq), -B * float(Ki)])
    return np.vstack([top, np.hstack([Mq, np.zeros((1, 1))])])


def global_stability_bound(
    A: np.ndarray, B: np.ndarray, Kp: float, Ki: float
) -> tuple[float, float]:
    """Global stability test of thesis Proposition 3.3.1 (eqs. 3.29-3.31), Q = I.

    Solves P Acl + Acl^T P = -I for the augmented matrix (pi_augmented_matrix), forms
    G = diag(1 .. 1, 0, 0, 0) over the n hysteron states and returns
    (lambda_max(P G), bound = 1 / (2 lambda_max(P G))).  The loop is globally stable when
    max_i g_i (S) < bound.  ValueError if Acl is not Hurwitz (P would not be > 0).
    """
    Acl = pi_augmented_matrix(A, B, Kp, Ki)
    if np.max(np.linalg.eigvals(Acl).real) >= 0.0:
        raise ValueError(f"Kp={Kp!r}, Ki={Ki!r}: the linearised closed loop is not Hurwitz")
    import scipy.linalg  # here: params.schema imports this module, every process does

    P = scipy.linalg.solve_continuous_lyapunov(Acl.T, -np.eye(Acl.shape[0]))
    P = 0.5 * (P + P.T)
    n = Acl.shape[0] - 3
    G = np.zeros_like(P)
    G[np.arange(n), np.arange(n)] = 1.0
    max_eig = float(np.max(np.linalg.eigvals(P @ G).real))
    return max_eig, 1.0 / (2.0 * max_eig)
