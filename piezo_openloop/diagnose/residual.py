"""Residual statistics: where and how a model and a measurement disagree.

The standard residual tests of system identification (Ljung, *System Identification*,
2nd ed., s.16.6): the autocorrelation of the residual (whiteness, Ljung-Box statistic)
and its cross-correlation with the input (independence from past inputs), both
chi-square tests.  Plus the effective number of independent samples of a coloured
residual (integrated autocorrelation time), which scales the information criterion of
:mod:`.workflow`, and the disagreement map of issue 7 (windows, amplitude ranges,
rising vs falling motion, frequency bands, correlations).  Arrays in SI units (m, V, s).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy import signal, stats


def rms(x: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root mean square of ``x`` (over ``mask`` if given), unit of x."""
    x = np.asarray(x, dtype=float)
    if mask is not None:
        x = x[mask]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Normalised autocorrelation rho_0..rho_max_lag of ``x`` (mean removed), by FFT."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = x.size
    max_lag = int(min(max_lag, n - 1))
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(x, nfft)
    acf = np.fft.irfft(f * np.conj(f), nfft)[: max_lag + 1]
    return acf / acf[0] if acf[0] > 0 else np.zeros(max_lag + 1)


def correlation_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time tau = 1 + 2 sum rho_k (samples), >= 1.

    Summed up to the first non-positive rho_k (the initial positive sequence), at most
    n / 4 lags: a white residual gives about 1, a slow drift about its duration.
    """
    n = np.asarray(x).size
    rho = autocorrelation(x, max(1, n // 4))[1:]
    stop = np.nonzero(rho <= 0)[0]
    rho = rho[: stop[0]] if stop.size else rho
    return float(max(1.0, 1.0 + 2.0 * np.sum(rho)))


def effective_samples(x: np.ndarray, n: int | None = None) -> float:
    """n / correlation_time(x): the independent samples a coloured residual is worth."""
    n = np.asarray(x).size if n is None else int(n)
    return max(2.0, n / correlation_time(x))


def whiteness_test(r: np.ndarray, lags: int = 20) -> dict[str, float]:
    """Ljung-Box Q = n (n + 2) sum_k rho_k^2 / (n - k), k = 1..lags; p from chi2(lags)."""
    r = np.asarray(r, dtype=float)
    n = r.size
    lags = int(min(lags, n - 2))
    rho = autocorrelation(r, lags)[1:]
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return {"statistic": q, "p_value": float(stats.chi2.sf(q, lags)), "lags": lags}


def independence_test(r: np.ndarray, u: np.ndarray, lags: int = 20) -> dict[str, float]:
    """Cross-correlation test of r against past inputs (Ljung s.16.6).

    ``u`` is first differenced (a drive voltage is far from white, its increments much
    less so); S = n sum_{k=0..lags} rho_ru(k)^2, p from chi2(lags + 1).
    """
    r = np.asarray(r, dtype=float)
    du = np.diff(np.asarray(u, dtype=float), prepend=float(u[0]))
    r = r - r.mean()
    du = du - du.mean()
    n = r.size
    den = np.sqrt(np.sum(r * r) * np.sum(du * du))
    if den == 0:
        return {"statistic": 0.0, "p_value": 1.0, "lags": int(lags)}
    lags = int(min(lags, n - 2))
    rho = np.array([np.sum(r[k:] * du[: n - k]) for k in range(lags + 1)]) / den
    s = float(n * np.sum(rho**2))
    return {"statistic": s, "p_value": float(stats.chi2.sf(s, lags + 1)), "lags": lags}


def noise_floor(y: np.ndarray) -> float:
    """Sensor noise estimate (m) from second differences: 1.4826 MAD / sqrt(6).

    White noise of std s gives second differences of std s sqrt(6); the median absolute
    deviation ignores the few large differences of steps and reversals.
    """
    d2 = np.diff(np.asarray(y, dtype=float), 2)
    if d2.size == 0:
        return 0.0
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / np.sqrt(6.0)


def window_edges(n: int, count: int) -> np.ndarray:
    """Sample indices splitting n samples into ``count`` nearly equal windows."""
    count = int(max(1, min(count, n)))
    return np.linspace(0, n, count + 1).round().astype(int)


def window_rms(t: np.ndarray, r: np.ndarray, count: int) -> list[dict[str, float]]:
    """RMS of ``r`` in ``count`` equal windows: [{t_start, t_end, rms}] (s, unit of r)."""
    e = window_edges(r.size, count)
    return [
        {"t_start": float(t[a]), "t_end": float(t[b - 1]), "rms": rms(r[a:b])}
        for a, b in itertools.pairwise(e)
        if b > a
    ]


def time_since_event(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Seconds since the last step or reversal of ``v`` (the creep clock).

    A step is a jump much larger than the typical increment (10 x median |dv| and 1 %
    of the range); a reversal a sign change of the smoothed increment.
    """
    dv = np.diff(v, prepend=v[0])
    big = np.abs(dv) > max(10.0 * float(np.median(np.abs(dv))), 0.01 * float(np.ptp(v)))
    sgn = np.sign(dv)
    nz = sgn != 0
    last = np.maximum.accumulate(np.where(nz, np.arange(sgn.size), 0))
    sgn_ff = sgn[last]
    rev = np.zeros_like(big)
    rev[1:] = (sgn_ff[1:] * sgn_ff[:-1]) < 0
    event = big | rev
    event[0] = True
    idx = np.maximum.accumulate(np.where(event, np.arange(v.size), 0))
    ts = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    return t - t[idx] + ts


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    den = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    return float(np.sum(a * b) / den) if den > 0 else 0.0


