"""Local events from the event itself (issue 28): fast changes, what the residual does after.

An event is a fast change of the drive (a clean step, :func:`.events.find_steps`, or an
edge smeared over a few samples: the drive moves at least ``EDGE_RANGE_FRACTION`` of its
range within ``EDGE_S``) or, where the drive has no clean step there, a fast change of
the measured output (at least ``EDGE_RANGE_FRACTION`` of its range within ``EDGE_S``).
Each event's window runs from the event to where the residual's fast part (the residual
minus its moving mean over ``FAST_SPAN_S``) falls back to ``RING_ABOVE`` x its median
over the record, at least ``MIN_WINDOW_SAMPLES`` samples, at most to the next event.

:func:`local_events` gives, for each event, the residual's local spectrum (the largest
peak of its periodogram in the window and that peak over the periodogram's median) and
its decay (the 1/e time of the fast part's envelope, from a least-squares line through
the log of its moving RMS); the windows are the validation units of the local effects
(``vibration``: :mod:`.search`).  Arrays in SI units (s, V, m), indices into them.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from piezo_openloop.diagnose.events import find_steps

EDGE_S = 0.002  # a fast change happens within this time (s)
EDGE_RANGE_FRACTION = 0.1  # and moves at least this fraction of the signal's range
FAST_SPAN_S = 0.01  # the residual's moving mean over this span is its slow part (s)
RING_ABOVE = 3.0  # the fast part's moving RMS above this x its median: still ringing
MIN_WINDOW_SAMPLES = 64
MIN_EDGE_SAMPLES = 2  # an edge spans at least this many samples (one is a step)
SMEAR_S = 0.004  # an output event needs the drive to move within this time (s) before it
SMEAR_RANGE_FRACTION = 0.05  # by at least this fraction of its range (a smeared edge)
EDGE_SETTLED = 0.05  # a smeared edge has ended within this fraction of its jump
LOCAL_PEAK_RATIO = 10.0  # a local spectral peak: this many x the window's median


def _moving(x: np.ndarray, k: int) -> np.ndarray:
    """Centred moving mean of x over k samples (k odd, edges by shorter windows)."""
    k = max(1, int(k) | 1)
    c = np.concatenate([[0.0], np.cumsum(x)])
    n = x.size
    lo = np.clip(np.arange(n) - k // 2, 0, n)
    hi = np.clip(np.arange(n) + k // 2 + 1, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)


def _fast_edges(x: np.ndarray, m: int) -> np.ndarray:
    """Starts of the runs where x changes by at least EDGE_RANGE_FRACTION of its range
    within m samples (first index of each run)."""
    span = float(np.ptp(x)) if x.size else 0.0
    if x.size <= m or span <= 0:
        return np.empty(0, dtype=int)
    d = np.abs(x[m:] - x[:-m])
    big = np.flatnonzero(d >= EDGE_RANGE_FRACTION * span)
    if big.size == 0:
        return big
    keep = np.concatenate([[True], np.diff(big) > m])
    return big[keep]


def find_events(v: np.ndarray, y: np.ndarray, fs: float) -> np.ndarray:
    """Sample indices of the events (module docstring): the drive's steps, its smeared
    edges, and the output's fast changes where the drive has no clean step; sorted, one
    per ``EDGE_S``."""
    v, y = np.asarray(v, dtype=float), np.asarray(y, dtype=float)
    m = max(MIN_EDGE_SAMPLES, round(EDGE_S * fs))
    w = max(m, round(SMEAR_S * fs))
    out = [int(k) for k in find_steps(v)]
    for k in _fast_edges(v, m):
        if not any(abs(int(k) - s) <= 2 * m for s in out):
            out.append(int(k))
    span_v = float(np.ptp(v)) if v.size else 0.0
    for k in _fast_edges(np.nan_to_num(y), m):
        if any(abs(int(k) - s) <= 2 * m for s in out):
            continue
        a, b = max(0, int(k) - w), min(v.size, int(k) + 2 * m)
        if span_v > 0 and np.ptp(v[a:b]) >= SMEAR_RANGE_FRACTION * span_v:  # a smeared edge
            out.append(int(k))
    return np.array(sorted(out), dtype=int)


def fast_part(r: np.ndarray, fs: float) -> np.ndarray:
    """The residual minus its moving mean over FAST_SPAN_S (m): what rings, not the level."""
    r = np.asarray(r, dtype=float)
    return r - _moving(r, max(5, round(FAST_SPAN_S * fs)))


def _envelope(r: np.ndarray, fs: float) -> np.ndarray:
    """Moving RMS (over a fifth of FAST_SPAN_S) of the residual's fast part (m)."""
    f = fast_part(r, fs)
    return np.sqrt(_moving(f * f, max(3, round(0.2 * FAST_SPAN_S * fs))))


