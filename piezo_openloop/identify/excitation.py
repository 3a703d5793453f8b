"""Identification from any informative record (no ROS import).

docs/models.md s.3 and s.4 ask for one step from rest; a lab records step trains,
staircases, sweeps, PRBS or multisines, starting anywhere.

- Dynamics (:func:`fit_mode`): the second-order mode G(s) = K wn^2 / (s^2 + 2 zeta wn s
  + wn^2) driven by u (m, the displacement the static model predicts for the applied
  voltage) is fitted on the whole record at once, whatever the excitation: the model
  is simulated ZOH-exact from the equilibrium at u[0] (the record may start anywhere),
  plus an output offset.  Start: the best of a grid of wn (``GRID_POINTS`` values from
  fs / 400 to fs / 8) and zeta in ``GRID_ZETAS`` with K and the offset by linear least
  squares; then ``scipy.optimize.least_squares`` on log wn, zeta, K, offset.
  Uncertainty: 1-sigma of wn and zeta from the Jacobian at the optimum,
  cov = s^2 (J^T J)^-1 with s^2 the residual variance (white-residual assumption, so a
  lower bound).  A record is informative when sigma(wn) / wn <= ``MAX_REL_SIGMA_WN``
  and the mode explains the data: the residual sum of squares of the static fit
  y = K u + c is at least ``MIN_RSS_RATIO`` times that of the mode fit (a slow record
  fits as well without the mode, and then says nothing about it), and the input has
  power near the mode: at least ``MIN_EXCITATION_SHARE`` of the power of its increments
  lies at or above half the fitted frequency (:func:`excitation_share`; otherwise the
  "mode" only mimics a phase lag of the slow record).
- Creep (:func:`longest_hold`): the longest hold of the voltage anywhere in a record
  (a stretch where a play operator of threshold ``HOLD_BAND`` of the voltage range does
  not move), with the level before it: that window is a step and its hold.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from piezo_openloop.core.dynamics import SecondOrderModel
from piezo_openloop.core.hysteresis.play import play_operator
from piezo_openloop.core.metrics import fit_percent

GRID_POINTS = 40
GRID_ZETAS = (0.01, 0.05, 0.2)
MAX_REL_SIGMA_WN = 0.1
MIN_RSS_RATIO = 1.5
MIN_EXCITATION_SHARE = 0.05
HOLD_BAND = 0.025  # half width of a hold, share of the voltage range


def _simulate(wn: float, zeta: float, u: np.ndarray, ts: float) -> np.ndarray:
    """Unit-gain mode driven by ``u`` from the equilibrium at u[0] (unit of u)."""
    blk = SecondOrderModel(wn, max(zeta, 0.0), 1.0).to_discrete(ts)
    blk.set_steady_state(float(u[0]))
    return blk.process(u)


def fit_mode(
    u: np.ndarray, y: np.ndarray, sample_period: float
) -> tuple[SecondOrderModel, float, dict[str, float]]:
    """Fit the mode on the whole record (module docstring); (model, fit %, sigmas).

    ``u``: predicted quasi-static displacement (m), ``y``: measured displacement (m),
    ``sample_period`` Ts (s).  Sigmas: {"wn": rad/s, "zeta": 1, "rel_wn": sigma/wn}.
    Raises ValueError when u is constant.
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.size < 10:
        raise ValueError("u, y: need two 1-D records of equal length >= 10")
    if float(np.ptp(u)) == 0:
        raise ValueError("u: the input is constant, nothing excites the mode")
    ts = float(sample_period)
    fs = 1.0 / ts
    best = (np.inf, 0.0, 0.0)
    for f in np.geomspace(fs / 400.0, fs / 8.0, GRID_POINTS):
        for zeta in GRID_ZETAS:
            s = _simulate(2 * np.pi * f, zeta, u, ts)
            a = np.column_stack([s, np.ones_like(s)])
            coef, *_ = np.linalg.lstsq(a, y, rcond=None)
            cost = float(np.sum((a @ coef - y) ** 2))
            if cost < best[0]:
                best = (cost, 2 * np.pi * f, zeta)
    _, wn0, zeta0 = best
    s0 = _simulate(wn0, zeta0, u, ts)
    (k0, off0), *_ = np.linalg.lstsq(np.column_stack([s0, np.ones_like(s0)]), y, rcond=None)

    def model_out(p: np.ndarray) -> np.ndarray:
        return p[3] + p[2] * _simulate(float(np.exp(p[0])), float(p[1]), u, ts)

    upper_wn = np.log(np.pi * fs * 0.999)
    p0 = np.array([min(np.log(wn0), upper_wn - 1e-6), zeta0, k0, off0])
    lower = [np.log(wn0) - 1.5, 0.0, -np.inf, -np.inf]
    upper = [min(np.log(wn0) + 1.5, upper_wn), 5.0, np.inf, np.inf]
    sol = optimize.least_squares(
        lambda p: model_out(p) - y, p0, bounds=(lower, upper), x_scale="jac"
    )
    wn, zeta, gain = float(np.exp(sol.x[0])), float(sol.x[1]), float(sol.x[2])
    sigmas = _sigmas(sol.fun, sol.jac, wn)
    a = np.column_stack([u, np.ones_like(u)])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    rss_static = float(np.sum((a @ coef - y) ** 2))
    rss_mode = float(sol.fun @ sol.fun)
    sigmas["rss_ratio"] = rss_static / rss_mode if rss_mode > 0 else float("inf")
    sigmas["excitation_share"] = excitation_share(u, 0.5 * wn / (2 * np.pi), ts)
    return SecondOrderModel(wn, zeta, gain), fit_percent(y, model_out(sol.x)), sigmas


