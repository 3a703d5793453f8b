"""Input shapers for a lightly damped mode (docs/models.md s.4; bimorph paper s.4, cantilever
paper s.V).

Each shaper design is one short pure function of the mode (natural frequency ``wn`` in
rad/s, damping ratio ``zeta``) returning ``(amplitudes, times)``: amplitudes sum to 1,
times in s with times[0] = 0.  :class:`InputShaper` applies a design to a sampled
reference (m -> m) exactly, including impulse times that fall between samples.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from math import comb
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.shaping_taps import discrete_taps

Shaper = tuple[np.ndarray, np.ndarray]


def _check_mode(wn: float, zeta: float) -> None:
    if not (np.isfinite(wn) and wn > 0):
        raise ValueError(f"wn: natural frequency must be positive (rad/s), got {wn}")
    if not (np.isfinite(zeta) and 0 <= zeta < 1):
        raise ValueError(f"zeta: damping ratio must be in [0, 1), got {zeta}")


def overshoot_ratio(zeta: float) -> float:
    """M = exp(-zeta pi / sqrt(1 - zeta^2)), ratio of successive half-period peaks."""
    return float(np.exp(-zeta * np.pi / np.sqrt(1.0 - zeta**2)))


def damped_half_period(wn: float, zeta: float) -> float:
    """Td / 2 = pi / (wn sqrt(1 - zeta^2)), in s."""
    return float(np.pi / (wn * np.sqrt(1.0 - zeta**2)))


def n_impulse_shaper(n: int, wn: float, zeta: float) -> Shaper:
    """n impulses at t_i = (i-1) Td/2, A_i = C(n-1, i-1) M^(i-1) / (1 + M)^(n-1).

    docs/models.md s.4 (cantilever paper s.V, eqs. (12)-(15)): n = 2 is ZV, 3 ZVD, 4 ZVDD.
    """
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise ValueError(f"n: number of impulses must be an integer >= 2, got {n}")
    _check_mode(wn, zeta)
    m = overshoot_ratio(zeta)
    i = np.arange(n)
    amplitudes = np.array([comb(n - 1, k) * m**k for k in i]) / (1.0 + m) ** (n - 1)
    return amplitudes, i * damped_half_period(wn, zeta)


def zv_shaper(wn: float, zeta: float) -> Shaper:
    """Zero Vibration: [1, M]/(1 + M) at [0, Td/2]."""
    return n_impulse_shaper(2, wn, zeta)


def zvd_shaper(wn: float, zeta: float) -> Shaper:
    """Zero Vibration and Derivative: [1, 2M, M^2]/(1 + M)^2 at [0, Td/2, Td]."""
    return n_impulse_shaper(3, wn, zeta)


def zvdd_shaper(wn: float, zeta: float) -> Shaper:
    """ZVDD: binomial of (1 + M)^3 at [0, Td/2, Td, 3 Td/2]."""
    return n_impulse_shaper(4, wn, zeta)


def residual_vibration(
    amplitudes: Sequence[float] | np.ndarray,
    times: Sequence[float] | np.ndarray,
    w: float | Sequence[float] | np.ndarray,
    zeta: float,
) -> np.ndarray:
    """Residual vibration ratio V(w) of a shaper on a mode (w rad/s, zeta) (docs/models.md s.4).

    V = exp(-zeta w t_n) |sum_i A_i exp(zeta w t_i) exp(j wd t_i)|, wd = w sqrt(1 - zeta^2):
    the vibration left after the last impulse relative to an unshaped unit impulse.
    Vectorised over ``w``; returns an array of the shape of ``w``.
    """
    a = np.asarray(amplitudes, dtype=float).ravel()
    t = np.asarray(times, dtype=float).ravel()
    if a.size != t.size or a.size == 0:
        raise ValueError("times: need as many impulse times as amplitudes (>= 1)")
    w_arr = np.asarray(w, dtype=float)
    wd = w_arr[..., None] * np.sqrt(1.0 - zeta**2)
    decay = zeta * w_arr[..., None] * (t - t[-1])  # exp(zeta w (t_i - t_n)), no overflow
    s = np.sum(a * np.exp(decay) * np.exp(1j * wd * t), axis=-1)
    return np.abs(s)


def ei_shaper(wn: float, zeta: float, vtol: float = 0.05) -> Shaper:
    """Extra-Insensitive 3-impulse shaper (Singhose, Seering & Singer 1997 constraints).

    Solved numerically for A_1..A_3, t_2, t_3 and the two frequencies w_lo < wn < w_hi:
    sum A_i = 1, V(wn) = vtol, dV/dw(wn) = 0 (a local hump of height vtol at the design
    point), and V(w_lo) = V(w_hi) = 0 (zero vibration at two frequencies).  With zeta = 0 it
    reduces to the closed form [(1+vtol)/4, (1-vtol)/2, (1+vtol)/4] at [0, T/2, T]; V stays
    <= vtol over about +-20 % of wn for vtol = 0.05 (twice the ZVD band).
    """
    _check_mode(wn, zeta)
    if not 0 < vtol < 1:
        raise ValueError(f"vtol: tolerable vibration must be in (0, 1), got {vtol}")
    period = 2 * np.pi / (wn * np.sqrt(1 - zeta**2))

    def complex_sum(a: np.ndarray, t: np.ndarray, w: float) -> complex:
        # sum A_i exp(zeta w t_i) exp(j wd t_i) scaled by exp(-zeta w t_n)
        return complex(
            np.sum(a * np.exp(zeta * w * (t - t[-1]) + 1j * w * np.sqrt(1 - zeta**2) * t))
        )

    def equations(p: np.ndarray) -> np.ndarray:
        a = p[0:3]
        t = np.array([0.0, p[3] * period, p[4] * period])
        w_lo, w_hi = p[5] * wn, p[6] * wn
        h = 1e-6 * wn
        v = abs(complex_sum(a, t, wn))
        dv = (abs(complex_sum(a, t, wn + h)) - abs(complex_sum(a, t, wn - h))) / (2 * h) * wn
        z_lo = complex_sum(a, t, w_lo)
        z_hi = complex_sum(a, t, w_hi)
        return np.array([a.sum() - 1, v - vtol, dv, z_lo.real, z_lo.imag, z_hi.real, z_hi.imag])

    # undamped closed form: the zeros are where cos(w T/2) = -(1 - V)/(1 + V)
    zero_ratio = np.arccos(-(1 - vtol) / (1 + vtol)) / np.pi
    p0 = np.array(
        [(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4, 0.5, 1.0, zero_ratio, 2 - zero_ratio]
    )
    from scipy import optimize  # here, not at the top: see core/__init__.py

    sol = optimize.least_squares(equations, p0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if not sol.success or np.max(np.abs(sol.fun)) > 1e-9:
        raise ValueError(f"zeta: EI shaper equations did not converge for zeta={zeta}")
    amplitudes = sol.x[0:3].copy()
    times = np.array([0.0, sol.x[3] * period, sol.x[4] * period])
    return amplitudes, times


def shaper_from_params(params: Mapping[str, Any]) -> Shaper:
    """(amplitudes, times) from a params mapping.

    Keys: ``type`` in {"zv", "zvd", "zvdd", "n_impulse", "ei", "custom", "none"}; ``wn``
    (rad/s) and ``zeta`` for the designed ones; ``n_impulses`` for "n_impulse"; ``vtol`` for
    "ei" (default 0.05); ``amplitudes`` and ``times`` (s) for "custom"; "none" is the unit
    impulse (no mode shaped: the lag inverse alone).  ``lag_s`` (s, optional) is applied by
    :func:`streaming_shaper` only (:func:`lag_inverse_taps`), not here.  A second mode
    (``wn2`` rad/s, ``zeta2``, optional ``type2``, default ``type``) gives the convolution
    of the two designs (Singer and Seering's multi-mode shaper: each factor cancels its
    own mode, so the product cancels both; its span is the sum of the two spans).
    """
    modes = shaper_modes(params)
    if len(modes) > 1:
        a, t = _one_mode(modes[0])
        for m in modes[1:]:
            a2, t2 = _one_mode(m)
            a, t = np.outer(a, a2).ravel(), np.add.outer(t, t2).ravel()
        order = np.argsort(t, kind="stable")
        return a[order], t[order]
    return _one_mode(params)


def shaper_modes(params: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The shaper params per mode: the primary (``params`` less the second mode's keys)
    and, when ``wn2`` is given, the second mode (``type2`` or ``type``, ``wn2``, ``zeta2``)."""
    first = {k: v for k, v in params.items() if k not in SECOND_MODE_KEYS}
    if "wn2" not in params:
        return [first]
    if str(first.get("type", "")) == "custom":
        raise ValueError("wn2: a second mode needs a designed shaper type, not custom")
    try:
        second = {"type": str(params.get("type2", first.get("type", ""))),
                  "wn": float(params["wn2"]), "zeta": float(params["zeta2"])}  # fmt: skip
    except KeyError as exc:
        raise ValueError(f"{exc.args[0]}: missing from shaper parameters") from None
    if second["type"] == "custom":
        raise ValueError("type2: the second mode needs a designed shaper type, not custom")
    return [first, second]


