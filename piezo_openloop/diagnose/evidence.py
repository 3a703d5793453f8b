"""Signatures of the physical effects in a residual (issue 17: the evidence for a name).

A catch-all refit (``hysteresis``, ``static_gain``, ``hysteresis_asymmetry``) is a
function of the input path and can bend itself to part of any discrepancy; a physical
effect has a signature that such a function cannot have.  Each test returns
``{"test", "statistic", "z", "present"}`` with z a normal score on the effective number
of samples (n / correlation time) and ``present`` when |z| >= ``Z_PRESENT`` or the
correlation is at least ``CORR_PRESENT`` (or, for the
spectral peak, the peak ratio >= ``PEAK_RATIO``):

- ``creep``: within holds (the samples from 3 samples after each step to the next step),
  the residual with its per-hold mean removed against log10(time since the step) with
  its per-hold mean removed, signed by the step direction (a drift that follows log
  time, which a function of the input path cannot draw, the input being constant);
- ``vibration``: the power of the residual's increments near the fitted mode frequency
  in the windows after the steps (or the whole record), over the median power (a
  spectral peak after edges);
- ``thermal_drift``: correlation with the fitted temperature term (g y + o) dT;
- ``rate_dependence``, ``time_delay``: correlation with the rate of the nominal
  prediction (a lag against the input rate);
- ``saturation``: the measured output flat while the drive is beyond the fitted limit,
  where the model says it moves (:func:`saturation_signature`);
- others: correlation with the candidate's own contribution.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy.signal import welch

from piezo_openloop.diagnose.events import find_steps
from piezo_openloop.diagnose.residual import correlation_time

Z_PRESENT = 3.0
CORR_PRESENT = 0.8  # or a correlation this strong (a smooth regressor: few n_eff)
PEAK_RATIO = 10.0
CATCH_ALL = ("hysteresis", "static_gain", "hysteresis_asymmetry")


def _z(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(correlation, z) of a and b: z = corr sqrt(n_eff), n_eff = n over the correlation
    time of what the regression of a on b leaves (a coloured remainder is worth fewer
    independent samples)."""
    a = a - a.mean()
    b = b - b.mean()
    den = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    if den == 0 or a.size < 4:
        return 0.0, 0.0
    c = float(np.sum(a * b) / den)
    rest = a - (float(np.sum(a * b)) / float(np.sum(b * b))) * b
    n_eff = max(2.0, a.size / correlation_time(rest))
    return c, c * float(np.sqrt(n_eff))


def _result(test: str, stat: float, z: float, present: bool | None = None) -> dict[str, Any]:
    return {
        "test": test,
        "statistic": float(stat),
        "z": float(z),
        "present": bool(
            abs(z) >= Z_PRESENT or abs(stat) >= CORR_PRESENT if present is None else present
        ),
    }


def correlation_signature(test: str, r: np.ndarray, x: np.ndarray) -> dict[str, Any]:
    """Correlation test of residual r against regressor x (same samples): see _z."""
    c, z = _z(np.asarray(r, dtype=float), np.asarray(x, dtype=float))
    return _result(test, c, z)


def creep_signature(t: np.ndarray, v: np.ndarray, r: np.ndarray) -> dict[str, Any]:
    steps = find_steps(v)
    if steps.size == 0:
        return _result("log-time trend in holds", 0.0, 0.0, False)
    bounds = np.concatenate([steps, [v.size]])
    rs, xs = [], []
    for a, b in itertools.pairwise(bounds):
        a2 = a + 3
        if b - a2 < 8:
            continue
        sign = np.sign(v[a] - v[a - 1]) if a > 0 else 1.0
        lt = np.log10(t[a2:b] - t[a] + (t[1] - t[0]))
        rs.append(r[a2:b] - r[a2:b].mean())
        xs.append(sign * (lt - lt.mean()))
    if not rs:
        return _result("log-time trend in holds", 0.0, 0.0, False)
    c, z = _z(np.concatenate(rs), np.concatenate(xs))
    return _result("log-time trend in holds", c, z)


