"""The linear part of the forward model, identified first (issue 23; no ROS import).

docs/models.md s.1 "One forward model": drive voltage -> amplifier (dead time, first-order
lag) -> hysteresis -> creep -> mechanics (lightly damped modes) -> sensor.  Every linear
part has unit DC gain and, for the slow signals the hysteresis and creep fits see, they
commute with the nonlinear parts, so they are gathered into one filter

    L(z) = z^-d (1 - p) / (1 - p z^-1) prod_m M_m(z)

(d samples of dead time, one real pole p for the amplifier's and sensor's lags, M_m the
ZOH-exact unit-gain modes wn_m^2 / (s^2 + 2 zeta_m wn_m s + wn_m^2)).  It is fitted on the
records that excite it (a step train, staircase, PRBS or chirp), driven by u, the
quasi-static displacement a first hysteresis model predicts for the applied voltage (m),
so that the nonlinear parts are locally linear:

    y = g L[u] + sum_j c_j L[K_j[u]] + o_r          (K_j: creep elements, o_r per record)

with g, c_j and the record offsets o_r solved by linear least squares inside every
evaluation (variable projection) and (log wn, zeta, p) by ``scipy.optimize.least_squares``
for each dead time d in 0..``max_delay``; a second mode is kept only when it lowers the
residual by ``SECOND_MODE_GAIN``.  The 1-sigma of wn and zeta come from the Jacobian with
the residual variance scaled by the residual's integrated autocorrelation time (coloured
residuals carry fewer independent samples than they have).

Units: u, y in m; ``sample_period`` in s; wn in rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize
from scipy.signal import cont2discrete, lfilter, lfilter_zi

MAX_DELAY_SAMPLES = 4
GRID_POINTS = 32
GRID_ZETAS = (0.02, 0.1)
MAX_POLE = 0.95  # a lag of about 20 samples at most
MAX_MODE_ZETA = 0.3  # a kept second mode is lightly damped (not a low-pass in disguise)
SECOND_MODE_GAIN = 0.85  # a second mode must bring the residual sum of squares below this share
CREEP_TAUS_S = (0.02, 0.2, 2.0)  # creep elements of the nuisance part (s)
MAX_ROWS = 12_000  # samples of the fit per evaluation (records are decimated past it)
MIN_MODE_HZ = 20.0  # lowest mode frequency searched (Hz)

Record = tuple[np.ndarray, np.ndarray]


def mode_filter(wn: float, zeta: float, sample_period: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the ZOH-exact unit-gain mode wn^2 / (s^2 + 2 zeta wn s + wn^2)."""
    if not 0.0 <= zeta < 1.0:
        b, a, *_ = cont2discrete(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), sample_period, "zoh")
        b, a = np.ravel(b), np.asarray(a, dtype=float)
        return b / (np.sum(b) / np.sum(a)), a
    # closed form (the same filter, without cont2discrete's overhead): poles exp(s T),
    # numerator from the step response y(T), y(2T)
    sigma, wd, t = zeta * wn, wn * math.sqrt(1.0 - zeta * zeta), float(sample_period)

    def step(tk: float) -> float:
        return 1.0 - math.exp(-sigma * tk) * (math.cos(wd * tk) + sigma / wd * math.sin(wd * tk))

    e = math.exp(-sigma * t)
    a1, a2 = -2.0 * e * math.cos(wd * t), e * e
    y1, y2 = step(t), step(2 * t)
    b = np.array([0.0, y1, y2 + a1 * y1 - y1])
    a = np.array([1.0, a1, a2])
    return b * ((1.0 + a1 + a2) / np.sum(b)), a


