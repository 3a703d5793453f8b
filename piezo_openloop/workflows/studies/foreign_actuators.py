"""Foreign actuators for judging identification (issue 23): whole actuators, every effect on.

Not ``piezo_openloop.plant``: actuators of structures the project's plant does not have,
drawn at random (:meth:`ForeignActuator.random`), to measure ``identify`` on actuators and
records it was not built on.  The blocks are those of
:mod:`piezo_openloop.workflows.studies.foreign_plants` (Duhem, creep kernels, modes,
first-order lags); the relay model generalises its Preisach block.  Chain (drive voltage
v in V, displacement y in m)::

    v -> amplifier (first-order lag, 1..3 samples; clipping at its rails)
      -> hysteresis H (normalised x = (v_amp - v_min) / (v_max - v_min) in 0..1)
      -> x stroke -> creep -> modes -> [true displacement] -> sensor

- sample rate fs log-uniform in 1..10 kHz; driver range v_min..v_max one of
  ``RANGES``; stroke (displacement over the full range, quasi-static) 20..140 um;
- amplifier: lag time constant 1..3 samples, rails v_min .. v_max minus 0..3 % of the
  range (the top of the range clips);
- H, one of ``KINDS``:
  ``preisach`` (relays on a coarse 40-level grid: a stepped loading curve, steps of
  about 2 % of stroke (median of 20 draws; at most 3.4 %): a hard case),
  ``preisach_smooth`` (800 relays at random points of the Preisach triangle),
  ``duhem`` (Coleman-Hodgdon, rate-independent), ``rate_preisach`` (smooth relays whose
  switching thresholds widen with the input rate: a relay switches up when
  x - d >= alpha and down when x + d <= beta, d = c |dx/dt| low-passed at 50 Hz, c
  0.0005..0.002 s, d <= 0.02: loops widen with the rate), ``asymmetric_preisach``
  (smooth relays seen through a rising envelope g_r(x) = x + c_r x (1 - x) and a
  falling one g_f(x) = x + c_f x (1 - x), c_r in -0.4..0.1, c_f - c_r in 0.1..0.4: rising
  and falling branches curved differently) and ``rate_asymmetric_preisach`` (both).
  Every relay kind has a reversible part (x + bend x^2) / (1 + bend); the major loop
  spans 0 (all relays down, x = 0) to 1 (all up, x = 1);
- creep on the increments of the hysteresis output (linear in them): step response
  lam K(t), K the log or fractional law of ``foreign_plants.creep_kernel`` or a
  Kelvin-Voigt bank sum_j c_j (1 - exp(-t / tau_j)) (tau 0.1..30 s), K(100 s) = 1,
  lam 0.02..0.06;
- 1..3 unit-gain modes with shares summing to 1, zeta 0.005..0.05; the first at
  100 Hz .. fs/8 (log-uniform), with probability ``P_FIRST_ABOVE`` above fs/8 (up to
  fs/4); each further mode 2..4 times the one before, dropped above 0.4 fs; which mode
  is below fs/8 is recorded (``true_params``);
- sensor: offset 1..5 um of random sign, a first-order lag at 0.15..0.35 fs, white noise
  20..80 nm, a quantiser 5..20 nm.

Rest is 0 V, relaxed; when 0 V is outside v_min..v_max, rest is the nearest rail (as
:func:`piezo_openloop.identify.plan.planned_drives` has it).  Relaxed means demagnetised
about the rest input x0: the relays with alpha + beta < 2 x0 up, the others down (the
Preisach state of a PI model whose play states all equal x0); the Duhem model starts on
its anhysteretic curve; creep and modes at rest.  Every record starts at rest:
:meth:`ForeignActuator.respond` and :meth:`ForeignActuator.displacement` run the chain
from one rest sample before the record (a record that does not start at the rest voltage
jumps there at its first sample).  The displacement is counted from rest: 0 at rest.
numpy/scipy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import fftconvolve

from piezo_openloop.workflows.studies.foreign_plants import (
    creep_kernel,
    duhem_output,
    first_order,
    mode_output,
)

RANGES = ((-20.0, 120.0), (0.0, 150.0), (-30.0, 150.0), (0.0, 100.0), (-10.0, 100.0))
KINDS = (
    "preisach",
    "preisach_smooth",
    "duhem",
    "rate_preisach",
    "asymmetric_preisach",
    "rate_asymmetric_preisach",
)
CREEP_LAWS = ("log", "fractional", "kelvin_voigt")
FS_RANGE_HZ = (1000.0, 10000.0)
P_FIRST_ABOVE = 0.15  # probability that the first mode lies above fs/8
GRID_LEVELS = 40  # foreign_plants has 14: loading-curve steps of 6 % of stroke (here 2 %)
SMOOTH_RELAYS = 800
RATE_CUTOFF_HZ = 50.0  # low-pass of |dx/dt| for the rate-dependent relays
RATE_D_MAX = 0.02  # cap of the rate widening d (normalised input units)
QUANT = 1e-7  # relay inputs quantised to this (normalised): holds compress to one sample
_CHUNK = 2048  # samples per relay block (memory: relays x chunk x 8 B per array)


# ----------------------------------------------------------------------------- blocks
def relay_output(
    u_up: np.ndarray,
    u_down: np.ndarray,
    alpha: np.ndarray,
    beta: np.ndarray,
    mu: np.ndarray,
    initial: np.ndarray | None = None,
) -> np.ndarray:
    """Generalised Preisach sum of relays mu_j R_j: relay j switches up when
    u_up >= alpha_j and down when u_down <= beta_j (both at once: down); ``initial``: the
    relay states before the first sample (True = up; default all down).

    With u_up = u_down = v and all down it equals ``foreign_plants.preisach_output``
    (test), evaluated in blocks of ``_CHUNK`` samples so that memory stays bounded."""
    state = np.zeros(alpha.size, dtype=bool) if initial is None else np.asarray(initial, bool)
    out = np.empty(u_up.size)
    for s in range(0, u_up.size, _CHUNK):
        a, b = u_up[s : s + _CHUNK], u_down[s : s + _CHUNK]
        idx = np.arange(a.size)
        last_up = np.maximum.accumulate(np.where(a[None, :] >= alpha[:, None], idx, -1), axis=1)
        last_dn = np.maximum.accumulate(np.where(b[None, :] <= beta[:, None], idx, -1), axis=1)
        st = (last_up > last_dn) | ((last_dn < 0) & state[:, None])
        out[s : s + a.size] = mu @ st
        state = st[:, -1]
    return out


def _compressed(*signals: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """The signals without the samples where none of them changed (holds), and the index
    map back (out[inverse] is the full-length signal)."""
    keep = np.ones(signals[0].size, dtype=bool)
    if signals[0].size > 1:
        moved = np.zeros(signals[0].size - 1, dtype=bool)
        for s in signals:
            moved |= np.diff(s) != 0
        keep[1:] = moved
    return [s[keep] for s in signals], np.cumsum(keep) - 1


def kelvin_voigt_kernel(t: np.ndarray, taus: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """Creep step response sum_j c_j (1 - exp(-t / tau_j)), normalised to 1 at t = 100 s."""
    k = np.sum(shares[:, None] * (1 - np.exp(-t[None, :] / taus[:, None])), axis=0)
    return k / float(np.sum(shares * (1 - np.exp(-100.0 / taus))))


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


# ----------------------------------------------------------------------------- actuator
@dataclass
class ForeignActuator:
    """One randomized foreign actuator (module docstring); SI units, V and m."""

    fs: float
    v_min: float
    v_max: float
    stroke_m: float
    amp_tau_samples: float
    amp_rails: tuple[float, float]
    kind: str
    hyst: dict[str, Any]
    creep_law: str
    creep: dict[str, Any]
    modes_hz: tuple[float, ...]
    zetas: tuple[float, ...]
    shares: tuple[float, ...]
    sensor_offset_m: float
    sensor_cutoff_hz: float
    noise_m: float
    quantum_m: float

    @classmethod
    def random(
        cls, rng: np.random.Generator, fs_range: tuple[float, float] = FS_RANGE_HZ
    ) -> ForeignActuator:
        """Draw an actuator (module docstring); ``fs_range`` (Hz) bounds the sample rate."""
        fs = _log_uniform(rng, *fs_range)
        v_min, v_max = RANGES[int(rng.integers(len(RANGES)))]
        span = v_max - v_min
        kind = KINDS[int(rng.integers(len(KINDS)))]
        hyst = _draw_hysteresis(kind, rng)
        law = CREEP_LAWS[int(rng.integers(len(CREEP_LAWS)))]
        creep: dict[str, Any] = {"lambda": rng.uniform(0.02, 0.06)}
        if law == "kelvin_voigt":
            creep["taus"] = np.sort(np.exp(rng.uniform(np.log(0.1), np.log(30.0), 3)))
            creep["shares"] = rng.uniform(0.2, 1.0, 3)
        else:
            creep["t0"] = _log_uniform(rng, 0.01, 0.2)
            creep["alpha"] = rng.uniform(0.1, 0.35)
        hi = fs / 8
        if rng.random() < P_FIRST_ABOVE:
            f1 = rng.uniform(hi, fs / 4)
        else:
            f1 = _log_uniform(rng, 100.0, hi)
        modes = [f1]
        for _ in range(int(rng.integers(1, 4)) - 1):
            f = modes[-1] * rng.uniform(2.0, 4.0)
            if f <= 0.4 * fs:
                modes.append(f)
        first = rng.uniform(0.6, 0.9) if len(modes) > 1 else 1.0
        rest = rng.uniform(0.5, 1.0, len(modes) - 1)
        shares = [first, *((1 - first) * rest / rest.sum())] if len(modes) > 1 else [1.0]
        return cls(
            fs=fs,
            v_min=v_min,
            v_max=v_max,
            stroke_m=rng.uniform(20e-6, 140e-6),
            amp_tau_samples=rng.uniform(1.0, 3.0),
            amp_rails=(v_min, v_max - rng.uniform(0.0, 0.03) * span),
            kind=kind,
            hyst=hyst,
            creep_law=law,
            creep=creep,
            modes_hz=tuple(float(f) for f in modes),
            zetas=tuple(_log_uniform(rng, 0.005, 0.05) for _ in modes),
            shares=tuple(float(s) for s in shares),
            sensor_offset_m=rng.uniform(1e-6, 5e-6) * float(rng.choice([-1.0, 1.0])),
            sensor_cutoff_hz=rng.uniform(0.15, 0.35) * fs,
            noise_m=rng.uniform(20e-9, 80e-9),
            quantum_m=rng.uniform(5e-9, 20e-9),
        )

    # ------------------------------------------------------------------ facts
    @property
    def v_rest(self) -> float:
        """Rest voltage (V): 0 V, or the nearest rail when 0 V is outside the range."""
        return min(max(0.0, self.v_min), self.v_max)

    def true_params(self) -> dict[str, Any]:
        """What identification should find: the first mode's wn (rad/s) and zeta, every
        mode (Hz, zeta, share) and whether it is below fs/8, the sensor offset (m), the
        stroke (m), the range and rest (V), the structure."""
        return {
            "wn": 2 * np.pi * self.modes_hz[0],
            "zeta": self.zetas[0],
            "modes_hz": list(self.modes_hz),
            "zetas": list(self.zetas),
            "shares": list(self.shares),
            "below_fs8": [f < self.fs / 8 for f in self.modes_hz],
            "sensor_offset_m": self.sensor_offset_m,
            "stroke_m": self.stroke_m,
            "fs": self.fs,
            "v_min": self.v_min,
            "v_max": self.v_max,
            "v_rest": self.v_rest,
            "kind": self.kind,
            "creep_law": self.creep_law,
            "amp_tau_samples": self.amp_tau_samples,
        }

    def describe(self) -> str:
        """One line: structure, rate, range, modes."""
        modes = ", ".join(f"{f:.0f} Hz{'' if f < self.fs / 8 else '*'}" for f in self.modes_hz)
        return (
            f"{self.kind}, {self.creep_law} creep, {self.fs:.0f} Hz, "
            f"{self.v_min:g}..{self.v_max:g} V, {self.stroke_m * 1e6:.0f} um, modes {modes}"
        )

    # ------------------------------------------------------------------ the chain
    def _amplifier(self, v: np.ndarray) -> np.ndarray:
        cutoff = self.fs / (2 * np.pi * self.amp_tau_samples)
        return np.clip(first_order(v, cutoff, 1.0 / self.fs), *self.amp_rails)

    def _hysteresis(self, x: np.ndarray) -> np.ndarray:
        """Normalised hysteresis output (about 0..1) of normalised input x."""
        h = self.hyst
        if self.kind == "duhem":
            (xc,), back = _compressed(np.round(x / QUANT) * QUANT)
            return duhem_output(xc, h["a"], h["b"], h["bend"])[back] / (1 + h["bend"])
        u_up, u_dn = x.copy(), x.copy()
        if "c_rise" in h:
            u_up = x + h["c_rise"] * x * (1 - x)
            u_dn = x + h["c_fall"] * x * (1 - x)
        if "rate_s" in h:
            rate = np.abs(np.diff(x, prepend=x[0])) * self.fs
            d = np.minimum(h["rate_s"] * first_order(rate, RATE_CUTOFF_HZ, 1 / self.fs), RATE_D_MAX)
            u_up, u_dn = u_up - d, u_dn + d
        (a, b), back = _compressed(np.round(u_up / QUANT) * QUANT, np.round(u_dn / QUANT) * QUANT)
        relaxed = h["alpha"] + h["beta"] < 2 * x[0]  # demagnetised about the rest input
        y = relay_output(a, b, h["alpha"], h["beta"], h["mu"], relaxed)[back]
        return y + h["reversible"] * (x + h["bend"] * x * x) / (1 + h["bend"])

    def _creep(self, y: np.ndarray) -> np.ndarray:
        c = self.creep
        t = np.arange(y.size) / self.fs
        if self.creep_law == "kelvin_voigt":
            k = kelvin_voigt_kernel(t, c["taus"], c["shares"])
        else:
            k = creep_kernel(t, self.creep_law, c["t0"], c["alpha"])
        dy = np.diff(y, prepend=y[0])
        return y + c["lambda"] * fftconvolve(dy, k)[: y.size]

    def _true(self, v: np.ndarray) -> np.ndarray:
        """Noise-free displacement (m) from rest for the drive with one rest sample first."""
        ts = 1.0 / self.fs
        full = np.concatenate([[self.v_rest], np.asarray(v, dtype=float)])
        va = self._amplifier(full)
        x = (va - self.v_min) / (self.v_max - self.v_min)
        y = self._creep(self.stroke_m * self._hysteresis(x))
        y = sum(
            s * mode_output(y, f, z, ts)
            for f, z, s in zip(self.modes_hz, self.zetas, self.shares, strict=True)
        )
        return y - y[0]

    def displacement(self, v: np.ndarray) -> np.ndarray:
        """True displacement (m) from rest for drive ``v`` (V), noise-free, without the
        sensor (no offset, no lag): what a reference means."""
        return self._true(v)[1:]

    def respond(self, v: np.ndarray, seed: int) -> np.ndarray:
        """Sensor reading (m) for drive ``v`` (V) from rest: the displacement through the
        sensor lag, plus the sensor offset and white noise (from ``seed``), quantised."""
        y = first_order(self._true(v), self.sensor_cutoff_hz, 1.0 / self.fs)[1:]
        rng = np.random.default_rng(seed)
        y = y + self.sensor_offset_m + self.noise_m * rng.standard_normal(y.size)
        return self.quantum_m * np.round(y / self.quantum_m)


def _draw_hysteresis(kind: str, rng: np.random.Generator) -> dict[str, Any]:
    """Parameters of hysteresis ``kind`` on the normalised input 0..1 (module docstring)."""
    if kind == "duhem":
        return {"a": rng.uniform(2.0, 6.0), "b": rng.uniform(0.4, 0.8),
                "bend": rng.uniform(-0.2, 0.2)}  # fmt: skip
    if kind == "preisach":
        lv = np.linspace(0.0, 1.0, GRID_LEVELS + 1)
        aa, bb = np.meshgrid(lv, lv, indexing="ij")
        sel = aa > bb
        alpha, beta = aa[sel], bb[sel]
    else:
        ab = np.sort(rng.uniform(0.0, 1.0, (SMOOTH_RELAYS, 2)), axis=1)
        alpha, beta = ab[:, 1], ab[:, 0]
    width = rng.uniform(0.15, 0.5)
    centre = rng.uniform(0.2, 0.8)
    spread = rng.uniform(0.3, 0.8)
    mu = np.exp(-(((alpha - beta) / width) ** 2)) * (
        1 + rng.uniform(-0.6, 0.6) * np.tanh((0.5 * (alpha + beta) - centre) / spread)
    )
    reversible = rng.uniform(0.2, 0.5)
    h: dict[str, Any] = {"alpha": alpha, "beta": beta, "mu": (1 - reversible) * mu / mu.sum(),
                         "reversible": reversible, "bend": rng.uniform(-0.15, 0.15)}  # fmt: skip
    if kind.startswith("rate_"):
        h["rate_s"] = rng.uniform(0.0005, 0.002)
    if "asymmetric" in kind:
        c_rise = rng.uniform(-0.4, 0.1)
        h["c_rise"] = c_rise
        h["c_fall"] = c_rise + rng.uniform(0.1, 0.4)
    return h


__all__ = ["KINDS", "RANGES", "ForeignActuator", "relay_output"]