def _peak_ratio(d: np.ndarray, fs: float, f_mode: float) -> float:
    """Welch PSD of d: largest value in [0.8, 1.25] f_mode over the median (0 if none)."""
    nper = int(min(d.size, 256))
    if nper < 16:
        return 0.0
    f, p = welch(d, fs=fs, nperseg=nper, detrend="linear")
    band = (f >= 0.8 * f_mode) & (f <= 1.25 * f_mode)
    med = float(np.median(p[1:])) if p.size > 2 else 0.0
    if not band.any() or med <= 0:
        return 0.0
    return float(np.max(p[band]) / med)


def vibration_signature(
    v: np.ndarray, r: np.ndarray, y_hat: np.ndarray, fs: float, f_mode: float, zeta: float
):
    """Peak of the residual spectrum near f_mode in the ring-down windows after the steps
    (4 decay times 1 / (zeta wn) long, or the whole record without steps), over the
    median of that spectrum, relative to the same ratio of the prediction ``y_hat``
    (a peak the drive itself has, a periodic drive's harmonic, is not a mode)."""
    steps = find_steps(v)
    d, yh = np.asarray(r, dtype=float), np.asarray(y_hat, dtype=float)
    if steps.size:
        unit = int(np.median(np.diff(np.concatenate([steps, [v.size]]))))
        ring = 4.0 / (max(zeta, 1e-3) * 2 * np.pi * f_mode) * fs
        seg = int(min(max(32, ring), unit))
        starts = [s for s in steps if s + seg <= d.size]
        if starts:
            d = np.concatenate([d[s : s + seg] - np.mean(d[s : s + seg]) for s in starts])
            yh = np.concatenate([yh[s : s + seg] - np.mean(yh[s : s + seg]) for s in starts])
    ratio = _peak_ratio(d, fs, f_mode) / max(1.0, _peak_ratio(yh, fs, f_mode))
    return _result("spectral peak after edges", ratio, 0.0, ratio >= PEAK_RATIO)


FLAT_RATIO = 0.5  # a clipped output moves at most this fraction of what the model says


def saturation_signature(
    v: np.ndarray, r: np.ndarray, y_hat: np.ndarray, params: dict[str, Any]
) -> dict[str, Any]:
    """Flat output while the drive is beyond a fitted limit: within each contiguous run of
    samples with v >= v_max (or v <= v_min), the measured displacement y = y_hat + r
    with its run mean removed, RMS over those samples, against the same RMS of the
    model's prediction ``y_hat`` there.  A clipped drive leaves y constant (the clip
    acts before the hysteresis, whatever its history), so the ratio is near the noise
    over the predicted motion; a model error that a clip only happens to fit keeps y
    moving with the prediction (ratio near 1).  Each fitted limit is tested on its own
    (the lower of the two ratios); present when it is at most ``FLAT_RATIO``."""
    y = np.asarray(y_hat, dtype=float) + np.asarray(r, dtype=float)
    lo, hi = float(np.min(params["_range"])), float(np.max(params["_range"]))
    masks = []
    if float(params["v_max"]) < hi:
        masks.append(v >= float(params["v_max"]))
    if float(params["v_min"]) > lo:
        masks.append(v <= float(params["v_min"]))
    ratio = 1.0
    for m in masks:  # each limit on its own: the flattest one is the evidence
        meas, pred = [], []
        edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a < 3:
                continue
            meas.append(y[a:b] - y[a:b].mean())
            pred.append(y_hat[a:b] - y_hat[a:b].mean())
        if not meas:
            continue
        p = float(np.sqrt(np.mean(np.concatenate(pred) ** 2)))
        q = float(np.sqrt(np.mean(np.concatenate(meas) ** 2)))
        if p > 0:
            ratio = min(ratio, q / p)
    return _result("flat output beyond the drive limit", ratio, 0.0, ratio <= FLAT_RATIO)


def lag_signature(r: np.ndarray, y_hat: np.ndarray) -> dict[str, Any]:
    """Correlation of residual r with the rate of the prediction -d y_hat (a lag)."""
    c, z = _z(r, -np.gradient(y_hat))
    return _result("lag against the input rate", c, z)


__all__ = [
    "CATCH_ALL",
    "correlation_signature",
    "creep_signature",
    "lag_signature",
    "saturation_signature",
    "vibration_signature",
]
