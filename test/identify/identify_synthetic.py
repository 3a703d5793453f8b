"""A synthetic measured actuator for the identification tests (core models only).

V -> PI hysteresis (m) -> log creep (m/m, bimorph paper eq. (12)) -> lightly damped
second-order mode -> + white sensor noise.  The same continuous-time plant is sampled
at whatever rate a run needs (ZOH-exact mode, rate-independent PI and creep kernel).
"""

from __future__ import annotations

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.creep import LogCreepKernel
from piezo_openloop.core.dynamics import SecondOrderModel
from piezo_openloop.core.hysteresis import PrandtlIshlinskii
from piezo_openloop.io.run_data import RunData

MODE_HZ = 300.0
ZETA = 0.03
LAM = 0.04  # creep per decade
NOISE_M = 5e-9


def true_pi() -> PrandtlIshlinskii:
    """16 operators over 0..90 V, about 100 um at 90 V and 12 % loop width."""
    r = np.arange(16) * 6.0
    w = np.concatenate([[0.55e-6], 0.12e-6 * np.exp(-r[1:] / 25.0)])
    return PrandtlIshlinskii(r, w)


class SyntheticActuator(StreamingBlock):
    """V -> m at ``sample_rate_hz``; ``seed`` for the sensor noise (std ``noise_m``)."""

    def __init__(self, sample_rate_hz: float, seed: int = 0, noise_m: float = NOISE_M) -> None:
        ts = 1.0 / sample_rate_hz
        self.pi = true_pi()
        self.creep = LogCreepKernel(1.0, LAM, ts)
        self.mode = SecondOrderModel(2 * np.pi * MODE_HZ, ZETA).to_discrete(ts)
        self.rng = np.random.default_rng(seed)
        self.noise_m = noise_m

    def reset(self) -> None:
        for b in (self.pi, self.creep, self.mode):
            b.reset()

    def step(self, u: float) -> float:
        y = self.mode.step(self.creep.step(self.pi.step(u)))
        return y + self.noise_m * float(self.rng.standard_normal())

    def process(self, u) -> np.ndarray:
        y = self.mode.process(self.creep.process(self.pi.process(np.asarray(u, dtype=float))))
        return y + self.noise_m * self.rng.standard_normal(y.size)


def measured_run(v: np.ndarray, fs: float, seed: int = 0, source: str = "") -> RunData:
    """Drive the synthetic actuator with ``v`` (V) from rest at ``fs`` (Hz)."""
    y = SyntheticActuator(fs, seed).process(v)
    t = np.arange(v.size) / fs
    return RunData(time=t, drive_voltage=v, displacement=y, sample_rate_hz=fs, source=source)


def triangles(peaks_v=(30.0, 60.0, 90.0), period_s: float = 10.0, fs: float = 1000.0):
    """One 0 -> peak -> 0 triangle per peak (V), ``period_s`` each, then t, v."""
    n = round(period_s * fs)
    phase = np.arange(n) / n
    unit = 1.0 - np.abs(2.0 * phase - 1.0)
    v = np.concatenate([p * unit for p in peaks_v])
    return np.arange(v.size) / fs, v


def step_voltage(volts: float, duration_s: float, fs: float, t_step: float) -> np.ndarray:
    """0 V until ``t_step`` (s), then ``volts`` held to ``duration_s``."""
    t = np.arange(round(duration_s * fs)) / fs
    return np.where(t >= t_step, volts, 0.0)
