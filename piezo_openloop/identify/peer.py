"""The peer: the identification a user writes in an afternoon (issue 23's standing baseline).

No project fitting code, numpy/scipy only (plus RunData); the result runs through the
same chain as ``identify``'s models (a params dict of the same format):

- **tare**: the sensor is zeroed at rest: the mean displacement over the leading samples
  (at most ``TARE_S``) of every record that starts at the rest voltage and stays there,
  subtracted from every record; the rest voltage is the first voltage of the hysteresis
  record(s);
- **hysteresis**: a plain Prandtl-Ishlinskii model y = c + sum_i w_i z_{r_i}[v] with
  ``N_OPERATORS`` play operators of thresholds r_i = i / 10 of the voltage span of the
  hysteresis record(s), i = 0..9, their states starting at the rest voltage; one
  non-negative weight per operator by NNLS and a free offset c, fitted on the records
  labelled ``hysteresis``; the chain runs its exact (analytic) inverse.  When NNLS leaves
  w_0 = 0 (the inverse needs w_0 > 0) w_0 is set to ``MIN_W0_SHARE`` of the weight sum;
- **shaper**: ZV, from the ringing after the largest voltage step in any record: the
  response from the step to the next change of the voltage (at most ``RING_S``) minus its
  linear trend; the damped frequency is the FFT peak above ``MIN_RING_HZ`` (no taper: a
  taper would hide the ringing, which lives at the start; zero-padded 16x, parabolic
  interpolation of the log magnitude) and zeta the log decrement of the successive peaks
  of the oscillation (a straight line fitted to ln |peak| while the peaks stand above
  ``PEAK_NOISE_MULTIPLE`` times the noise);
  wn = 2 pi f_d / sqrt(1 - zeta^2);
- **static gain**: the least-squares slope of the tared hysteresis record's displacement on
  its voltage (m/V);
- no creep compensation.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.optimize import nnls

from piezo_openloop.io.run_data import RunData

N_OPERATORS = 10
TARE_S = 0.2  # at most this long at rest is averaged for the tare (s)
RING_S = 0.5  # at most this long after the step is used for the ringing (s)
MIN_RING_HZ = 30.0  # FFT peak searched above this (Hz): below lie creep and trends
PEAK_NOISE_MULTIPLE = 5.0
MAX_PEAKS = 12
MIN_W0_SHARE = 1e-3


def play_outputs(v: np.ndarray, thresholds: np.ndarray, z0: float) -> np.ndarray:
    """Play operator outputs (one row per threshold, V) of input ``v`` (V), every state
    starting at ``z0``; exact, evaluated per monotone stretch of v."""
    v = np.asarray(v, dtype=float)
    r = np.asarray(thresholds, dtype=float)[:, None]
    z = np.empty((r.size, v.size))
    state = np.clip(np.full(r.shape, float(z0)), v[0] - r, v[0] + r)
    z[:, :1] = state
    d = np.sign(np.diff(v))
    # boundaries where the direction changes (a flat sample keeps the last direction)
    moving = np.flatnonzero(d)
    if moving.size == 0:
        z[:, 1:] = state
        return z
    last = np.maximum.accumulate(np.where(d != 0, np.arange(d.size), 0))
    last[: moving[0]] = moving[0]
    d = d[last]
    edges = np.concatenate([[1], np.flatnonzero(d[1:] != d[:-1]) + 2, [v.size]])
    for a, b in itertools.pairwise(edges):
        seg = v[None, a:b]
        if d[a - 1] > 0:
            z[:, a:b] = np.maximum(state, seg - r)
        else:
            z[:, a:b] = np.minimum(state, seg + r)
        state = z[:, b - 1 : b]
    return z


def _tare(records: Sequence[tuple[str | None, RunData]], v_rest: float) -> float:
    """Mean displacement (m) over the leading at-rest samples of the records at rest."""
    parts = []
    for _, run in records:
        v, y = np.asarray(run.voltage, float), np.asarray(run.displacement, float)
        if not np.isclose(v[0], v_rest, atol=1e-9):
            continue
        n_max = max(1, round(TARE_S * float(run.sample_rate_hz)))
        moved = np.flatnonzero(~np.isclose(v[:n_max], v_rest, atol=1e-9))
        parts.append(y[: moved[0] if moved.size else n_max])
    if not parts:
        raise ValueError("peer: no record starts at the rest voltage (nothing to tare on)")
    return float(np.mean(np.concatenate(parts)))


def fit_pi(v: np.ndarray, y: np.ndarray, v_rest: float) -> dict[str, Any]:
    """Plain PI params (type ``pi``) fitted by NNLS on one voltage (V) -> displacement (m)
    record (module docstring)."""
    span = float(np.ptp(v))
    r = span * np.arange(N_OPERATORS) / N_OPERATORS
    z = play_outputs(v, r, v_rest)
    scale = span  # columns of order 1 for NNLS
    a = np.column_stack([z.T / scale, np.ones(v.size), -np.ones(v.size)])
    sol, _ = nnls(a, y / 1e-6)  # displacement in um: weights of order 1
    w = sol[:N_OPERATORS] * 1e-6 / scale
    if w[0] <= 0:
        w[0] = MIN_W0_SHARE * max(float(w.sum()), 1e-30)
    return {
        "type": "pi",
        "thresholds": [float(x) for x in r],
        "weights": [float(x) for x in w],
        "offset": float((sol[N_OPERATORS] - sol[N_OPERATORS + 1]) * 1e-6),
        "initial_state": [float(v_rest)] * N_OPERATORS,
    }


def _largest_step(records: Sequence[tuple[str | None, RunData]]):
    best = None
    for _, run in records:
        v = np.asarray(run.voltage, float)
        if v.size < 3:
            continue
        k = int(np.argmax(np.abs(np.diff(v)))) + 1
        size = abs(float(v[k] - v[k - 1]))
        if best is None or size > best[0]:
            best = (size, run, k)
    return best


def ring_mode(t: np.ndarray, y: np.ndarray, fs: float) -> tuple[float, float]:
    """(wn rad/s, zeta) of the ringing ``y`` (m) on ``t`` (s) after a step (module
    docstring: FFT peak of the detrended response, log decrement of its peaks)."""
    x = y - np.polyval(np.polyfit(t, y, 1), t)
    n = x.size
    nfft = 16 * int(2 ** np.ceil(np.log2(n)))
    spec = np.abs(np.fft.rfft(x, nfft))  # no taper: the ringing lives at the start
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    band = np.flatnonzero(f >= MIN_RING_HZ)
    i = int(band[np.argmax(spec[band])])
    if 0 < i < spec.size - 1:
        la, lb, lc = np.log(spec[i - 1 : i + 2] + 1e-300)
        denom = la - 2 * lb + lc
        shift = 0.5 * (la - lc) / denom if denom != 0 else 0.0
    else:
        shift = 0.0
    fd = float(f[i] + shift * (f[1] - f[0]))
    # log decrement: successive maxima of |x|, one per half period
    half = max(1, round(fs / (2 * fd)))
    tail = x[n // 2 :]
    noise = float(np.std(tail - np.convolve(tail, np.ones(half) / half, "same"))) + 1e-15
    peaks = []
    for s in range(0, n - half, half):
        seg = np.abs(x[s : s + half])
        if seg.max() < PEAK_NOISE_MULTIPLE * noise or len(peaks) >= 2 * MAX_PEAKS:
            break
        peaks.append(float(seg.max()))
    if len(peaks) >= 3:
        slope = np.polyfit(np.arange(len(peaks)), np.log(peaks), 1)[0]
        delta = max(-2.0 * float(slope), 1e-4)  # per full period (two half periods)
    else:
        delta = 0.5
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    return float(2 * np.pi * fd / np.sqrt(1 - zeta**2)), float(zeta)


def identify_peer(records: Sequence[tuple[str | None, RunData]]) -> dict[str, Any]:
    """Params (``hysteresis`` pi, ``shaper`` zv, ``static_gain_m_per_v``) from labelled
    records [(part, RunData)], the peer's way (module docstring)."""
    hyst = [(p, r) for p, r in records if p == "hysteresis"]
    if not hyst:
        raise ValueError("peer: no record labelled 'hysteresis'")
    v_rest = float(np.asarray(hyst[0][1].voltage)[0])
    tare = _tare(records, v_rest)
    v = np.concatenate([np.asarray(r.voltage, float) for _, r in hyst])
    y = np.concatenate([np.asarray(r.displacement, float) for _, r in hyst]) - tare
    params: dict[str, Any] = {"hysteresis": fit_pi(v, y, v_rest)}
    vc = v - v.mean()
    params["static_gain_m_per_v"] = float(vc @ (y - y.mean()) / (vc @ vc))
    step = _largest_step(records)
    if step is not None:
        _, run, k = step
        fs = float(run.sample_rate_hz)
        v_run = np.asarray(run.voltage, float)
        moved = np.flatnonzero(v_run[k + 1 :] != v_run[k])
        end = min(k + 1 + (int(moved[0]) if moved.size else v_run.size), k + round(RING_S * fs))
        wn, zeta = ring_mode(run.time[k:end], np.asarray(run.displacement, float)[k:end], fs)
        params["shaper"] = {"type": "zv", "wn": wn, "zeta": zeta}
    return params


__all__ = ["fit_pi", "identify_peer", "play_outputs", "ring_mode"]