def edge_end(v: np.ndarray, k: int, stop: int, fs: float) -> int:
    """First sample from event k (before ``stop``) at which the drive v (V) is within
    EDGE_SETTLED of its jump from its new level (the median of the EDGE_S after the
    edge): the end of a smeared edge (k itself for a clean step)."""
    m = max(MIN_EDGE_SAMPLES, round(EDGE_S * fs))
    if k < 1 or stop - k <= 2 * m:
        return k
    new = float(np.median(v[k + m : min(stop, k + 2 * m)]))
    jump = abs(new - float(v[k - 1]))
    if jump <= 0:
        return k
    near = np.flatnonzero(np.abs(v[k : k + 2 * m] - new) <= EDGE_SETTLED * jump)
    return k + int(near[0]) if near.size else k


def event_windows(
    r: np.ndarray, events: np.ndarray, fs: float, v: np.ndarray | None = None
) -> list[tuple[int, int]]:
    """(start, stop) sample ranges of the events' windows: from the event to the first
    sample after the envelope's peak where the envelope (:func:`_envelope`) is below
    RING_ABOVE x its quiet level (the lower of its median over the record and over the
    ``FAST_SPAN_S`` x 5 before the event), half as long again for the tail of the
    decay; at least MIN_WINDOW_SAMPLES, at most to the next event.  With the drive v,
    a window starts at the end of its edge (:func:`edge_end`): during a smeared edge the
    residual is the static model's transition, not the ringing after it."""
    n = int(np.asarray(r).size)
    if n == 0 or len(events) == 0:
        return []
    env = _envelope(r, fs)
    level = float(np.median(env))
    pre = max(MIN_WINDOW_SAMPLES, round(5 * FAST_SPAN_S * fs))
    bounds = [*(int(e) for e in events), n]
    out = []
    for a, b in itertools.pairwise(bounds):
        a = edge_end(np.asarray(v, dtype=float), a, b, fs) if v is not None else a
        quiet = level
        if a >= 8:
            quiet = min(quiet, float(np.median(env[max(0, a - pre) : a])))
        seg = env[a:b]
        top = int(np.argmax(seg)) if seg.size else 0
        below = np.flatnonzero(seg[top:] < RING_ABOVE * quiet) if quiet > 0 else np.empty(0)
        stop = a + top + int(below[0]) if below.size else b
        stop = min(b, max(a + MIN_WINDOW_SAMPLES, a + int(1.5 * (stop - a))))
        out.append((a, stop))
    return out


def window_mask(n: int, windows: list[tuple[int, int]]) -> np.ndarray:
    """Boolean mask of the samples inside the windows."""
    m = np.zeros(n, dtype=bool)
    for a, b in windows:
        m[a:b] = True
    return m


def local_events(t: np.ndarray, v: np.ndarray, y: np.ndarray, y_hat: np.ndarray, fs: float):
    """Per event (module docstring): {"t_start", "t_end" (s), "peak_hz", "peak_ratio",
    "decay_s" (1/e time of the envelope; inf when it does not decay), "rms_m" (the
    fast part's RMS in the window), "baseline_m" (its median level over the record),
    "rings" (a local spectral peak >= LOCAL_PEAK_RATIO that decays)}."""
    r = np.asarray(y, dtype=float) - np.asarray(y_hat, dtype=float)
    events = find_events(v, y, fs)
    windows = event_windows(r, events, fs, v)
    f = fast_part(r, fs)
    env = _envelope(r, fs)
    base = float(np.median(env))
    out: list[dict[str, Any]] = []
    for a, b in windows:
        seg = f[a:b]
        n_fft = max(1024, 8 * seg.size)  # zero-padded: a short window's peak located
        spec = np.abs(np.fft.rfft((seg - seg.mean()) * np.hanning(seg.size), n_fft)) ** 2
        freqs = np.fft.rfftfreq(n_fft, 1.0 / fs)
        # above two cycles per window: below, a decaying level, not a ringing
        band = freqs >= 2.0 * fs / max(seg.size, 1)
        med = float(np.median(spec[band])) if band.sum() > 2 else 0.0
        i = int(np.flatnonzero(band)[np.argmax(spec[band])]) if band.any() else 0
        ratio = float(spec[i] / med) if med > 0 else 0.0
        e = np.log(np.maximum(env[a:b], 1e-30))
        tt = np.arange(b - a) / fs
        slope = float(np.polyfit(tt, e, 1)[0]) if b - a >= 3 else 0.0
        decay = float(-1.0 / slope) if slope < 0 else float("inf")
        out.append(
            {
                "t_start": float(t[a]),
                "t_end": float(t[b - 1]),
                "peak_hz": float(freqs[i]),
                "peak_ratio": ratio,
                "decay_s": decay,
                "rms_m": float(np.sqrt(np.mean(seg * seg))),
                "baseline_m": base,
                "rings": bool(ratio >= LOCAL_PEAK_RATIO and np.isfinite(decay)),
            }
        )
    return out


__all__ = ["event_windows", "fast_part", "find_events", "local_events", "window_mask"]
