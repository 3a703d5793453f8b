"""Driver electronics: DAC quantisation and the high-voltage amplifier.

The bimorph paper's set-up: NI PCI-6221 (16 bit, +-10 V) into a CoreMorrow E01.C3
amplifier (bandwidth 1 kHz into 2 uF); the thesis: dSPACE MicroLabBox DAC (+-10 V) into
an FLC A400DI (x20, +-200 V, DC to MHz) with a 150 V saturation block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.block_lti import LFILTER_ABOVE


class Dac(StreamingBlock):
    """Bipolar DAC: clip to +-``range_v`` and round to ``bits`` (0 = ideal, no rounding).

    Input the commanded voltage (V), output the DAC output voltage (V):
    ``round(clip(u) / lsb) * lsb`` with ``lsb = 2 range_v / 2**bits``, codes limited to
    ``[-2**(bits-1), 2**(bits-1) - 1]``.
    """

    def __init__(self, bits: int = 16, range_v: float = 10.0) -> None:
        if bits < 0 or bits > 32:
            raise ValueError(f"dac_bits must be in 0..32, got {bits!r}")
        if not range_v > 0:
            raise ValueError(f"dac_range_v must be > 0, got {range_v!r}")
        self.bits = int(bits)
        self.range_v = float(range_v)
        self.lsb = 2.0 * self.range_v / 2.0**self.bits if self.bits else 0.0
        if self.bits:
            self._lo = -(2.0 ** (self.bits - 1))
            self._hi = 2.0 ** (self.bits - 1) - 1.0

    def reset(self) -> None:
        pass

    def step(self, u: float) -> float:
        u = min(max(float(u), -self.range_v), self.range_v)
        if not self.bits:
            return u
        code = min(max(math.floor(u / self.lsb + 0.5), self._lo), self._hi)
        return code * self.lsb

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        # np.minimum(np.maximum()) is np.clip without its wrapper's cost
        x = np.minimum(np.maximum(np.asarray(u, dtype=float), -self.range_v), self.range_v)
        if not self.bits:
            return x
        code = np.minimum(np.maximum(np.floor(x / self.lsb + 0.5), self._lo), self._hi)
        return code * self.lsb


class Amplifier(StreamingBlock):
    """Voltage amplifier: gain, output limits, first-order bandwidth.

    ``target = clip(gain * u, output_min_v, output_max_v)`` (clipping only when
    ``saturation_enabled``), then ``tau V' = target - V`` with ``tau = 1 / (2 pi
    bandwidth_hz)`` discretised exactly for a target held over each step ``dt``:
    ``V[k] = e V[k-1] + (1 - e) target[k]``, ``e = exp(-dt / tau)``.  ``bandwidth_hz = 0``
    means infinite bandwidth (``V = target``).  Input DAC voltage (V), output the
    actuator voltage (V) at the end of each step.
    """

    def __init__(
        self,
        gain: float,
        dt: float,
        bandwidth_hz: float = 0.0,
        saturation_enabled: bool = False,
        output_min_v: float = -200.0,
        output_max_v: float = 200.0,
    ) -> None:
        if bandwidth_hz < 0:
            raise ValueError(f"bandwidth_hz must be >= 0, got {bandwidth_hz!r}")
        if saturation_enabled and not output_min_v < output_max_v:
            raise ValueError("output_min_v must be < output_max_v")
        self.gain = float(gain)
        self.saturation_enabled = bool(saturation_enabled)
        self.lo = float(output_min_v)
        self.hi = float(output_max_v)
        self.time_constant_s = 1.0 / (2.0 * math.pi * bandwidth_hz) if bandwidth_hz > 0 else 0.0
        if self.time_constant_s > 0:
            e = math.exp(-dt / self.time_constant_s)
            self._b0 = 1.0 - e
            self._e = e
            self._b = np.array([self._b0])
            self._a = np.array([1.0, -e])
        self.reset()

    def reset(self) -> None:
        self._z = 0.0

    def target(self, u: float) -> float:
        """Amplifier output the input ``u`` (V) settles to (V)."""
        v = self.gain * float(u)
        if self.saturation_enabled:
            v = min(max(v, self.lo), self.hi)
        return v

    def step(self, u: float) -> float:
        v = self.target(u)
        if self.time_constant_s <= 0:
            return v
        y = self._z + self._b0 * v
        self._z = self._e * y
        return y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        v = self.gain * np.asarray(u, dtype=float)
        if self.saturation_enabled:
            v = np.minimum(np.maximum(v, self.lo), self.hi)
        if self.time_constant_s <= 0 or v.size == 0:
            return v
        if v.size <= LFILTER_ABOVE:  # short blocks: step's recursion (lfilter's ~30 us)
            out = v.tolist()
            z, b0, e = self._z, self._b0, self._e
            for k, vk in enumerate(out):
                out[k] = y = z + b0 * vk
                z = e * y
            self._z = z
            return np.array(out)
        from scipy.signal import lfilter  # here, not at the top: see core/__init__.py

        y, zf = lfilter(self._b, self._a, v, zi=np.array([self._z]))
        self._z = float(zf[0])
        return y
