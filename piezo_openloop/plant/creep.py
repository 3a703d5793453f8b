"""Creep as a physical element: a sum of Kelvin-Voigt (first-order) elements.

After a step of the drive ``D`` at t = 0 the element's unit step response is

    K(t) = a + sum_i c_i (1 - exp(-t / tau_i))  ~=  1 + lam log10(t / t0),  t0 <= t <= t_fit

(MODELS.md s.3, bimorph paper eq. (12): ``d(t) = d0 (1 + lam log10(t / t0))``), with
``tau_i`` log-spread from ``tau_min`` to ``tau_max`` and ``a, c_i >= 0`` fitted by
non-negative least squares.  The element outputs the *creep excess*
``(K - 1) * dD`` (convolution with the drive increments):

    e = (a - 1) D + sum_i c_i x_i,   tau_i x_i' = D - x_i

so that ``D + e`` is the crept displacement and ``e(t0) ~= 0`` after a step: the
hysteresis output is the displacement ``t0`` after a step, as in the paper's fit.
Beyond ``tau_max`` creep stops (a bounded, physical element, unlike the log law).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import nnls
from scipy.signal import lfilter

from piezo_openloop.core.block import StreamingBlock


def log_creep_kelvin_voigt_fit(
    lambda_per_decade: float,
    t0_s: float = 0.05,
    tau_min_s: float = 0.05,
    tau_max_s: float = 5000.0,
    n_elements: int = 12,
    fit_t_max_s: float = 2000.0,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Fit ``a + sum c_i (1 - exp(-t/tau_i))`` to ``1 + lam log10(t / t0)`` on [t0, t_fit].

    Returns ``(a, taus_s, c)``: the instantaneous fraction (-), the time constants (s)
    and the element weights (-), all >= 0.
    """
    if not lambda_per_decade >= 0:
        raise ValueError(f"creep.lambda_per_decade must be >= 0, got {lambda_per_decade!r}")
    if not (t0_s > 0 and tau_min_s > 0 and tau_max_s > tau_min_s and fit_t_max_s > t0_s):
        raise ValueError("creep: need t0_s > 0, 0 < tau_min_s < tau_max_s and fit_t_max_s > t0_s")
    if n_elements < 1:
        raise ValueError(f"creep.n_elements must be >= 1, got {n_elements!r}")
    taus = np.geomspace(tau_min_s, tau_max_s, n_elements)
    t = np.geomspace(t0_s, fit_t_max_s, 600)
    target = 1.0 + lambda_per_decade * np.log10(t / t0_s)
    basis = np.column_stack([np.ones_like(t)] + [-np.expm1(-t / tau) for tau in taus])
    coef, _ = nnls(basis, target)
    return float(coef[0]), taus, coef[1:]


class KelvinVoigtCreep(StreamingBlock):
    """Kelvin-Voigt creep element: drive ``D`` in (m or V), creep excess out (same unit).

    Each element is discretised exactly for a drive held over the step ``dt``:
    ``x_i[k] = e_i x_i[k-1] + (1 - e_i) D[k]``, ``e_i = exp(-dt / tau_i)``.

    Args:
        instantaneous_fraction: ``a`` (-).  time_constants_s: ``tau_i`` (s).
        weights: ``c_i`` (-).  dt: step (s).
    """

    def __init__(
        self,
        instantaneous_fraction: float,
        time_constants_s: Sequence[float],
        weights: Sequence[float],
        dt: float,
    ) -> None:
        taus = [float(v) for v in time_constants_s]
        c = [float(v) for v in weights]
        if len(taus) != len(c):
            raise ValueError("time_constants_s and weights must have equal length")
        if any(t <= 0 for t in taus):
            raise ValueError("time_constants_s must be > 0")
        self.a_minus_1 = float(instantaneous_fraction) - 1.0
        self.taus = taus
        self.c = c
        self.e = [math.exp(-dt / t) for t in taus]
        self.b = [1.0 - e for e in self.e]
        self.reset()

    @classmethod
    def log_law(
        cls,
        lambda_per_decade: float,
        dt: float,
        t0_s: float = 0.05,
        tau_min_s: float = 0.05,
        tau_max_s: float = 5000.0,
        n_elements: int = 12,
        fit_t_max_s: float = 2000.0,
    ) -> KelvinVoigtCreep:
        """Element reproducing ``1 + lam log10(t / t0)`` (see module docstring)."""
        a, taus, c = log_creep_kelvin_voigt_fit(
            lambda_per_decade, t0_s, tau_min_s, tau_max_s, n_elements, fit_t_max_s
        )
        return cls(a, taus, c, dt)

    def reset(self) -> None:
        self.z = [0.0] * len(self.taus)  # e_i * x_i, the lfilter state

    def step(self, u: float) -> float:
        d = float(u)
        xs = [zi + bi * d for zi, bi in zip(self.z, self.b, strict=True)]
        self.z = [ei * xi for ei, xi in zip(self.e, xs, strict=True)]
        out = self.a_minus_1 * d
        for ci, xi in zip(self.c, xs, strict=True):  # same order as process()
            out = out + ci * xi
        return out

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        d = np.asarray(u, dtype=float)
        if d.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {d.shape}")
        out = self.a_minus_1 * d
        if d.size == 0:
            return out
        for i, (bi, ei, ci) in enumerate(zip(self.b, self.e, self.c, strict=True)):
            xi, zf = lfilter([bi], [1.0, -ei], d, zi=[self.z[i]])
            self.z[i] = float(zf[0])
            out = out + ci * xi
        return out
