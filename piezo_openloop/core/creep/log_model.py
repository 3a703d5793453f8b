"""Logarithmic creep model (docs/models.md s.3; bimorph paper eq. (12)).

After a step at t = 0 the displacement is

    d(t) = d0 (1 + lam log10(t / t0)),   t >= t0 (t0 = 0.05 s),

d0 the displacement reached t0 after the step (m), lam the creep coefficient (per decade
of time).  For 0 <= t < t0 the model is undefined; this module holds the t0 value d0 there.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.metrics import fit_percent

ArrayLike = Sequence[float] | np.ndarray


def _check_t0(t0: float) -> None:
    if not (np.isfinite(t0) and t0 > 0):
        raise ValueError(f"t0: creep time origin must be positive (s), got {t0}")


def log_decades(t: ArrayLike, t0: float = 0.05) -> np.ndarray:
    """L(t) = log10(max(t, t0) / t0) for t >= 0 and 0 for t < 0 (decades after t0)."""
    _check_t0(t0)
    t = np.asarray(t, dtype=float)
    return np.log10(np.maximum(t, t0) / t0)


def log_creep_step(t: ArrayLike, d0: float, lam: float, t0: float = 0.05) -> np.ndarray:
    """Step response d0 (1 + lam log10(t/t0)) at times ``t`` (s) after the step.

    Returns d0 for 0 <= t < t0 (the t0 value) and 0 for t < 0 (before the step); the unit
    is that of ``d0`` (m).  Bimorph paper: d0 = 30e-6 m, lam = 0.0419 gives 5.5e-6 m of
    creep between t0 and 1200 s.
    """
    t = np.asarray(t, dtype=float)
    return np.where(t >= 0, d0 * (1.0 + lam * log_decades(t, t0)), 0.0)


def log_creep_response(
    t: ArrayLike, u: ArrayLike, gain: float, lam: float, t0: float = 0.05
) -> np.ndarray:
    """Response of the log creep model to an arbitrary input, by superposition of steps.

    ``u`` is sampled at ``t`` (s) and held between samples; every change of u (including
    u[0], a step from 0 at t[0]) is a step of that size:

        y(t) = gain * sum_j du_j (1 + lam L(t - t_j)) = gain * (u(t) + lam sum_j du_j L(t - t_j))

    with L as in :func:`log_decades`.  ``gain`` is the displacement per unit input t0 after a
    step (e.g. m/V, or 1 m/m after a hysteresis inverse).  Cost O(len(t) x number of
    changes of u): meant for staircases and offline checks, not for long sine records
    (use :class:`LogCreepKernel` there).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.ndim != 1 or t.shape != u.shape:
        raise ValueError("u: t and u must be 1-D arrays of the same length")
    if np.any(np.diff(t) < 0):
        raise ValueError("t: sample times must be sorted")
    du = np.diff(u, prepend=0.0)
    changes = np.flatnonzero(du)
    acc = np.zeros(t.size)
    for j in changes:
        acc[j:] += du[j] * log_decades(t[j:] - t[j], t0)
    return gain * (u + lam * acc)


def fit_log_form(
    t: ArrayLike,
    y: ArrayLike,
    t_step: float = 0.0,
    t0: float = 0.05,
    weighting: str = "uniform",
) -> tuple[float, float, float]:
    """Least-squares fit of y = c (1 + k log10((t - t_step)/t0)) over t - t_step >= t0.

    Returns (c, k, fit %), fit % of docs/models.md s.6 (unweighted) over the samples used.
    Linear in (c, c k), so solved directly.  ``weighting`` "uniform" weights every sample
    alike (most weight on the late, dense part of a long hold); "log_time" weights each
    sample by dt/(t - t_step), i.e. every decade of hold time alike, which balances the
    error between the start and the end of the hold.
    """
    if weighting not in ("uniform", "log_time"):
        raise ValueError(f"weighting: must be 'uniform' or 'log_time', got {weighting!r}")
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape:
        raise ValueError("y: t and y must be 1-D arrays of the same length")
    _check_t0(t0)
    sel = (t - t_step) >= t0 * (1 - 1e-9)
    if np.count_nonzero(sel) < 3:
        raise ValueError(f"t: fewer than 3 samples at least t0 = {t0} s after t_step")
    lg = np.log10((t[sel] - t_step) / t0)
    if np.ptp(lg) == 0:
        raise ValueError("t: the samples span no time after t0")
    basis = np.column_stack([np.ones_like(lg), lg])
    if weighting == "log_time":
        age = t[sel] - t_step
        sw = np.sqrt(np.gradient(age) / age) if age.size > 1 else np.ones(1)
    else:
        sw = np.ones(lg.size)
    (c, ck), *_ = np.linalg.lstsq(basis * sw[:, None], y[sel] * sw, rcond=None)
    if c == 0:
        raise ValueError("y: fitted level c is zero, creep coefficient undefined")
    fit = fit_percent(y[sel], basis @ np.array([c, ck]))
    return float(c), float(ck / c), fit


def identify_log_creep(
    t: ArrayLike,
    y: ArrayLike,
    t_step: float,
    t0: float = 0.05,
    subtract_baseline: bool = True,
    weighting: str = "uniform",
) -> tuple[float, float, float]:
    """Identify (d0, lam, fit %) of the log creep model from a step held constant.

    ``t`` (s), ``y`` displacement (m), step applied at ``t_step``.  With
    ``subtract_baseline`` the mean of y before the step (if there are such samples) is
    taken as the zero of displacement.  Least squares over t - t_step >= t0
    (bimorph paper s.3.1: 30 V step, 1200 s, 1 kHz -> d0 = 30 um, lam = 0.0419, 95.03 %);
    ``weighting`` as in :func:`fit_log_form`.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape:
        raise ValueError("y: t and y must have the same length")
    before = t < t_step
    base = float(np.mean(y[before])) if subtract_baseline and np.any(before) else 0.0
    return fit_log_form(t, y - base, t_step, t0, weighting)
