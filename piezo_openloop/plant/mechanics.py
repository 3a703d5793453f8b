"""Mechanical dynamics of the actuator tip: a sum of second-order modes.

Input: the quasi-static ("free") displacement ``s`` (m) that the actuator would reach
if the mechanics were infinitely fast; output: the tip displacement ``y`` (m):

    Y(s) = sum_i g_i wn_i^2 / (s^2 + 2 zeta_i wn_i s + wn_i^2) * S(s)

which for one mode is the mass-spring-damper of the thesis eq. (2.2)
(``M y'' + b y' + k y = F``, ``wn^2 = k / M``, ``2 zeta wn = b / M``) and the
second-order model of docs/models.md s.4.  Each mode is discretised exactly with the
shape hold of :mod:`.discretise` (matrix exponential) and run as a second-order
direct-form-II-transposed section, the recursion ``scipy.signal.lfilter`` uses, so
``process`` (lfilter) and ``step`` (the same recursion in plain floats) agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.block_lti import LFILTER_ABOVE, ChunkedStateSpace
from piezo_openloop.plant.discretise import shape_hold


def modal_parameters_from_mass_spring_damper(
    mass_kg: float, stiffness_n_per_m: float, damping_n_s_per_m: float
) -> tuple[float, float]:
    """(natural frequency Hz, damping ratio) of ``M y'' + b y' + k y = F`` (thesis eq. 2.2)."""
    if mass_kg <= 0 or stiffness_n_per_m <= 0 or damping_n_s_per_m < 0:
        raise ValueError("mass_kg and stiffness_n_per_m must be > 0, damping_n_s_per_m >= 0")
    wn = math.sqrt(stiffness_n_per_m / mass_kg)
    return wn / (2.0 * math.pi), damping_n_s_per_m / (2.0 * math.sqrt(stiffness_n_per_m * mass_kg))


def mode_section(
    natural_frequency_hz: float, damping_ratio: float, gain: float, dt: float, tau: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Exact discrete (b, a) of one mode ``g wn^2 / (s^2 + 2 zeta wn s + wn^2)``.

    The numerator includes the current input sample (``y[k]`` is the displacement at the
    end of interval ``k``, which already sees ``s[k]``).  ``tau`` is the input shape-hold
    time constant (s, 0 = zero-order hold).
    """
    wn = 2.0 * math.pi * natural_frequency_hz
    a_c = np.array([[0.0, 1.0], [-wn * wn, -2.0 * damping_ratio * wn]])
    b_c = np.array([0.0, gain * wn * wn])
    phi, b_prev, b_cur, _ = shape_hold(a_c, b_c, dt, tau)
    # x[k] = phi x[k-1] + b_prev s[k-1] + b_cur s[k]; y[k] = x0[k].  With
    # xi[k] = x[k] - b_cur s[k]: xi[k+1] = phi xi[k] + (phi b_cur + b_prev) s[k],
    # y[k] = xi0[k] + b_cur0 s[k].
    c = np.array([[1.0, 0.0]])
    return siso_ss2tf(phi, (phi @ b_cur + b_prev).reshape(2, 1), c, float(b_cur[0]))


def siso_ss2tf(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of C (zI - A)^-1 B + D for one input and one output, in descending
    powers of z: den = det(zI - A) and num = det(zI - A + B C) + (D - 1) den (the
    determinant identity ``scipy.signal.ss2tf`` evaluates, with the same ``np.poly``
    calls, so the coefficients are the same to the last bit).  ``a`` (n, n), ``b``
    (n, 1), ``c`` (1, n); numpy only, so a plant process need not import scipy.signal.
    """
    den = np.poly(np.asarray(a, dtype=float))
    num = np.poly(np.asarray(a, dtype=float) - np.asarray(b, dtype=float) @ c) + (d - 1.0) * den
    return np.asarray(num, dtype=float), np.asarray(den, dtype=float)


class ModalMechanics(StreamingBlock):
    """Sum of second-order modes, input quasi-static displacement (m), output tip (m).

    Args:
        natural_frequency_hz: per-mode undamped natural frequency (Hz), > 0.
        damping_ratio: per-mode damping ratio (-), >= 0.
        modal_gain: per-mode static gain (m/m); they usually sum to 1.
        dt: internal step (s).
        input_time_constant_s: time constant of the input transition within a step (s),
            the driver's first-order time constant; 0 = zero-order hold.
    """

    def __init__(
        self,
        natural_frequency_hz: Sequence[float],
        damping_ratio: Sequence[float],
        modal_gain: Sequence[float],
        dt: float,
        input_time_constant_s: float = 0.0,
    ) -> None:
        f = [float(v) for v in natural_frequency_hz]
        z = [float(v) for v in damping_ratio]
        g = [float(v) for v in modal_gain]
        if not (len(f) == len(z) == len(g)) or len(f) == 0:
            raise ValueError(
                "natural_frequency_hz, damping_ratio and modal_gain must be lists of equal"
                " length >= 1"
            )
        if any(v <= 0 for v in f):
            raise ValueError(f"natural_frequency_hz must be > 0, got {f}")
        if any(v < 0 for v in z):
            raise ValueError(f"damping_ratio must be >= 0, got {z}")
        self.sections = [
            mode_section(fi, zi, gi, dt, input_time_constant_s)
            for fi, zi, gi in zip(f, z, g, strict=True)
        ]
        self._coef = [tuple(b.tolist()) + tuple(a[1:].tolist()) for b, a in self.sections]
        # all modes as one state space over the DF-II-T states [z0, z1] of each section:
        # z0' = -a1 z0 + z1 + (b1 - a1 b0) u, z1' = -a2 z0 + (b2 - a2 b0) u, y_i = z0 + b0 u
        m = len(self._coef)
        a_ss, b_ss, c_ss = np.zeros((2 * m, 2 * m)), np.zeros(2 * m), np.zeros(2 * m)
        for i, (b0, b1, b2, a1, a2) in enumerate(self._coef):
            a_ss[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = [[-a1, 1.0], [-a2, 0.0]]
            b_ss[2 * i : 2 * i + 2] = [b1 - a1 * b0, b2 - a2 * b0]
            c_ss[2 * i] = 1.0
        self._chunked = ChunkedStateSpace(a_ss, b_ss, c_ss, sum(c[0] for c in self._coef))
        self.reset()

    def reset(self) -> None:
        self._z = [[0.0, 0.0] for _ in self.sections]

    def step(self, u: float) -> float:
        u = float(u)
        y = 0.0
        for (b0, b1, b2, a1, a2), z in zip(self._coef, self._z, strict=True):
            yi = z[0] + b0 * u
            z[0] = z[1] + b1 * u - a1 * yi
            z[1] = b2 * u - a2 * yi
            y = y + yi
        return y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        if x.size <= LFILTER_ABOVE:  # blocks: matrix products (core/block_lti.py)
            y, zf = self._chunked.run(np.array(self._z, dtype=float).ravel(), x)
            self._z = [[float(zf[2 * i]), float(zf[2 * i + 1])] for i in range(len(self._z))]
            return y
        from scipy.signal import lfilter  # here, not at the top: see core/__init__.py

        y = np.zeros_like(x)
        for (b, a), z in zip(self.sections, self._z, strict=True):
            yi, zf = lfilter(b, a, x, zi=np.asarray(z, dtype=float))
            z[0], z[1] = float(zf[0]), float(zf[1])
            y = y + yi
        return y