def streaming_shaper(params: Mapping[str, Any], sample_period: float) -> InputShaper:
    """The streaming shaper of ``params`` (:func:`shaper_from_params`) at ``sample_period``
    (s): each mode's design made exact in discrete time (:class:`InputShaper`), the taps
    of the modes convolved into one FIR."""
    parts = []
    lead = lag_inverse_taps(float(params.get("lag_s", 0.0)), sample_period)
    for m in shaper_modes(params):
        amplitudes, times = _one_mode(m)
        mode = {k: float(m[k]) for k in ("wn", "zeta") if k in m}
        parts.append(InputShaper(amplitudes, times, sample_period, **mode))
    if len(parts) == 1 and lead.size == 1:
        return parts[0]
    taps = lead
    for sh in parts:
        taps = np.convolve(taps, sh.coefficients)
    return InputShaper(taps, np.arange(taps.size) * sample_period, sample_period)


def lag_inverse_taps(lag_s: float, sample_period: float) -> np.ndarray:
    """The 2-tap FIR (1 - p z^-1) / (1 - p), p = exp(-Ts / lag_s), that inverts the
    ZOH-discretised first-order lag of time constant ``lag_s`` (s) at ``sample_period``
    (s), unit DC gain ([1.0] for ``lag_s`` = 0).  docs/models.md s.4 "Lag inversion"."""
    if not (np.isfinite(lag_s) and lag_s >= 0):
        raise ValueError(f"lag_s: amplifier lag time constant must be >= 0 (s), got {lag_s}")
    if lag_s == 0:
        return np.ones(1)
    p = float(np.exp(-sample_period / lag_s))
    return np.array([1.0, -p]) / (1.0 - p)


