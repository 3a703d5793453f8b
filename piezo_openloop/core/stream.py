"""A scenario's reference as it streams, taken by sample index in increasing order (no
ROS import): what the ``reference_generator`` node publishes, generated chunk by chunk
(:func:`piezo_openloop.core.reference.reference_chunks`), so its memory does not grow
with the duration of the run."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from piezo_openloop.core.reference import CHUNK_SAMPLES, reference_chunks, sample_count


class ReferenceStream:
    """Samples k = start .. stop - 1 of a scenario's reference (m), each range starting
    where the last one stopped (or later).  Holds at most the samples asked for plus one
    chunk; the values equal ``reference_signal(scenario, sample_times(n, fs))`` sample
    for sample."""

    def __init__(
        self, scenario: Mapping[str, Any], sample_rate_hz: float, chunk: int = CHUNK_SAMPLES
    ) -> None:
        self.n = sample_count(scenario, sample_rate_hz)
        self._chunks = reference_chunks(scenario, sample_rate_hz, chunk)
        self._k0 = 0  # index of self._buf[0]
        self._buf = np.empty(0)

    def take(self, start: int, stop: int) -> np.ndarray:
        """The reference of samples ``start`` .. ``stop`` - 1 (clipped to the run)."""
        stop = min(stop, self.n)
        if start < self._k0:
            raise ValueError(f"start {start}: the stream is past sample {self._k0}")
        if stop <= start:
            return np.empty(0)
        while self._k0 + self._buf.size < stop:
            k0, values = next(self._chunks)
            if self._buf.size == 0:
                self._k0, self._buf = k0, np.asarray(values, dtype=float)
            else:
                self._buf = np.concatenate([self._buf, values])
        out = self._buf[start - self._k0 : stop - self._k0].copy()
        self._buf = self._buf[stop - self._k0 :]
        self._k0 = stop
        return out
