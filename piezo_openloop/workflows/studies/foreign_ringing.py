"""The ringing case of the foreign plants (:mod:`.foreign_plants`, issue 28): a voltage
jump that is not a clean step rings the plant's first mode, then a 1 Hz sine, the steady
part the hysteresis is identified on.  numpy only (plus RunData).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from piezo_openloop.io.run_data import RunData
from piezo_openloop.workflows.studies.foreign_chain import V_MAX, ForeignPlant
from piezo_openloop.workflows.studies.foreign_signals import _time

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