SECOND_MODE_KEYS = ("wn2", "zeta2", "type2")


def _one_mode(params: Mapping[str, Any]) -> Shaper:
    kind = str(params.get("type", ""))
    if kind == "none":  # no mode shaped (the lag inverse alone, ``lag_s``)
        return np.ones(1), np.zeros(1)
    try:
        if kind == "custom":
            a = np.asarray(params["amplitudes"], dtype=float)
            t = np.asarray(params["times"], dtype=float)
            if a.shape != t.shape or a.ndim != 1 or a.size == 0:
                raise ValueError("times: custom shaper needs equal-length amplitudes and times")
            if np.any(np.diff(t) < 0) or t[0] < 0:
                raise ValueError("times: custom shaper times must be >= 0 and sorted")
            return a, t
        wn = float(params["wn"])
        zeta = float(params["zeta"])
    except KeyError as exc:
        raise ValueError(f"{exc.args[0]}: missing from shaper parameters") from None
    designs = {"zv": zv_shaper, "zvd": zvd_shaper, "zvdd": zvdd_shaper}
    if kind in designs:
        return designs[kind](wn, zeta)
    if kind == "n_impulse":
        return n_impulse_shaper(int(params.get("n_impulses", 2)), wn, zeta)
    if kind == "ei":
        return ei_shaper(wn, zeta, float(params.get("vtol", 0.05)))
    raise ValueError(
        f"type: unknown shaper type '{kind}' (zv, zvd, zvdd, n_impulse, ei, custom, none)"
    )


