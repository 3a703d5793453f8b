"""Foreign test plants for the discrepancy workflow (issue 17): not ``piezo_openloop.plant``.

Actuators of other structures than the project's plant module, with randomized
parameters, to judge ``diagnose`` on cases it was not developed against.  Chain (drive
voltage v in V, displacement y in m)::

    v -> [amplifier lag] -> [clip] -> H -> [bend] -> [gain] -> [creep] -> [modes]
      -> [thermal] -> sensor lag -> [delay] -> quantiser + noise

- H: a **Preisach** model (relays (alpha >= beta) over 0..v_max with a random smooth
  density and a reversible part; Mayergoyz 1991), either on a coarse 14-level grid
  (``preisach``: a stepped loading curve, a hard case) or at 800 random points of the
  triangle (``preisach_smooth``: a smooth one), or a rate-independent
  **Duhem** model (Coleman-Hodgdon: dy = a |dx| (f(x) - y) + b dx, x = v / v_max, f a
  bent anhysteretic curve);
- creep: step-response kernel convolved with the increments of H's output, either the
  **log law** lam log10(1 + t / t0) or the **fractional** law lam ((1 + t/t0)^alpha - 1);
- modes: **two** unit-gain second-order modes, y = c1 G1[y] + (1 - c1) G2[y];
- sensor: its own first-order lag (1..3 kHz), a quantiser (5..20 nm) and white noise
  (20..80 nm); a temperature channel (degC).

Each hidden effect (``ROWS``) is switched on in the measured run only; its strength is
set by bisection so that its contribution (noise-free output with minus without it) has
an RMS of ``effect_multiple`` x the sensor noise, ``effect_multiple`` log-uniform in
[5, 40] (issue 17: effect RMS from about 5x the sensor noise upward); the mode of
``vibration`` stays lightly damped (zeta <= 0.1), so its contribution is often larger.
The nominal model is ``identify --parts hysteresis`` on 0.1 Hz calibration triangles;
the case's ``references`` are calibration-like records of the same actuator, effect off,
that the model was not fitted to: a triangle of another amplitude and rate, a
staircase and an offset sine.
numpy/scipy only (plus RunData).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import cont2discrete, fftconvolve, lfilter

from piezo_openloop.io.run_data import RunData

V_MAX = 100.0  # V, drive range 0..V_MAX
ROWS = (
    "none",
    "creep",
    "vibration",
    "rate_dependence",
    "hysteresis_asymmetry",
    "thermal_drift",
    "static_gain",
    "time_delay",
    "saturation",
)
EFFECT_MULTIPLE = (5.0, 40.0)  # effect RMS / sensor noise, log-uniform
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


# ----------------------------------------------------------------------------- signals
def _time(duration: float, fs: float) -> np.ndarray:
    return np.arange(round(duration * fs)) / fs


def triangle(amplitude_v: float, freq: float, duration: float, fs: float):
    t = _time(duration, fs)
    ph = (t * freq) % 1.0
    return t, amplitude_v * (1 - np.abs(2 * ph - 1))


def staircase(rng, dwell: float, n: int, fs: float, lo=0.1, hi=0.9):
    levels = rng.uniform(lo, hi, n) * V_MAX
    t = _time(dwell * (n + 0.5), fs)
    v = np.zeros_like(t)
    for i, lev in enumerate(levels):
        v[t >= dwell * (0.5 + i)] = lev
    return t, v


def sines(rng, fs: float, freqs: tuple[float, ...], duration: float):
    t = _time(duration, fs)
    lo, hi = rng.uniform(0.05, 0.3), rng.uniform(0.7, 0.95)
    w = rng.uniform(0.5, 1.0, len(freqs))
    w = w / w.sum()
    s = sum(wi * np.sin(2 * np.pi * f * t - np.pi / 2) for wi, f in zip(w, freqs, strict=True))
    s = (s - s.min()) / (s.max() - s.min())
    return t, V_MAX * (lo + (hi - lo) * s)


def measured_signal(row: str, rng: np.random.Generator):
    """(t s, v V, temperature degC) of the measured run that shows ``row``'s effect."""
    if row in ("creep", "static_gain", "hysteresis_asymmetry", "thermal_drift"):
        t, v = staircase(rng, rng.uniform(2.0, 4.0), int(rng.integers(5, 8)), 50.0)
    elif row == "vibration":
        t, v = staircase(rng, rng.uniform(0.08, 0.15), int(rng.integers(5, 8)), 5000.0)
    elif row in ("rate_dependence", "time_delay"):
        f = rng.uniform(0.5, 1.5)
        t, v = sines(rng, 200.0, (f, f * rng.uniform(3.0, 5.0)), 4.0 / f)
    elif row == "saturation":
        f = rng.uniform(0.1, 0.3)
        t, v = sines(rng, 50.0, (f,), 2.0 / f)
    else:  # none: the same actuator, a new signal (sines instead of triangles)
        f = rng.uniform(0.1, 0.4)
        t, v = sines(rng, 50.0, (f,), rng.uniform(2.0, 3.0) / f)
        if rng.random() < 0.5:  # or a staircase (no creep: the same actuator)
            t, v = staircase(rng, rng.uniform(1.0, 3.0), int(rng.integers(5, 8)), 50.0)
    temp = 25.0 + np.cumsum(rng.normal(0.0, 2e-4, t.size))
    if row == "thermal_drift":
        rate = rng.uniform(0.1, 0.4) * rng.choice([-1.0, 1.0])
        t_on = rng.uniform(0.1, 0.4) * t[-1]
        temp = temp + rate * np.clip(t - t_on, 0.0, None)
    return t, v, temp


