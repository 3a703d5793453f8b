"""Performance metrics, defined once and used everywhere (docs/models.md s.6).

Array in, numbers out; SI units (m, V, s).  Every function takes plain 1-D arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

ArrayLike = Sequence[float] | np.ndarray


def _vec(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D array, got shape {arr.shape}")
    return arr


def _same_length(a: np.ndarray, b: np.ndarray, na: str, nb: str) -> None:
    if a.size != b.size:
        raise ValueError(f"{nb}: length {b.size} differs from {na} length {a.size}")


def fit_percent(y: ArrayLike, y_hat: ArrayLike) -> float:
    """Fit % = 100 (1 - ||y - y_hat|| / ||y - mean(y)||) (docs/models.md s.6, NRMSE fit).

    100 is a perfect model, 0 is no better than the mean, negative is worse.
    """
    y = _vec(y, "y")
    y_hat = _vec(y_hat, "y_hat")
    _same_length(y, y_hat, "y", "y_hat")
    spread = np.linalg.norm(y - np.mean(y))
    if spread == 0.0:
        raise ValueError("y: constant measured signal, fit % is undefined")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread))


def error_range(y: ArrayLike, y_ref: ArrayLike) -> tuple[float, float]:
    """(min, max) of the tracking error y - y_ref (units of y, e.g. m)."""
    y = _vec(y, "y")
    y_ref = _vec(y_ref, "y_ref")
    _same_length(y, y_ref, "y", "y_ref")
    err = y - y_ref
    return float(np.min(err)), float(np.max(err))


def branch_directions(x: ArrayLike) -> np.ndarray:
    """+1 (rising) / -1 (falling) per sample of ``x``, from x[k] - x[k-1].

    Samples where x does not change inherit the previous direction; leading flat samples
    take the first direction that occurs (all +1 for a constant signal).
    """
    x = _vec(x, "x")
    d = np.sign(np.diff(x))
    direction = np.empty(x.size)
    direction[1:] = d
    nz = np.flatnonzero(d)
    direction[0] = d[nz[0]] if nz.size else 1.0
    # forward fill zeros
    idx = np.where(direction != 0.0, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    return direction[idx]


def branch_error_ranges(x_or_ref: ArrayLike, err: ArrayLike) -> dict[str, tuple[float, float]]:
    """Error range per branch: {"rising": (min, max), "falling": (min, max)}.

    A sample belongs to the rising branch when ``x_or_ref`` (the input or reference)
    increased into it (see :func:`branch_directions`).  A branch with no samples gives
    (nan, nan).  ``err`` is the error per sample (e.g. y - y_ref, in m).
    """
    x = _vec(x_or_ref, "x_or_ref")
    e = _vec(err, "err")
    _same_length(x, e, "x_or_ref", "err")
    direction = branch_directions(x)
    out: dict[str, tuple[float, float]] = {}
    for name, sgn in (("rising", 1.0), ("falling", -1.0)):
        sel = e[direction == sgn]
        out[name] = (float(np.min(sel)), float(np.max(sel))) if sel.size else (np.nan, np.nan)
    return out


def error_percent_of_stroke(
    y: ArrayLike, y_ref: ArrayLike, stroke: float | None = None
) -> tuple[float, float]:
    """Error range (min, max of y - y_ref) in % of the stroke.

    ``stroke`` (same unit as y) defaults to the peak-to-peak of ``y_ref``.
    """
    y_ref_arr = _vec(y_ref, "y_ref")
    if stroke is None:
        stroke = float(np.ptp(y_ref_arr))
    if not (np.isfinite(stroke) and stroke > 0):
        raise ValueError(f"stroke: must be positive, got {stroke}")
    lo, hi = error_range(y, y_ref_arr)
    return 100.0 * lo / stroke, 100.0 * hi / stroke


def _step_levels(
    t: np.ndarray,
    y: np.ndarray,
    t_step: float,
    initial: float | None,
    final: float | None,
    final_fraction: float,
) -> tuple[float, float, np.ndarray]:
    after = t >= t_step
    if not np.any(after):
        raise ValueError(f"t_step: no samples at or after t_step = {t_step}")
    if initial is None:
        before = ~after
        initial = float(np.mean(y[before])) if np.any(before) else float(y[0])
    if final is None:
        if not 0.0 < final_fraction <= 1.0:
            raise ValueError(f"final_fraction: must be in (0, 1], got {final_fraction}")
        ya = y[after]
        n = max(1, round(final_fraction * ya.size))
        final = float(np.mean(ya[-n:]))
    if final == initial:
        raise ValueError("y: final value equals initial value, step size is zero")
    return float(initial), float(final), after


def overshoot_percent(
    t: ArrayLike,
    y: ArrayLike,
    t_step: float = 0.0,
    initial: float | None = None,
    final: float | None = None,
    final_fraction: float = 0.05,
) -> float:
    """Overshoot % = 100 (peak - final) / (final - initial) (docs/models.md s.6).

    ``t`` in s; the step is at ``t_step``.  ``initial`` defaults to the mean of y before the
    step (or y[0]), ``final`` to the mean of the last ``final_fraction`` of the samples
    after it.  The peak is taken in the direction of the step, so falling steps work too;
    a response that never passes the final value gives <= 0.
    """
    t = _vec(t, "t")
    y = _vec(y, "y")
    _same_length(t, y, "t", "y")
    y0, yf, after = _step_levels(t, y, t_step, initial, final, final_fraction)
    ya = y[after]
    peak = np.max(ya) if yf > y0 else np.min(ya)
    return float(100.0 * (peak - yf) / (yf - y0))


def settling_time(
    t: ArrayLike,
    y: ArrayLike,
    band: float = 0.02,
    t_step: float = 0.0,
    initial: float | None = None,
    final: float | None = None,
    final_fraction: float = 0.05,
) -> float:
    """Time (s) from ``t_step`` until y enters and stays in final +- band |final - initial|.

    It is the time of the first sample after the last one outside the band, minus t_step
    (0 when the response never leaves the band; inf when it is outside at the last sample).
    Levels as in :func:`overshoot_percent`.
    """
    t = _vec(t, "t")
    y = _vec(y, "y")
    _same_length(t, y, "t", "y")
    if not band > 0:
        raise ValueError(f"band: must be positive, got {band}")
    y0, yf, after = _step_levels(t, y, t_step, initial, final, final_fraction)
    ta, ya = t[after], y[after]
    outside = np.flatnonzero(np.abs(ya - yf) > band * abs(yf - y0))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == ya.size - 1:
        return float("inf")
    return float(ta[last + 1] - t_step)


def _value_at(t: np.ndarray, y: np.ndarray, when: float, window: float) -> float:
    if window > 0:
        sel = np.abs(t - when) <= window / 2
        if np.any(sel):
            return float(np.mean(y[sel]))
    return float(np.interp(when, t, y))


def creep_drift(
    t: ArrayLike,
    y: ArrayLike,
    t_step: float,
    t0: float = 0.05,
    t_end: float | None = None,
    window: float = 0.0,
) -> float:
    """Creep drift = y(t_end) - y(t_step + t0) (docs/models.md s.6), units of y.

    ``t_end`` defaults to the last sample (end of the hold).  Values are linearly
    interpolated in t; with ``window`` > 0 (s) each is the mean over a window of that
    width centred on the instant (to average sensor noise).
    """
    t = _vec(t, "t")
    y = _vec(y, "y")
    _same_length(t, y, "t", "y")
    if t_end is None:
        t_end = float(t[-1])
    if not t[0] <= t_step + t0 <= t_end <= t[-1]:
        raise ValueError(
            f"t_end: need t[0] <= t_step + t0 <= t_end <= t[-1], got t_step={t_step}, "
            f"t0={t0}, t_end={t_end}"
        )
    return _value_at(t, y, t_end, window) - _value_at(t, y, t_step + t0, window)


def reversal_fraction(u: ArrayLike) -> float:
    """Share of a signal's steps that turn back (sign change between successive nonzero
    steps), 0..1: about 0.5 for noise, 0 for a monotone signal (e.g. a drive in V).
    Nan when fewer than two nonzero steps."""
    du = np.diff(_vec(u, "u"))
    du = du[du != 0]
    if du.size < 2:
        return float("nan")
    return float(np.mean(np.sign(du[1:]) != np.sign(du[:-1])))


def residual_vibration_amplitude(
    t: ArrayLike, y: ArrayLike, t_from: float, wn: float, zeta: float, periods: int = 3
) -> tuple[float, float]:
    """Residual vibration: (A_res, its standard error) in m, the amplitude of the
    oscillation at a mode (``wn`` rad/s, ``zeta``) after ``t_from`` (s), as the
    input-shaping literature measures it (Singer & Seering 1990).

    ``y`` (m) over ``periods`` damped periods from ``t_from`` is fitted by least squares
    with ``c0 + c1 tau + exp(-zeta wn tau) (a cos wd tau + b sin wd tau)``, tau = t -
    t_from (the constant and the slope take the settled value and the drift), and
    A_res = sqrt(a^2 + b^2), the envelope at ``t_from``; its standard error from the fit
    residuals by the delta method.  The residual vibration of a shaped step in % is
    100 A_res(shaped) / A_res(unshaped) over the same window (t_from after the
    shaper's last tap).
    """
    t, y = _vec(t, "t"), _vec(y, "y")
    _same_length(t, y, "t", "y")
    wd = wn * np.sqrt(1 - zeta**2)
    sel = (t >= t_from) & (t < t_from + periods * 2 * np.pi / wd)
    tau = t[sel] - t_from
    if tau.size < 8:
        raise ValueError("t: fewer than 8 samples in the residual-vibration window")
    env = np.exp(-zeta * wn * tau)
    basis = np.column_stack(
        [np.ones_like(tau), tau, env * np.cos(wd * tau), env * np.sin(wd * tau)]
    )
    coef, *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    res = y[sel] - basis @ coef
    dof = max(tau.size - basis.shape[1], 1)
    cov = np.linalg.inv(basis.T @ basis) * float(res @ res) / dof
    a, b = coef[2], coef[3]
    amp = float(np.hypot(a, b))
    # delta method: d amp / d(a, b) = (a, b) / amp
    grad = np.array([a, b]) / amp if amp > 0 else np.array([1.0, 0.0])
    se = float(np.sqrt(max(grad @ cov[2:, 2:] @ grad, 0.0)))
    return amp, se


def resonance_peak_db(freqs: ArrayLike, gains: ArrayLike, static_gain: float) -> float:
    """Resonance peak of a harmonic response: 20 log10(max gain / static_gain), in dB."""
    f = _vec(freqs, "freqs")
    g = _vec(gains, "gains")
    _same_length(f, g, "freqs", "gains")
    if not static_gain > 0:
        raise ValueError(f"static_gain: must be positive, got {static_gain}")
    return float(20.0 * np.log10(np.max(np.abs(g)) / static_gain))


def harmonic_response(
    t: ArrayLike,
    u: ArrayLike,
    y: ArrayLike,
    freqs: ArrayLike,
    segments: Sequence[tuple[float, float]] | None = None,
    settle_fraction: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Gain |Y/U| and phase (rad) per frequency of a stepped-sine record.

    ``freqs`` in Hz, one per segment.  ``segments`` lists (t_start, t_end) in s for each
    frequency; by default the record is split into len(freqs) consecutive segments of
    equal duration (a stepped sweep with equal dwell).  In each segment the first
    ``settle_fraction`` is discarded (transient), then u and y are each fitted by least
    squares with c + a sin(2 pi f t) + b cos(2 pi f t); gain = amp_y / amp_u and
    phase = phase_y - phase_u wrapped to (-pi, pi].
    """
    t = _vec(t, "t")
    u = _vec(u, "u")
    y = _vec(y, "y")
    _same_length(t, u, "t", "u")
    _same_length(t, y, "t", "y")
    f = _vec(freqs, "freqs")
    if np.any(f <= 0):
        raise ValueError("freqs: frequencies must be positive (Hz)")
    if not 0.0 <= settle_fraction < 1.0:
        raise ValueError(f"settle_fraction: must be in [0, 1), got {settle_fraction}")
    if segments is None:
        edges = np.linspace(t[0], t[-1], f.size + 1)
        segments = [(edges[i], edges[i + 1]) for i in range(f.size)]
    if len(segments) != f.size:
        raise ValueError(f"segments: {len(segments)} segments for {f.size} frequencies")
    gains = np.empty(f.size)
    phases = np.empty(f.size)
    for i, (fi, (ta, tb)) in enumerate(zip(f, segments, strict=True)):
        t_from = ta + settle_fraction * (tb - ta)
        sel = (t >= t_from) & (t <= tb)
        if np.count_nonzero(sel) < 4:
            raise ValueError(f"segments: segment {i} ({ta}..{tb} s) has fewer than 4 samples")
        w = 2 * np.pi * fi * t[sel]
        basis = np.column_stack([np.sin(w), np.cos(w), np.ones_like(w)])
        cu = np.linalg.lstsq(basis, u[sel], rcond=None)[0]
        cy = np.linalg.lstsq(basis, y[sel], rcond=None)[0]
        amp_u = np.hypot(cu[0], cu[1])
        if amp_u == 0.0:
            raise ValueError(f"u: no sine at {fi} Hz in segment {i}")
        gains[i] = np.hypot(cy[0], cy[1]) / amp_u
        dphi = np.arctan2(cy[1], cy[0]) - np.arctan2(cu[1], cu[0])
        phases[i] = -((-dphi + np.pi) % (2 * np.pi) - np.pi)
    return gains, phases


SATURATION_TOLERANCE_V = 1e-6  # a sample within this of a driver limit sits at it (V)


def saturation_shares(
    voltage: ArrayLike, v_min: float, v_max: float, tol: float = SATURATION_TOLERANCE_V
) -> dict[str, float]:
    """Share (0..1) of the drive samples at each driver limit (docs/interfaces.md "Driver").

    ``voltage``: drive voltage after the driver (V); ``v_min``/``v_max``: its range limits
    (V).  Returns {"v_min": share at or below v_min + tol, "v_max": share at or above
    v_max - tol}: a compensator whose drive sits at a limit is not applied there.
    """
    v = _vec(voltage, "voltage")
    if not v_min < v_max:
        raise ValueError(f"v_min {v_min!r} must be below v_max {v_max!r}")
    if v.size == 0:
        return {"v_min": 0.0, "v_max": 0.0}
    return {
        "v_min": float(np.mean(v <= v_min + tol)),
        "v_max": float(np.mean(v >= v_max - tol)),
    }


def saturation_warning(shares: dict[str, float], v_min: float, v_max: float) -> str | None:
    """One line naming the limits the drive sits at (None when it never does)."""
    hit = [
        f"{100 * shares[k]:.3g} % of samples at {k} = {lim:g} V"
        for k, lim in (("v_min", v_min), ("v_max", v_max))
        if shares[k] > 0
    ]
    if not hit:
        return None
    return "warning: drive saturated: " + "; ".join(hit) + " (widen the driver limits or the range)"


def limit_excess(command: ArrayLike, v_min: float, v_max: float) -> dict[str, float]:
    """How far a command (V, before the driver) leaves the driver's range [v_min, v_max].

    Returns {"samples": n, "count": samples beyond, "share": count / n (0..1),
    "max_excess_v": the largest distance beyond a limit (V, 0 when none), "index": its
    sample, "side": +1 above v_max, -1 below v_min, 0 when none}.
    """
    c = _vec(command, "command")
    if not v_min < v_max:
        raise ValueError(f"v_min {v_min!r} must be below v_max {v_max!r}")
    over = np.maximum(c - v_max, v_min - c)  # > 0 beyond a limit
    beyond = over > 0.0
    count = int(np.count_nonzero(beyond))
    out: dict[str, float] = {"samples": int(c.size), "count": count, "share": 0.0}
    if count == 0:
        return {**out, "max_excess_v": 0.0, "index": -1, "side": 0}
    k = int(np.argmax(over))
    side = 1 if c[k] > v_max else -1
    return {
        **out,
        "share": count / c.size,
        "max_excess_v": float(over[k]),
        "index": k,
        "side": side,
    }
