"""Rate-independent hysteresis elements of the plant: voltage (V) in, free strain (m) out.

"Free strain" is the quasi-static tip displacement the element would give with
infinitely fast mechanics; :class:`~piezo_openloop.plant.mechanics.ModalMechanics` adds
the dynamics.  The port-Hamiltonian model, whose hysteresis is coupled to the
mechanics, lives in :mod:`.phs`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.block import StreamingBlock


def bouc_wen_update(h: float, dv: float, a: float, beta: float, gamma: float) -> float:
    """Exact Bouc-Wen state after a monotone voltage change ``dv`` (V), n = 1.

    Thesis eq. (2.2): ``dh/dt = A dV/dt - beta |dV/dt| h - gamma dV/dt |h|``.  Along a
    monotone path (direction ``sigma = sign(dv)``, distance ``x = |dv|``) the state
    ``eta = sigma h`` obeys ``d eta / dx = A - c eta`` with ``c = beta + gamma`` for
    ``eta >= 0`` and ``c = beta - gamma`` for ``eta < 0``: linear on each side of 0, solved
    in closed form, including the crossing of ``eta = 0``.  The result depends only on
    the end points, as a rate-independent model must.  Requires ``a > 0``.
    """
    if dv == 0.0:
        return h
    sigma = 1.0 if dv > 0.0 else -1.0
    x = dv * sigma
    eta = h * sigma
    if eta < 0.0:
        c = beta - gamma
        # distance at which eta reaches 0 (eta rises since A > 0)
        if c == 0.0:
            x0 = -eta / a
        else:
            arg = -c * eta / a
            x0 = math.log1p(arg) / c if arg > -1.0 else math.inf
        if x0 >= x:
            f = x if c == 0.0 else -math.expm1(-c * x) / c
            return sigma * (eta + (a - c * eta) * f)
        eta = 0.0
        x = x - x0
    c = beta + gamma
    f = x if c == 0.0 else -math.expm1(-c * x) / c
    return sigma * (eta + (a - c * eta) * f)


class BoucWenHysteresis(StreamingBlock):
    """Bouc-Wen hysteresis (thesis eq. 2.2, n = 1): free strain ``(Kv V - Kh h) / k``.

    With the mass-spring-damper of :class:`ModalMechanics` (``wn^2 = k / M``,
    ``2 zeta wn = b / M``) this is exactly eq. (2.2): ``M y'' + b y' + k y = Kv V - Kh h``,
    because ``h`` depends on the voltage path only.  The update is exact for a voltage
    that moves monotonically between samples (true for a held DAC value through a
    first-order amplifier), so no sub-stepping is needed for ``h``.

    Args:
        a_per_v, beta_per_v, gamma_per_v: A, beta, gamma (1/V); A > 0.
        kv_n_per_v: Kv (N/V); kh_n: Kh (N); stiffness_n_per_m: k (N/m).
    Input the actuator voltage (V); output the free strain (m).
    """

    def __init__(
        self,
        a_per_v: float,
        beta_per_v: float,
        gamma_per_v: float,
        kv_n_per_v: float,
        kh_n: float,
        stiffness_n_per_m: float,
    ) -> None:
        if not a_per_v > 0:
            raise ValueError(f"bouc_wen.a_per_v must be > 0, got {a_per_v!r}")
        if not stiffness_n_per_m > 0:
            raise ValueError(f"bouc_wen.stiffness_n_per_m must be > 0, got {stiffness_n_per_m!r}")
        self.a = float(a_per_v)
        self.beta = float(beta_per_v)
        self.gamma = float(gamma_per_v)
        self.dv_gain = float(kv_n_per_v) / float(stiffness_n_per_m)
        self.dh_gain = float(kh_n) / float(stiffness_n_per_m)
        self.reset()

    def reset(self) -> None:
        self.h = 0.0
        self._v = 0.0

    def step(self, u: float) -> float:
        v = float(u)
        self.h = bouc_wen_update(self.h, v - self._v, self.a, self.beta, self.gamma)
        self._v = v
        return self.dv_gain * v - self.dh_gain * self.h

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """:meth:`step` per sample, with :func:`bouc_wen_update` written out inline (the
        same operations in the same order: bit for bit the same values)."""
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        hs = x.tolist()
        h, vp = self.h, self._v
        a, beta, gamma = self.a, self.beta, self.gamma
        c_pos, c_neg = beta + gamma, beta - gamma
        log1p, expm1, inf = math.log1p, math.expm1, math.inf
        for k, v in enumerate(hs):
            dv = v - vp
            vp = v
            if dv == 0.0:
                hs[k] = h
                continue
            if dv > 0.0:
                sigma, dist, eta = 1.0, dv, h
            else:
                sigma, dist, eta = -1.0, dv * -1.0, h * -1.0
            if eta < 0.0:
                c = c_neg
                if c == 0.0:
                    x0 = -eta / a
                else:
                    arg = -c * eta / a
                    x0 = log1p(arg) / c if arg > -1.0 else inf
                if x0 >= dist:
                    f = dist if c == 0.0 else -expm1(-c * dist) / c
                    hs[k] = h = sigma * (eta + (a - c * eta) * f)
                    continue
                eta = 0.0
                dist = dist - x0
            c = c_pos
            f = dist if c == 0.0 else -expm1(-c * dist) / c
            hs[k] = h = sigma * (eta + (a - c * eta) * f)
        self.h, self._v = h, vp
        return self.dv_gain * x - self.dh_gain * np.array(hs)


class StaticPrandtlIshlinskii(StreamingBlock):
    """Static (modified) Prandtl-Ishlinskii model: play operators, then dead-zone map.

    docs/models.md s.2: ``z_i(k) = max(x - r_i, min(x + r_i, z_i(k-1)))``,
    ``p = offset + sum_i w_i z_i``; then Kuhnen's (2003) one-sided dead-zone superposition
    ``y = sum_j ws_j dz_j(p)`` with ``dz_j(p) = max(p - d_j, 0)`` for ``d_j > 0``,
    ``min(p - d_j, 0)`` for ``d_j < 0`` and ``p`` for ``d_j = 0``, which makes the loop
    asymmetric (``d = [0], ws = [1]`` is the plain PI model).  A deliberately small
    implementation for plant studies (demagnetised initial state ``z = 0``).

    Args:
        thresholds_v: r_i (V), >= 0.  weights_m_per_v: w_i (m/V).  offset_m (m).
        deadzone_thresholds_m: d_j (m).  deadzone_weights: ws_j (m/m).
    Input voltage (V), output free strain (m).
    """

    def __init__(
        self,
        thresholds_v: Sequence[float],
        weights_m_per_v: Sequence[float],
        offset_m: float = 0.0,
        deadzone_thresholds_m: Sequence[float] = (0.0,),
        deadzone_weights: Sequence[float] = (1.0,),
    ) -> None:
        r = [float(v) for v in thresholds_v]
        w = [float(v) for v in weights_m_per_v]
        if len(r) != len(w) or not r:
            raise ValueError("pi.thresholds_v and pi.weights_m_per_v must have equal length >= 1")
        if any(v < 0 for v in r):
            raise ValueError(f"pi.thresholds_v must be >= 0, got {r}")
        d = [float(v) for v in deadzone_thresholds_m]
        ws = [float(v) for v in deadzone_weights]
        if len(d) != len(ws) or not d:
            raise ValueError(
                "pi.deadzone_thresholds_m and pi.deadzone_weights must have equal length >= 1"
            )
        self.r, self.w, self.offset = r, w, float(offset_m)
        self.d, self.ws = d, ws
        self.reset()

    def reset(self) -> None:
        self.z = [0.0] * len(self.r)

    def _deadzone(self, p: float) -> float:
        y = 0.0
        for dj, wj in zip(self.d, self.ws, strict=True):
            if dj > 0.0:
                y += wj * max(p - dj, 0.0)
            elif dj < 0.0:
                y += wj * min(p - dj, 0.0)
            else:
                y += wj * p
        return y

    def step(self, u: float) -> float:
        x = float(u)
        z = self.z
        p = self.offset
        for i, (ri, wi) in enumerate(zip(self.r, self.w, strict=True)):
            zi = max(x - ri, min(x + ri, z[i]))
            z[i] = zi
            p += wi * zi
        return self._deadzone(p)


class QuadraticMap(StreamingBlock):
    """Static asymmetry ``y = x + c x^2`` (c in 1/m); c = 0 is the identity.

    A memoryless output map after a centrally symmetric loop bends its rising and
    falling branches differently (the idea behind Kuhnen's modified PI).
    """

    def __init__(self, quadratic_per_m: float) -> None:
        self.c = float(quadratic_per_m)

    def reset(self) -> None:
        pass

    def step(self, u: float) -> float:
        x = float(u)
        return x + self.c * x * x

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        return x + self.c * x * x
