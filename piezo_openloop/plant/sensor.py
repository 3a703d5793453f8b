"""Displacement sensor: offset, white noise, quantisation, delay.

The bimorph paper's MICRO-EPSILON ILD2300-2 (resolution 30 nm), the thesis's Keyence
LK-G87 (repeatability 0.2 um, display step 0.01 um).  Measured value:

    y_m[k] = q( y[k - d] + offset + sigma n[k - d] ),  q(v) = res * floor(v / res + 1/2)

with ``n`` standard normal from a seeded ``numpy.random.Generator``, drawn in fixed
blocks so that stepping and batch processing consume the same numbers (bit-for-bit
reproducible for a given seed whatever the call pattern).  Before ``d`` samples have
passed the sensor reads the noiseless initial value ``q(offset)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.block import StreamingBlock

NOISE_BLOCK = 4096


class DisplacementSensor(StreamingBlock):
    """Input true displacement (m), output the measured displacement (m).

    Args:
        resolution_m: quantisation step (m), 0 = none.
        noise_std_m: white noise standard deviation (m), 0 = none.
        delay_samples: pure delay (samples), >= 0.
        offset_m: constant offset (m).
        seed: seed of the noise generator (None: fresh entropy).
    """

    def __init__(
        self,
        resolution_m: float = 0.0,
        noise_std_m: float = 0.0,
        delay_samples: int = 0,
        offset_m: float = 0.0,
        seed: int | None = None,
    ) -> None:
        if resolution_m < 0:
            raise ValueError(f"sensor.resolution_m must be >= 0, got {resolution_m!r}")
        if noise_std_m < 0:
            raise ValueError(f"sensor.noise_std_m must be >= 0, got {noise_std_m!r}")
        if delay_samples < 0:
            raise ValueError(f"sensor.delay_samples must be >= 0, got {delay_samples!r}")
        self.resolution_m = float(resolution_m)
        self.noise_std_m = float(noise_std_m)
        self.delay_samples = int(delay_samples)
        self.offset_m = float(offset_m)
        self.seed = seed
        if seed is None:
            self.seed = int(np.random.SeedSequence().entropy % (2**63))
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._noise: list[float] = []  # the current block of NOISE_BLOCK numbers (step)
        self._noise_arr = np.empty(0)  # the same numbers as an array (process)
        self._pos = 0
        first = self._quantise(self.offset_m)
        self._line = [first] * self.delay_samples
        self._head = 0

    def _quantise(self, v: float) -> float:
        r = self.resolution_m
        return r * math.floor(v / r + 0.5) if r > 0 else v

    def _refill(self) -> None:
        self._noise_arr = self._rng.standard_normal(NOISE_BLOCK)
        self._noise = self._noise_arr.tolist()
        self._pos = 0

    def _draw(self, n: int) -> np.ndarray:
        """Next ``n`` standard normal numbers from the block buffer."""
        out = np.empty(n)
        filled = 0
        while filled < n:
            if self._pos >= len(self._noise):
                self._refill()
            take = min(n - filled, len(self._noise) - self._pos)
            out[filled : filled + take] = self._noise_arr[self._pos : self._pos + take]
            self._pos += take
            filled += take
        return out

    def step(self, u: float) -> float:
        v = float(u) + self.offset_m
        if self.noise_std_m > 0:
            if self._pos >= len(self._noise):
                self._refill()
            v = v + self.noise_std_m * self._noise[self._pos]
            self._pos += 1
        v = self._quantise(v)
        if not self.delay_samples:
            return v
        out = self._line[self._head]
        self._line[self._head] = v
        self._head = (self._head + 1) % self.delay_samples
        return out

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        v = x + self.offset_m
        if self.noise_std_m > 0:
            v = v + self.noise_std_m * self._draw(x.size)
        r = self.resolution_m
        if r > 0:
            v = r * np.floor(v / r + 0.5)
        d = self.delay_samples
        if not d:
            return v
        line = self._line[self._head :] + self._line[: self._head]
        full = np.concatenate([np.asarray(line), v])
        self._line = full[-d:].tolist()
        self._head = 0
        return full[: x.size]