# ----------------------------------------------------------------------------- effects
def effect_params(row: str, s: float, rng_sign: float, plant: ForeignPlant, v) -> dict:
    """The effect of ``row`` at strength s > 0 (monotone in the contribution)."""
    if row == "creep":
        return {"name": row, "lambda": s}
    if row == "vibration":
        return {"name": row, "zeta": 1.0 / s}
    if row == "rate_dependence":
        return {"name": row, "cutoff_hz": 1.0 / (2 * np.pi * s)}
    if row == "hysteresis_asymmetry":
        return {"name": row, "bend": rng_sign * s}
    if row == "thermal_drift":
        return {"name": row, "gain_per_k": rng_sign * s, "offset_m_per_k": 0.0}
    if row == "static_gain":
        return {"name": row, "gain": 1.0 + rng_sign * s}
    if row == "time_delay":
        return {"name": row, "delay_s": s}
    if row == "saturation":
        return {"name": row, "v_max": float(np.max(v)) * (1 - s)}
    return {"name": "none"}


STRENGTH_RANGE: dict[str, tuple[float, float]] = {
    "creep": (1e-4, 0.5),
    "vibration": (10.0, 200.0),  # 1 / zeta: a lightly damped mode (zeta <= 0.1)
    "rate_dependence": (1e-5, 0.5),  # s
    "hysteresis_asymmetry": (1e-4, 0.5),
    "thermal_drift": (1e-5, 0.1),
    "static_gain": (1e-4, 0.5),
    "time_delay": (1e-5, 0.2),
    "saturation": (1e-4, 0.5),
}


def set_effect_size(
    plant: ForeignPlant, row: str, t, v, temp, target_rms: float, sign: float, on=None
):
    """Bisection (log strength) for the effect's contribution RMS = target_rms (m); ``on``:
    an effect already on (a pair's first: ``{"names": [...], params}``), kept on."""
    on = dict(on or {})
    plant.effect = on
    base = plant.noise_free(t, v, temp)
    names = [*on.get("names", []), row]

    def contribution(s: float) -> float:
        plant.effect = {**on, **effect_params(row, s, sign, plant, v), "names": names}
        return float(np.sqrt(np.mean((plant.noise_free(t, v, temp) - base) ** 2)))

    lo, hi = np.log(STRENGTH_RANGE[row][0]), np.log(STRENGTH_RANGE[row][1])
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        if contribution(float(np.exp(mid))) < target_rms:
            lo = mid
        else:
            hi = mid
    size = contribution(float(np.exp(0.5 * (lo + hi))))
    return size