class InputShaper(StreamingBlock):
    """Streaming shaper (m -> m): y(k) = sum_j c_j r(k - n_j), an FIR on the reference.

    When every impulse time is a multiple of ``sample_period`` the taps are the impulses
    themselves.  Otherwise the design mode (``wn`` rad/s, ``zeta``) must be given and the
    shaper is re-designed in discrete time (option (ii) of docs/models.md s.4), because a
    fractional delay cannot be exact: the DAC holds each sample for Ts, so the plant can
    only ever see a staircase on the sample grid, and a linear-interpolation delay only
    matches e^{-s t_i} to first order.  What has to be exact is the cancellation of the
    sampled mode: the ZOH-discretised mode has poles p = exp(s_p Ts),
    s_p = -zeta wn + j wn sqrt(1 - zeta^2), and the sampled response is free of it exactly
    when the discrete shaper S_d(z) = sum_j c_j z^-n_j has the same zeros there as the
    continuous S(s) = sum_i A_i e^{-s t_i} at s_p.  So each impulse is spread over its two
    neighbouring samples (more after the last one if needed) and the taps are solved so that

      - S_d(e^{s Ts}) and its first q derivatives in s equal those of S(s) at s = s_p
        (q = n_impulses - 2: ZV matches the zero, ZVD also the derivative zero, ZVDD the
        second derivative; EI keeps its V(wn) = vtol hump), complex, 2 (q + 1) equations;
      - S_d(1) = S(0) = sum A_i (unit DC gain),

    with the smallest change (least squares) from the linear-interpolation split, which
    keeps the taps close to the continuous design (taps may come out slightly negative).
    The residual vibration of the sampled mode is then zero to rounding at the design
    point.  Away from it the robustness curve is that of the taps,
    ``residual_vibration(shaper.coefficients, shaper.tap_times, w, zeta)``: for a 450 Hz
    mode it is within 1e-3 of the continuous curve over 0.8..1.2 wn at 10 kHz, and differs
    at 1 kHz (there ZVD gives V(0.8 wn) = 0.024 against 0.091 in continuous time).
    """

    def __init__(
        self,
        amplitudes: Sequence[float] | np.ndarray,
        times: Sequence[float] | np.ndarray,
        sample_period: float,
        wn: float | None = None,
        zeta: float | None = None,
        n_derivatives: int | None = None,
    ) -> None:
        a = np.asarray(amplitudes, dtype=float).ravel()
        t = np.asarray(times, dtype=float).ravel()
        if a.size == 0 or a.size != t.size or not np.all(np.isfinite(a)):
            raise ValueError("amplitudes: need as many finite amplitudes as impulse times")
        if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) < 0):
            raise ValueError("times: impulse times must be finite, >= 0 and sorted (s)")
        if not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"sample_period: must be positive (s), got {sample_period}")
        self.amplitudes = a
        self.times = t
        self.sample_period = float(sample_period)
        self.wn = None if wn is None else float(wn)
        self.zeta = None if zeta is None else float(zeta)
        pos = t / self.sample_period
        on_grid = np.all(np.abs(pos - np.round(pos)) < 1e-9 * np.maximum(1.0, pos))
        if on_grid:
            dense = np.zeros(int(np.round(pos[-1])) + 1)
            np.add.at(dense, np.round(pos).astype(int), a)
        else:
            if self.wn is None or self.zeta is None:
                raise ValueError(
                    "wn: impulse times are not multiples of sample_period; give the design "
                    "mode (wn, zeta) so the shaper can be made exact in discrete time"
                )
            _check_mode(self.wn, self.zeta)
            q = max(0, a.size - 2) if n_derivatives is None else int(n_derivatives)
            if q < 0:
                raise ValueError(f"n_derivatives: must be >= 0, got {n_derivatives}")
            dense = discrete_taps(a, pos, self.wn, self.zeta, self.sample_period, q)
        self.coefficients = dense
        nz = np.flatnonzero(dense)
        self._offsets = [int(k) for k in nz]
        self._coeffs = [float(dense[k]) for k in nz]
        self._length = int(dense.size)
        self._buf = [0.0] * self._length
        self._pos = 0

    @property
    def tap_times(self) -> np.ndarray:
        """Time (s) of each entry of ``coefficients``: k Ts."""
        return np.arange(self._length) * self.sample_period

    @property
    def duration(self) -> float:
        """Time (s) from the first to the last tap."""
        return (self._length - 1) * self.sample_period

    def reset(self) -> None:
        self._buf = [0.0] * self._length
        self._pos = 0

    def set_steady_state(self, r: float) -> None:
        """State of a reference held at ``r`` forever (output r * DC gain)."""
        self._buf = [float(r)] * self._length
        self._pos = 0

    def step(self, u: float) -> float:
        buf = self._buf
        n = self._length
        pos = self._pos
        buf[pos] = float(u)
        y = 0.0
        for c, off in zip(self._coeffs, self._offsets, strict=True):
            y += c * buf[pos - off]  # negative index wraps the ring buffer
        self._pos = pos + 1 if pos + 1 < n else 0
        return y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {x.shape}")
        n = self._length
        # the last n - 1 inputs in time order, then the new ones
        hist = [self._buf[(self._pos + i) % n] for i in range(1, n)]
        xe = np.concatenate([np.asarray(hist, dtype=float), x])
        y = np.zeros(x.size)
        for c, off in zip(self._coeffs, self._offsets, strict=True):
            y += c * xe[n - 1 - off : n - 1 - off + x.size]
        tail = xe[-n:] if xe.size >= n else np.concatenate([np.zeros(n - xe.size), xe])
        # ring position 0 holds the oldest entry, the next write overwrites it
        self._buf = [float(v) for v in tail]
        self._pos = 0
        return y

    def to_params(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": "custom",
            "amplitudes": [float(v) for v in self.amplitudes],
            "times": [float(v) for v in self.times],
            "sample_period": self.sample_period,
        }
        if self.wn is not None and self.zeta is not None:
            out["wn"] = self.wn
            out["zeta"] = self.zeta
        return out

    @classmethod
    def from_params(
        cls, params: Mapping[str, Any], sample_period: float | None = None
    ) -> InputShaper:
        """Build from shaper params (see :func:`shaper_from_params`), plus
        ``sample_period`` (s) from the params or the argument."""
        a, t = shaper_from_params(params)
        ts = sample_period if sample_period is not None else params.get("sample_period")
        if ts is None:
            raise ValueError("sample_period: missing from shaper parameters")
        wn = params.get("wn")
        zeta = params.get("zeta")
        return cls(
            a,
            t,
            float(ts),
            None if wn is None else float(wn),
            None if zeta is None else float(zeta),
        )