def settled_lfilter(b: np.ndarray, a: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``lfilter(b, a)`` along the last axis, started in the equilibrium of each row's first
    value (b/a of unit DC gain: the output starts at the input's first value)."""
    n = max(b.size, a.size)
    bp, ap = np.pad(b, (0, n - b.size)), np.pad(a, (0, n - a.size))
    if n == 1:
        return bp[0] / ap[0] * rows
    zi = lfilter_zi(bp, ap)
    first = rows[..., :1]
    return lfilter(bp, ap, rows, axis=-1, zi=zi * first)[0]


@dataclass
class LinearDynamics:
    """The unit-DC-gain linear part L (module docstring); SI units."""

    sample_period: float
    delay: int = 0
    pole: float = 0.0
    modes: tuple[tuple[float, float], ...] = ()  # (wn rad/s, zeta), lowest first
    shares: tuple[float, ...] = ()  # modal shares of the static gain (parallel modes)
    sigmas: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def lag_filter(self) -> tuple[np.ndarray, np.ndarray]:
        """(b, a) of the dead time and the lag: z^-d (1 - p) / (1 - p z^-1)."""
        b = np.concatenate([np.zeros(int(self.delay)), [1.0 - self.pole]])
        return b, np.array([1.0, -float(self.pole)])

    def apply(self, rows: np.ndarray) -> np.ndarray:
        """L along the last axis of ``rows``, each row settled at its first value."""
        b, a = self.lag_filter()
        x = settled_lfilter(b, a, np.asarray(rows, dtype=float))
        if not self.modes:
            return x
        out = np.zeros_like(x)
        for (wn, zeta), share in zip(self.modes, self.mode_shares(), strict=True):
            bm, am = mode_filter(wn, zeta, self.sample_period)
            out += share * settled_lfilter(bm, am, x)
        return out

    def mode_shares(self) -> tuple[float, ...]:
        """Share of each mode in the static gain (sum 1; one mode: 1)."""
        if len(self.shares) == len(self.modes):
            return self.shares
        return tuple(1.0 / len(self.modes) for _ in self.modes) if self.modes else ()

    def group_delay_samples(self) -> float:
        """Low-frequency delay of L (samples): d + p / (1 - p) + sum 2 zeta / (wn Ts)."""
        out = self.delay + self.pole / (1.0 - self.pole)
        return out + sum(2 * z / (w * self.sample_period) for w, z in self.modes)

    def at(self, sample_period: float) -> LinearDynamics:
        """L for another sample period (the same lags in seconds, delay rounded)."""
        r = self.sample_period / sample_period
        tau = -self.sample_period / math.log(self.pole) if self.pole > 0 else 0.0
        pole = math.exp(-sample_period / tau) if tau > 0 else 0.0
        return LinearDynamics(
            sample_period, round(self.delay * r), pole, self.modes, self.mode_shares()
        )

    def to_details(self) -> dict[str, Any]:
        fs = 1.0 / self.sample_period
        lag_s = -self.sample_period / math.log(self.pole) if self.pole > 0 else 0.0
        return {
            "delay_samples": int(self.delay),
            "lag_time_constant_s": float(lag_s),
            "modes": [
                {
                    "f_hz": wn / (2 * math.pi),
                    "wn": wn,
                    "zeta": z,
                    "below_fs_over_8": bool(wn / (2 * math.pi) < fs / 8),
                }
                for wn, z in self.modes
            ],
            "mode_shares": list(self.mode_shares()),
            **{f"sigma_{k}": v for k, v in self.sigmas.items()},
            **self.info,
        }


def kelvin_voigt_states(u: np.ndarray, taus: Sequence[float], ts: float) -> np.ndarray:
    """Kelvin-Voigt element states x(k+1) = q x(k) + (1 - q) u(k), q = exp(-Ts / tau), from
    the equilibrium at u[0] (the elements of ``core.creep.KelvinVoigtCreep``), (n, N)."""
    out = np.empty((len(taus), u.size))
    for j, tau in enumerate(taus):
        q = math.exp(-ts / tau)
        out[j] = settled_lfilter(np.array([0.0, 1.0 - q]), np.array([1.0, -q]), u)
    return out


@dataclass
class _Problem:
    records: list[Record]
    ts: float
    taus: tuple[float, ...]
    rows: list[np.ndarray]  # kept sample indices per record (decimation)
    base: list[np.ndarray]  # per record: (1 + n_taus, N) unfiltered regressors
    steps: list[np.ndarray]  # per record: (n_steps, N) unit steps at its jumps

    @classmethod
    def build(cls, records: Sequence[Record], ts: float) -> _Problem:
        total = sum(u.size for u, _ in records)
        step = max(1, math.ceil(total / MAX_ROWS))
        longest = max(u.size for u, _ in records) * ts
        taus = tuple(t for t in CREEP_TAUS_S if t < 0.5 * longest)
        base, rows, steps = [], [], []
        for u, _ in records:
            base.append(np.vstack([u[None, :], kelvin_voigt_states(u, taus, ts)]))
            rows.append(np.arange(0, u.size, step))
            steps.append(_step_columns(u))
        recs = [(np.asarray(u), np.asarray(y)) for u, y in records]
        return cls(recs, ts, taus, rows, base, steps)

    def solve(
        self, dyn: LinearDynamics, use_steps: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(residual on the kept rows, linear coefficients, prediction per kept row).

        Coefficients: one gain per mode on M_m[lag[u]] (the modal gains: parallel modes),
        the creep elements through the lag only (slow), then the record offsets."""
        b, a = dyn.lag_filter()
        filters = [mode_filter(wn, z, self.ts) for wn, z in dyn.modes]
        blocks, rhs = [], []
        n_rec = len(self.records)
        for i, ((_, y), base, keep) in enumerate(
            zip(self.records, self.base, self.rows, strict=True)
        ):
            own = self.steps[i] if use_steps else self.steps[i][:0]
            lagged = settled_lfilter(b, a, np.vstack([base, own]))
            n_b = base.shape[0]
            moved = np.vstack([lagged[:1], lagged[n_b:]])
            cols = [settled_lfilter(bm, am, moved)[:, keep] for bm, am in filters]
            lagged = lagged[:n_b]
            off = np.zeros((n_rec, keep.size))
            off[i] = 1.0
            main = [c[:1] for c in cols]
            per_step = [c[1:] for c in cols]
            blocks.append((np.vstack([*main, lagged[1:, keep], off]), per_step))
            rhs.append(y[keep])
        a_mat = _stack(blocks)
        y_all = np.concatenate(rhs)
        coef, *_ = np.linalg.lstsq(a_mat, y_all, rcond=None)
        pred = a_mat @ coef
        return pred - y_all, coef, pred


def _stack(blocks: list[tuple[np.ndarray, list[np.ndarray]]]) -> np.ndarray:
    """Rows of every record: the shared columns, then each record's own step columns
    (zero in the other records)."""
    n_own = [sum(c.shape[0] for c in own) for _, own in blocks]
    total = sum(n_own)
    out = []
    at = 0
    for (shared, own), n in zip(blocks, n_own, strict=True):
        extra = np.zeros((total, shared.shape[1]))
        if n:
            extra[at : at + n] = np.vstack(own)
        at += n
        out.append(np.vstack([shared, extra]))
    return np.hstack(out).T


MAX_STEPS = 40
STEP_SHARE = 0.02  # a jump: one sample moves u by 2 % of its range or more


def _step_columns(u: np.ndarray) -> np.ndarray:
    """Unit steps at the jumps of u (at most ``MAX_STEPS``, else none): free step sizes
    that absorb the static map's error at each level, so that only the shape of each
    response informs L."""
    du = np.abs(np.diff(u))
    span = float(np.ptp(u))
    idx = np.flatnonzero(du >= STEP_SHARE * span) + 1 if span > 0 else np.zeros(0, int)
    if idx.size == 0 or idx.size > MAX_STEPS:
        return np.zeros((0, u.size))
    k = np.arange(u.size)
    return (k[None, :] >= idx[:, None]).astype(float)


def _dyn(theta: np.ndarray, delay: int, n_modes: int, ts: float) -> LinearDynamics:
    modes = tuple((float(np.exp(theta[2 * m])), float(theta[2 * m + 1])) for m in range(n_modes))
    return LinearDynamics(ts, delay, float(theta[-1]), tuple(sorted(modes)))


def _fit(
    prob: _Problem,
    theta0: np.ndarray,
    delay: int,
    n_modes: int,
    scale: float,
    max_nfev: int = 60,
    floor_wn: float = 0.0,
):
    """least_squares on (log wn, zeta per mode, pole); the modes after the first stay
    above ``floor_wn`` (rad/s): a higher mode of the beam, not a second guess of the first."""
    ts = prob.ts
    wn_max = math.log(0.95 * math.pi / ts)
    lower, upper = [], []
    wn_min = math.log(2 * math.pi * MIN_MODE_HZ)
    for m in range(n_modes):
        floor = wn_min if m == 0 or floor_wn <= 0 else max(wn_min, math.log(floor_wn))
        lower += [max(theta0[2 * m] - 1.0, floor), 1e-4]
        upper += [min(theta0[2 * m] + 1.0, wn_max), 0.5]
    lower.append(0.0)
    upper.append(MAX_POLE)
    x0 = np.clip(theta0, np.array(lower) + 1e-9, np.array(upper) - 1e-9)

    def res(th: np.ndarray) -> np.ndarray:
        return prob.solve(_dyn(th, delay, n_modes, ts))[0] / scale

    return optimize.least_squares(res, x0, bounds=(lower, upper), x_scale="jac", max_nfev=max_nfev)


def _tau_int(r: np.ndarray, max_lag: int) -> float:
    """Integrated autocorrelation time of the residual (samples, >= 1)."""
    r = r - np.mean(r)
    n = r.size
    max_lag = max(1, min(max_lag, n // 4))
    f = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[: max_lag + 1]
    if acf[0] <= 0:
        return 1.0
    rho = acf[1:] / acf[0]
    stop = np.flatnonzero(rho < 0.05)
    rho = rho[: stop[0]] if stop.size else rho
    return float(max(1.0, 1.0 + 2.0 * np.sum(rho)))


def fit_linear_dynamics(
    records: Sequence[Record],
    sample_period: float,
    max_delay: int = MAX_DELAY_SAMPLES,
    max_modes: int = 2,
) -> LinearDynamics:
    """Fit L (module docstring) on ``records`` of (u m, y m) at ``sample_period`` (s).

    Raises ValueError when no record moves u."""
    ts = float(sample_period)
    recs = [(np.asarray(u, dtype=float), np.asarray(y, dtype=float)) for u, y in records]
    if not recs or all(float(np.ptp(u)) == 0 for u, _ in recs):
        raise ValueError("u: the input is constant, nothing excites the dynamics")
    prob = _Problem.build(recs, ts)
    scale = float(np.std(np.concatenate([y for _, y in recs]))) or 1.0
    fs = 1.0 / ts
    best = (np.inf, 0.0, 0.0)
    for f in np.geomspace(max(fs / 400.0, MIN_MODE_HZ), 0.45 * fs, GRID_POINTS):
        for zeta in GRID_ZETAS:
            r = prob.solve(LinearDynamics(ts, 0, 0.0, ((2 * math.pi * f, zeta),)))[0]
            cost = float(r @ r)
            if cost < best[0]:
                best = (cost, 2 * math.pi * f, zeta)
    # the ringing's own spectrum: a lightly damped mode rings for many periods, so a
    # coarse grid can miss it by more than its bandwidth; start beside its peak too
    r0 = prob.solve(LinearDynamics(ts))[0]
    step = prob.rows[0][1] - prob.rows[0][0] if prob.rows[0].size > 1 else 1
    spec = np.abs(np.fft.rfft(r0 * np.hanning(r0.size)))
    freqs = np.fft.rfftfreq(r0.size, ts * step)
    band = (freqs >= MIN_MODE_HZ) & (freqs <= 0.45 / (ts * step))
    if np.any(band):
        f_peak = float(freqs[band][np.argmax(spec[band])])
        for f in f_peak * np.linspace(0.95, 1.05, 21):
            for zeta in (0.005, 0.01, 0.02, 0.05, 0.1):
                r = prob.solve(LinearDynamics(ts, 0, 0.0, ((2 * math.pi * f, zeta),)))[0]
                cost = float(r @ r)
                if cost < best[0]:
                    best = (cost, 2 * math.pi * f, zeta)
    _, wn0, z0 = best
    fits = []
    for d in range(int(max_delay) + 1):  # a short fit per dead time, then the best refined
        sol = _fit(prob, np.array([math.log(wn0), z0, 0.3]), d, 1, scale, max_nfev=8)
        fits.append((float(sol.cost), d, sol))
    _, d1, sol1 = min(fits, key=lambda c: c[0])
    sol1 = _fit(prob, sol1.x, d1, 1, scale, max_nfev=40)
    cost1 = float(sol1.cost)
    chosen = (cost1, d1, 1, sol1)
    if max_modes >= 2:
        r = prob.solve(_dyn(sol1.x, d1, 1, ts))[0]
        wn1 = float(np.exp(sol1.x[0]))
        spec = np.abs(np.fft.rfft(r))
        freqs = np.fft.rfftfreq(
            r.size, ts * (prob.rows[0][1] - prob.rows[0][0] if prob.rows[0].size > 1 else 1)
        )
        away = 2 * math.pi * freqs > 1.3 * wn1  # a higher mode of the beam
        if np.any(away):
            f2 = float(freqs[away][np.argmax(spec[away])])
            wn2 = min(2 * math.pi * max(f2, 1e-3), 0.9 * math.pi / ts)
            th = np.array([sol1.x[0], sol1.x[1], math.log(wn2), 0.02, sol1.x[-1]])
            sol2 = _fit(prob, th, d1, 2, scale, max_nfev=40, floor_wn=1.2 * wn1)
            if sol2.cost <= SECOND_MODE_GAIN * cost1 and sol2.x[3] < MAX_MODE_ZETA:
                chosen = (float(sol2.cost), d1, 2, sol2)
    _, d, n_modes, sol = chosen
    dyn = _dyn(sol.x, d, n_modes, ts)
    _, coef, _ = prob.solve(dyn, use_steps=False)
    gains = np.asarray(coef[:n_modes], dtype=float)
    dyn.shares = tuple(float(g) for g in gains / np.sum(gains))
    resid = sol.fun * scale
    # 1-sigma of the first (lowest) mode: Jacobian, residual variance x tau_int
    jac = sol.jac * scale
    period = 2 * math.pi / dyn.modes[0][0] / ts
    step = prob.rows[0][1] - prob.rows[0][0] if prob.rows[0].size > 1 else 1
    tau = _tau_int(resid, int(20 * period / step) + 10)
    s2 = float(resid @ resid) / max(1, resid.size - jac.shape[1]) * tau
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    order = np.argsort([np.exp(sol.x[2 * m]) for m in range(n_modes)])
    m0 = int(order[0])
    sig_log = float(np.sqrt(max(cov[2 * m0, 2 * m0], 0.0)))
    sig_zeta = float(np.sqrt(max(cov[2 * m0 + 1, 2 * m0 + 1], 0.0)))
    # the records one by one: their spread is the part of the error that the model's
    # structure, not the noise, makes (the Jacobian's 1-sigma knows only the noise)
    if len(recs) >= 2:
        per = []
        for rec in recs:
            one = _Problem.build([rec], ts)
            try:
                s1 = _fit(one, sol.x, d, n_modes, scale, max_nfev=20, floor_wn=0.0)
            except ValueError:
                continue
            per.append((float(np.exp(s1.x[2 * m0])), float(s1.x[2 * m0 + 1])))
        if len(per) >= 2:
            w_sd = float(np.std([p[0] for p in per], ddof=1))
            z_sd = float(np.std([p[1] for p in per], ddof=1))
            sig_log = max(sig_log, w_sd / dyn.modes[0][0])
            sig_zeta = max(sig_zeta, z_sd)
    dyn.sigmas = {"wn": dyn.modes[0][0] * sig_log, "zeta": sig_zeta, "rel_wn": sig_log}
    r_mode = prob.solve(dyn)[0]
    r_static = prob.solve(LinearDynamics(ts))[0]  # the same nuisance columns, no L
    rss, rss_static = float(r_mode @ r_mode), float(r_static @ r_static)
    y_all = np.concatenate([y[k] for (_, y), k in zip(recs, prob.rows, strict=True)])
    dyn.info = {
        "gain": float(np.sum(gains)),
        "rss_ratio": rss_static / rss if rss > 0 else float("inf"),
        "tau_int_samples": tau,
        "fit_pct": float(100 * (1 - np.sqrt(rss / max(float(np.var(y_all)) * y_all.size, 1e-300)))),
    }
    return dyn


__all__ = [
    "LinearDynamics",
    "fit_linear_dynamics",
    "kelvin_voigt_states",
    "mode_filter",
    "settled_lfilter",
]