@dataclass
class Case:
    """One random case: the plant, its calibration and reference runs, the measured run
    with the hidden effect ``row`` of contribution RMS ``effect_rms_m``."""

    row: str
    plant: ForeignPlant
    calibration: list[RunData]
    references: list[RunData]
    measured: RunData
    effect_rms_m: float


def make_case(row: str, rng: np.random.Generator) -> Case:
    if row not in ROWS:
        raise ValueError(f"row: unknown {row!r}; known: {list(ROWS)}")
    plant, cal, refs = plant_and_references(rng)
    t, v, temp = measured_signal(row, rng)
    size = 0.0
    if row != "none":
        target = plant.noise_m * float(np.exp(rng.uniform(*np.log(EFFECT_MULTIPLE))))
        size = set_effect_size(plant, row, t, v, temp, target, float(rng.choice([-1.0, 1.0])))
    return Case(row, plant, cal, refs, plant.measure(t, v, temp, rng), size)


def plant_and_references(rng: np.random.Generator):
    """(a random plant, its calibration triangles, its reference records), effect off."""
    plant = ForeignPlant.random(rng)
    flat = 25.0
    cal = []
    for amp in (0.3, 0.6, 0.9):
        t, v = triangle(amp * V_MAX, 0.1, 20.0, 50.0)
        cal.append(plant.measure(t, v, np.full(t.size, flat), rng))
    refs = []  # calibration-like records of three kinds, the model not fitted to them
    t, v = triangle(rng.uniform(0.4, 0.8) * V_MAX, 0.2, 10.0, 50.0)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    t, v = staircase(rng, 1.0, 6, 50.0)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    f = rng.uniform(0.1, 0.3)
    t, v = sines(rng, 50.0, (f,), 2.0 / f)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    return plant, cal, refs


def identify_nominal(case: Case, identify: Callable[..., Any]) -> dict[str, Any]:
    """The nominal model: ``identify(runs, parts)`` on the calibration triangles."""
    return identify([("hysteresis", r) for r in case.calibration], ["hysteresis"]).params


__all__ = [
    "RINGING_ROW",
    "ROWS",
    "Case",
    "ForeignPlant",
    "RingingCase",
    "identify_nominal",
    "make_case",
    "make_ringing_case",
]


# ----------------------------------------------------------------------------- ringing
# issue 28: a record whose voltage jump is not a clean step rings a mode near 970 Hz at
# 5 kHz (about 14 um peak to peak, decaying within about 10 ms), then a 1 Hz sine; the
# hysteresis is identified on the steady part (the sine) only
RINGING_ROW = "ringing"
RINGING_FS = 5000.0  # Hz
RINGING_MODE_HZ = (900.0, 1050.0)  # the ringing mode, uniform
RINGING_DECAY_S = (0.008, 0.012)  # envelope down to 5 % (ln 20 / (zeta wn)), uniform
RINGING_EDGE_S = (0.0006, 0.0016)  # the drive's edge: a raised cosine this long, uniform
RINGING_MULTIPLE = (10.0, 150.0)  # the ring's peak after the edge / noise, log-uniform
RINGING_JUMP_S = 0.1  # the jump's start (s)
RINGING_SINE_S = 0.7  # the 1 Hz sine's start (s): the steady part
RINGING_SINE_CYCLES = 4


def smeared_jump(t: np.ndarray, t0: float, v0: float, v1: float, rise_s: float) -> np.ndarray:
    """v0 -> v1 (V) from t0 (s) along a raised cosine of rise_s (s): a jump that is not
    a clean one-sample step (an amplifier's limited slew rate)."""
    x = np.clip((t - t0) / rise_s, 0.0, 1.0)
    return v0 + (v1 - v0) * 0.5 * (1.0 - np.cos(np.pi * x))