def band_fractions(r: np.ndarray, fs: float, n_bands: int = 6) -> list[dict[str, float]]:
    """Fraction of the residual's power in log-spaced frequency bands (Welch), Hz."""
    nper = int(min(r.size, max(64, r.size // 8)))
    f, p = signal.welch(r - np.mean(r), fs=fs, nperseg=nper)
    f, p = f[1:], p[1:]
    total = float(np.sum(p))
    edges = np.geomspace(f[0], f[-1] * 1.0001, n_bands + 1)
    out = []
    for lo, hi in itertools.pairwise(edges):
        sel = (f >= lo) & (f < hi)
        out.append(
            {
                "f_low_hz": float(lo),
                "f_high_hz": float(hi),
                "power_fraction": float(np.sum(p[sel]) / total) if total > 0 else 0.0,
            }
        )
    return out


def disagreement_map(
    t: np.ndarray,
    v: np.ndarray,
    y_hat: np.ndarray,
    r: np.ndarray,
    temperature: np.ndarray | None,
    fs: float,
    n_windows: int = 10,
    lags: int = 20,
) -> dict[str, Any]:
    """Where and how the residual ``r`` = measured - ``y_hat`` (m) is large (issue 7 s.2).

    Windows in time, ranges of the predicted displacement, rising vs falling input,
    frequency bands, and the residual's correlation with the input rate, log time since
    the last step, the temperature and the prediction itself; the whiteness and
    independence tests.  All plain floats (JSON).
    """
    dv = np.gradient(v, t) if v.size > 1 else np.zeros_like(v)
    q = np.quantile(y_hat, np.linspace(0, 1, 6))
    ranges = []
    for lo, hi in itertools.pairwise(q):
        sel = (y_hat >= lo) & (y_hat <= hi)
        if np.any(sel):
            ranges.append({"y_low_m": float(lo), "y_high_m": float(hi), "rms": rms(r[sel])})
    rising, falling = dv > 0, dv < 0
    direction = {
        "rising_mean": float(np.mean(r[rising])) if np.any(rising) else 0.0,
        "falling_mean": float(np.mean(r[falling])) if np.any(falling) else 0.0,
        "rising_rms": rms(r[rising]) if np.any(rising) else 0.0,
        "falling_rms": rms(r[falling]) if np.any(falling) else 0.0,
    }
    corr = {
        "input_rate": _corr(r, dv),
        "abs_input_rate": _corr(r, np.abs(dv)),
        "log_time_since_step": _corr(r, np.log10(time_since_event(t, v))),
        "prediction": _corr(r, y_hat),
        "temperature": _corr(r, temperature) if temperature is not None else 0.0,
    }
    return {
        "windows": window_rms(t, r, n_windows),
        "amplitude_ranges": ranges,
        "direction": direction,
        "bands": band_fractions(r, fs),
        "correlation": corr,
        "whiteness": whiteness_test(r, lags),
        "independence": independence_test(r, v, lags),
        "correlation_time_samples": correlation_time(r),
    }
