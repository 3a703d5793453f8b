"""The foreign actuator's chain (:mod:`.foreign_plants`, issue 17): its blocks and
:class:`ForeignPlant`, a randomized actuator of another structure than ``piezo_openloop.plant``.

Chain (drive voltage v in V, displacement y in m)::

    v -> [amplifier lag] -> [clip] -> H -> [bend] -> [gain] -> [creep] -> [modes]
      -> [thermal] -> sensor lag -> [delay] -> quantiser + noise

H is a Preisach model (a coarse relay grid or random relays) or a rate-independent Duhem
model; the bracketed stages are the hidden effects, on when ``ForeignPlant.effect`` names
them (the module docstring of :mod:`.foreign_plants` has the details).
numpy/scipy only (plus RunData).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import cont2discrete, fftconvolve, lfilter

from piezo_openloop.io.run_data import RunData

V_MAX = 100.0  # V, drive range 0..V_MAX
# the coarse Preisach kind: relays on a 14-level grid, so its loading curve has steps of
# about 5 % of stroke (a hard case: a real piezo has no such steps); the smooth kind:
# relays at random points of the Preisach triangle, steps of about 0.1 % of stroke
PREISACH_KINDS = ("preisach", "preisach_smooth")
PREISACH_GRID_LEVELS = 14
PREISACH_SMOOTH_RELAYS = 800


# ----------------------------------------------------------------------------- blocks
def preisach_output(v: np.ndarray, alpha: np.ndarray, beta: np.ndarray, mu: np.ndarray):
    """Sum of relays mu_j R_{alpha_j, beta_j}[v] (relay up at v >= alpha, down at v <= beta,
    initially down); units of mu per relay."""
    idx = np.arange(v.size)
    up = np.where(v[None, :] >= alpha[:, None], idx, -1)
    down = np.where(v[None, :] <= beta[:, None], idx, -1)
    state = np.maximum.accumulate(up, axis=1) > np.maximum.accumulate(down, axis=1)
    return mu @ state.astype(float)


def duhem_output(x: np.ndarray, a: float, b: float, bend: float) -> np.ndarray:
    """Rate-independent Duhem model dy = a |dx| (f(x) - y) + b dx, f(x) = x + bend x^2
    (normalised units), integrated on the samples with sub-steps of |dx| <= 0.002."""
    y = np.empty_like(x)
    yk = float(x[0] + bend * x[0] ** 2)
    y[0] = yk
    for k in range(1, x.size):
        dx = float(x[k] - x[k - 1])
        n = max(1, int(np.ceil(abs(dx) / 0.002)))
        h = dx / n
        xk = float(x[k - 1])
        for _ in range(n):
            xk += h
            yk += a * abs(h) * (xk + bend * xk * xk - yk) + b * h
        y[k] = yk
    return y


def first_order(x: np.ndarray, cutoff_hz: float, ts: float) -> np.ndarray:
    """Unit-gain first-order lag (exact for a held input) about x[0]."""
    p = float(np.exp(-2 * np.pi * cutoff_hz * ts))
    return lfilter([1 - p], [1, -p], x - x[0]) + x[0]


def mode_output(x: np.ndarray, f_hz: float, zeta: float, ts: float) -> np.ndarray:
    """Unit-gain mode wn^2 / (s^2 + 2 zeta wn s + wn^2), ZOH, about x[0]."""
    wn = 2 * np.pi * f_hz
    b, a, *_ = cont2discrete(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), ts, method="zoh")
    return lfilter(np.ravel(b), a, x - x[0]) + x[0]


def creep_kernel(t: np.ndarray, law: str, t0: float, alpha: float) -> np.ndarray:
    """Step response of the creep (per unit step, 0 at t = 0): log or fractional law,
    normalised to 1 at t = 100 s."""
    if law == "log":
        return np.log10(1 + t / t0) / np.log10(1 + 100.0 / t0)
    return ((1 + t / t0) ** alpha - 1) / ((1 + 100.0 / t0) ** alpha - 1)


# ----------------------------------------------------------------------------- plants
@dataclass
class ForeignPlant:
    """One randomized foreign actuator (see the module docstring); SI units."""

    kind: str  # "preisach" (coarse relay grid) | "preisach_smooth" | "duhem"
    gain_m: float  # displacement at full-range loading (m)
    hyst: dict[str, Any]
    sensor_cutoff_hz: float
    quantum_m: float
    noise_m: float
    creep_law: str
    creep_t0_s: float
    creep_alpha: float
    modes_hz: tuple[float, float]
    mode_share: float
    effect: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def random(cls, rng: np.random.Generator) -> ForeignPlant:
        u = rng.random()
        kind = "preisach" if u < 1 / 3 else ("preisach_smooth" if u < 2 / 3 else "duhem")
        if kind in PREISACH_KINDS:
            if kind == "preisach":  # relays on a coarse grid: a stepped loading curve
                lv = np.linspace(0, V_MAX, PREISACH_GRID_LEVELS + 1)
                aa, bb = np.meshgrid(lv, lv, indexing="ij")
                sel = aa > bb
                alpha, beta = aa[sel], bb[sel]
            else:  # relays at random points of the triangle: a smooth loading curve
                sub = np.random.default_rng(rng.integers(2**63))
                ab = np.sort(sub.uniform(0.0, V_MAX, (PREISACH_SMOOTH_RELAYS, 2)), axis=1)
                alpha, beta = ab[:, 1], ab[:, 0]
            width = rng.uniform(0.15, 0.5) * V_MAX
            centre = rng.uniform(0.2, 0.8) * V_MAX
            spread = rng.uniform(0.3, 0.8) * V_MAX
            mu = np.exp(-(((alpha - beta) / width) ** 2)) * (
                1 + rng.uniform(-0.6, 0.6) * np.tanh((0.5 * (alpha + beta) - centre) / spread)
            )
            reversible = rng.uniform(0.2, 0.5)
            mu = (1 - reversible) * mu / mu.sum()
            hyst = {"alpha": alpha, "beta": beta, "mu": mu, "reversible": reversible,
                    "bend": rng.uniform(-0.15, 0.15)}  # fmt: skip
        else:
            hyst = {"a": rng.uniform(2.0, 6.0), "b": rng.uniform(0.4, 0.8),
                    "bend": rng.uniform(-0.2, 0.2)}  # fmt: skip
        f1 = float(np.exp(rng.uniform(np.log(150.0), np.log(1000.0))))
        return cls(
            kind=kind,
            gain_m=rng.uniform(60e-6, 140e-6),
            hyst=hyst,
            sensor_cutoff_hz=rng.uniform(1000.0, 3000.0),
            quantum_m=rng.uniform(5e-9, 20e-9),
            noise_m=rng.uniform(20e-9, 80e-9),
            creep_law="log" if rng.random() < 0.5 else "fractional",
            creep_t0_s=float(np.exp(rng.uniform(np.log(0.01), np.log(0.2)))),
            creep_alpha=rng.uniform(0.1, 0.35),
            modes_hz=(f1, f1 * rng.uniform(2.2, 4.0)),
            mode_share=rng.uniform(0.7, 0.9),
        )

    # the chain, stage by stage --------------------------------------------------
    def hysteresis(self, v: np.ndarray) -> np.ndarray:
        x = np.clip(v, 0.0, None) / V_MAX  # the relays live on 0..V_MAX
        h = self.hyst
        if self.kind in PREISACH_KINDS:
            y = preisach_output(x * V_MAX, h["alpha"], h["beta"], h["mu"])
            y = y + h["reversible"] * (x + h["bend"] * x * x) / (1 + h["bend"])
        else:
            y = duhem_output(x, h["a"], h["b"], h["bend"]) / (1 + h["bend"])
        return self.gain_m * y

    def noise_free(self, t: np.ndarray, v: np.ndarray, temp: np.ndarray) -> np.ndarray:
        ts = float(t[1] - t[0])
        e = self.effect
        names = set(e.get("names", [e.get("name", "none")]))  # a pair: both effects on
        if "rate_dependence" in names:
            v = first_order(v, e["cutoff_hz"], ts)
        if "saturation" in names:
            v = np.minimum(v, e["v_max"])
        y = self.hysteresis(v)
        if "hysteresis_asymmetry" in names:
            s = y / self.gain_m
            y = y + self.gain_m * e["bend"] * (s * s - s)
        if "static_gain" in names:
            y = e["gain"] * y
        if "creep" in names:
            k = creep_kernel(t - t[0], self.creep_law, self.creep_t0_s, self.creep_alpha)
            dy = np.diff(y, prepend=y[0])
            y = y + e["lambda"] * fftconvolve(dy, k)[: y.size]
        if "vibration" in names:
            f1, f2 = self.modes_hz
            z = e["zeta"]
            y = self.mode_share * mode_output(y, f1, z, ts) + (1 - self.mode_share) * (
                mode_output(y, f2, z, ts)
            )
        if "thermal_drift" in names:
            dt = temp - temp[0]
            y = (1 + e["gain_per_k"] * dt) * y + e["offset_m_per_k"] * dt
        y = first_order(y, self.sensor_cutoff_hz, ts)
        if "time_delay" in names:
            y = np.interp(t - e["delay_s"], t, y)
        return y

    def measure(self, t, v, temp, rng: np.random.Generator) -> RunData:
        y = self.noise_free(t, v, temp) + self.noise_m * rng.standard_normal(t.size)
        y = self.quantum_m * np.round(y / self.quantum_m)
        temp_meas = temp + 0.005 * rng.standard_normal(t.size)
        fs = 1.0 / float(t[1] - t[0])
        k = self.gain_m / V_MAX
        return RunData(time=t, reference=k * v, voltage_command=v, drive_voltage=v,
                       displacement=y, temperature=temp_meas, sample_rate_hz=fs)  # fmt: skip