def ringing_signal(rng: np.random.Generator, fs: float = RINGING_FS):
    """(t s, v V, the edge's duration s): rest, a smeared jump at RINGING_JUMP_S, a
    hold, then a 1 Hz sine from RINGING_SINE_S (starting at the hold's level, phase
    continuous) for RINGING_SINE_CYCLES cycles."""
    t = _time(RINGING_SINE_S + RINGING_SINE_CYCLES, fs)
    v0, v1 = rng.uniform(0.05, 0.2) * V_MAX, rng.uniform(0.55, 0.8) * V_MAX
    rise = float(rng.uniform(*RINGING_EDGE_S))
    v = smeared_jump(t, RINGING_JUMP_S, v0, v1, rise)
    lo, hi = 0.05 * V_MAX, 0.95 * V_MAX
    mid, amp = 0.5 * (lo + hi), 0.5 * (hi - lo)
    phase = float(np.arcsin(np.clip((v1 - mid) / amp, -1.0, 1.0)))
    sine = mid + amp * np.sin(2 * np.pi * 1.0 * (t - RINGING_SINE_S) + phase)
    return t, np.where(t >= RINGING_SINE_S, sine, v), rise


@dataclass
class RingingCase:
    """The ringing record (``measured``, the whole record), its steady part
    (``steady``: the sine, for ``identify --parts hysteresis``), the ring's peak after
    the drive's edge (m, noise-free contribution of the mode) and the mode (Hz, zeta)."""

    plant: ForeignPlant
    measured: RunData
    steady: RunData
    ring_peak_m: float
    mode_hz: float
    zeta: float
    row: str = RINGING_ROW
    references: list[RunData] = field(default_factory=list)

    @property
    def effect_rms_m(self) -> float:
        return self.ring_peak_m


def make_ringing_case(rng: np.random.Generator) -> RingingCase:
    """One random ringing case (module section "ringing"): a random foreign plant whose
    first mode is the ringing mode (share 0.9, the second 2.2..4 x higher), its sensor
    noise set so that the ring's peak after the edge is ``RINGING_MULTIPLE`` x the
    noise."""
    plant = ForeignPlant.random(rng)
    f = rng.uniform(*RINGING_MODE_HZ)
    zeta = float(np.log(20.0) / (2 * np.pi * f * rng.uniform(*RINGING_DECAY_S)))
    plant.modes_hz = (f, f * rng.uniform(2.2, 4.0))
    plant.mode_share = 0.9
    plant.sensor_cutoff_hz = rng.uniform(2000.0, 2450.0)  # below Nyquist at 5 kHz
    t, v, rise = ringing_signal(rng)
    temp = np.full(t.size, 25.0)
    plant.effect = {}
    base = plant.noise_free(t, v, temp)
    plant.effect = {"name": "vibration", "zeta": zeta}
    ring = plant.noise_free(t, v, temp) - base
    # the ringing after the edge (during it, the mode's lag behind the ramp)
    after = (t >= RINGING_JUMP_S + rise) & (t < RINGING_JUMP_S + 0.02)
    peak = float(np.max(np.abs(ring[after])))
    plant.noise_m = peak / float(np.exp(rng.uniform(*np.log(RINGING_MULTIPLE))))
    plant.quantum_m = min(plant.quantum_m, plant.noise_m)
    run = plant.measure(t, v, temp, rng)
    steady = run.select(t >= RINGING_SINE_S)
    return RingingCase(plant, run, steady, peak, float(f), zeta)


def feedforward_drive(model_file: str, reference_m: np.ndarray, fs: float) -> np.ndarray:
    """Drive voltage (V) of the compensator chain for ``reference_m`` (m) with the stages
    the model file has (input shaper, creep compensator, hysteresis inverse; the others
    bypassed) and the default driver limits, as ``piezo-openloop feedforward`` runs it."""
    from piezo_openloop.graph.chain import BUILDERS, build_driver
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.params.files import load_params

    params = load_params(model_file)
    has = {"input_shaper": "shaper", "creep_compensator": "creep",
           "hysteresis_inverse": "hysteresis"}  # fmt: skip
    over: dict[str, Any] = {
        s: ({"model_file": str(model_file)} if part in params else {"enabled": False})
        for s, part in has.items()
    }
    over["*"] = {"sample_rate_hz": float(fs)}
    over["actuator_driver"] = {"limits": {"v_min": 0.0, "v_max": V_MAX}}
    run = resolve_run("default", None, over)
    x = np.asarray(reference_m, dtype=float)
    for stage in ("input_shaper", "creep_compensator", "hysteresis_inverse"):
        x = BUILDERS[stage](run[stage]).process(x)
    return np.asarray(build_driver(run["actuator_driver"]).process(x))