def excitation_share(u: np.ndarray, f_hz: float, sample_period: float) -> float:
    """Share (0..1) of the power of the input's increments du at frequencies >= ``f_hz``:
    a step or PRBS excites every frequency, a slow sine none above its own."""
    du = np.diff(np.asarray(u, dtype=float))
    if du.size < 2:
        return 0.0
    power = np.abs(np.fft.rfft(du)) ** 2
    freqs = np.fft.rfftfreq(du.size, float(sample_period))
    total = float(np.sum(power))
    return float(np.sum(power[freqs >= f_hz]) / total) if total > 0 else 0.0


def _sigmas(res: np.ndarray, jac: np.ndarray, wn: float) -> dict[str, float]:
    """1-sigma of wn (rad/s) and zeta from residuals and the Jacobian in (log wn, zeta,
    K, offset): cov = s^2 (J^T J)^+."""
    s2 = float(res @ res) / max(1, res.size - jac.shape[1])
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    sig_logwn = float(np.sqrt(max(cov[0, 0], 0.0)))
    return {"wn": wn * sig_logwn, "zeta": float(np.sqrt(max(cov[1, 1], 0.0))), "rel_wn": sig_logwn}


def mode_sigmas(
    model: SecondOrderModel, u: np.ndarray, y: np.ndarray, sample_period: float
) -> dict[str, float]:
    """The 1-sigma of :func:`fit_mode` for a mode fitted elsewhere (offset by least
    squares, Jacobian by central differences)."""
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    ts = float(sample_period)

    def out(p: np.ndarray) -> np.ndarray:
        return p[3] + p[2] * _simulate(float(np.exp(p[0])), float(p[1]), u, ts)

    s = _simulate(model.wn, model.zeta, u, ts)
    off = float(np.mean(y - model.gain * s))
    p = np.array([np.log(model.wn), model.zeta, model.gain, off])
    steps = np.array([1e-5, 1e-5, 1e-6 * max(abs(model.gain), 1e-12), 1e-6 * (np.ptp(y) or 1.0)])
    jac = np.empty((y.size, 4))
    for i in range(4):
        dp = np.zeros(4)
        dp[i] = steps[i]
        jac[:, i] = (out(p + dp) - out(p - dp)) / (2 * steps[i])
    return _sigmas(out(p) - y, jac, model.wn)


def longest_hold(t: np.ndarray, x: np.ndarray) -> tuple[int, int, int] | None:
    """(first sample of the level before, first sample of the hold, last sample of the
    hold) of the longest voltage hold that follows another level, or None."""
    span = float(np.ptp(x))
    if span == 0:
        return None
    z = play_operator(x, HOLD_BAND * span, float(x[0]))
    moving = np.concatenate([[False], np.diff(z) != 0])
    starts = np.flatnonzero(np.diff(np.concatenate([[1], moving.astype(int)])) == -1)
    ends = np.flatnonzero(np.diff(np.concatenate([moving.astype(int), [1]])) == 1)
    segs = list(zip(starts, ends, strict=True))
    best = None
    for i in range(1, len(segs)):
        a, b = segs[i]
        dur = float(t[b] - t[a])
        if best is None or dur > best[0]:
            # the previous level runs from the previous stretch's start
            best = (dur, int(segs[i - 1][0]), int(a), int(b))
    if best is None:
        return None
    _, c, a, b = best
    return c, a, b
