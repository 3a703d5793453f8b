"""The streaming-block contract shared by every compensator and plant element.

A block maps one input sample to one output sample and carries its own state:

- ``reset()``      returns the block to its initial state;
- ``step(u)``      consumes one sample and returns one sample (floats, SI units);
- ``process(u)``   consumes an array of samples, continuing from the current state,
                   and leaves the block in the state that the same calls to ``step``
                   would have left it in.  It returns exactly what those calls would
                   return (to rounding, <= 1e-12 relative, where a subclass vectorises).

Multi-channel actuators use one instance per channel.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np


class StreamingBlock(ABC):
    """Base class: one sample in, one sample out, state carried between calls."""

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial state."""

    @abstractmethod
    def step(self, u: float) -> float:
        """Process one sample and return the output sample."""

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        """Process a batch of samples from the current state (default: loop over step)."""
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        out = np.empty_like(x)
        step = self.step
        for k in range(x.size):
            out[k] = step(float(x[k]))
        return out


class Identity(StreamingBlock):
    """A bypassed stage: output equals input."""

    def reset(self) -> None:
        pass

    def step(self, u: float) -> float:
        return float(u)

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        return np.array(u, dtype=float)


class Gain(StreamingBlock):
    """Static gain y = k u (e.g. the open-loop baseline V = y_r / k_static)."""

    def __init__(self, k: float) -> None:
        self.k = float(k)

    def reset(self) -> None:
        pass

    def step(self, u: float) -> float:
        return self.k * float(u)

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        return self.k * np.asarray(u, dtype=float)


class Series(StreamingBlock):
    """Blocks in series, left to right: y = b_n[... b_1[u]]."""

    def __init__(self, blocks: Sequence[StreamingBlock]) -> None:
        self.blocks = list(blocks)

    def reset(self) -> None:
        for b in self.blocks:
            b.reset()

    def step(self, u: float) -> float:
        y = float(u)
        for b in self.blocks:
            y = b.step(y)
        return y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        y = np.asarray(u, dtype=float)
        for b in self.blocks:
            y = b.process(y)
        return y
