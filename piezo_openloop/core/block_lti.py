"""A linear state-space recursion run over blocks of samples with a few matrix products.

    x[k+1] = A x[k] + B u[k],   y[k] = C x[k] + D u[k]

is, over ``L <= chunk`` samples from the state ``x0``,

    y = O x0 + T u,   O[k] = C A^k,   T[k, j] = C A^(k-1-j) B (j < k), T[k, k] = D,
    x[L] = A^L x0 + sum_j A^(L-1-j) B u[j]

with ``O``, ``T`` and the ``A^m B`` precomputed once.  A block of B samples then costs
three small matrix-vector products instead of B iterations of the recursion in Python
(or one ``scipy.signal.lfilter`` call per state, ~30 us of wrapper each).  The results
equal the recursion to rounding (the sums are grouped differently; the difference is
~1e-16 relative, well inside the 1e-12 of the streaming contract, core/block.py).  Every
chunk is padded to ``chunk`` samples, so a sample's value does not depend on how many
samples follow it in the call (the same products are summed in the same order).

Used by the creep compensator (core/creep) and the plant's linear parts (plant/).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CHUNK = 64  # samples per matrix product (64 x 64: below OpenBLAS's threading threshold)
#: inputs longer than this go through scipy.signal.lfilter where a block has that form
#: (per sample it is cheaper on long records; ~30 us per call on short blocks)
LFILTER_ABOVE = 4096


class ChunkedStateSpace:
    """The recursion above for one (A, B, C, D); the state is the caller's (``x`` in/out).

    ``a`` (n, n), ``b`` (n,), ``c`` (n,), ``d`` scalar; units those of the caller's
    signals and states.
    """

    def __init__(
        self,
        a: np.ndarray | Sequence[Sequence[float]],
        b: np.ndarray | Sequence[float],
        c: np.ndarray | Sequence[float],
        d: float,
        chunk: int = CHUNK,
    ) -> None:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        n = a.shape[0]
        b = np.asarray(b, dtype=float).reshape(n)
        c = np.asarray(c, dtype=float).reshape(n)
        if a.shape != (n, n) or chunk < 1:
            raise ValueError(f"a must be square and chunk >= 1, got {a.shape} and {chunk}")
        powers = np.empty((chunk + 1, n, n))
        powers[0] = np.eye(n)
        for k in range(chunk):
            powers[k + 1] = powers[k] @ a
        self.n = n
        self.chunk = chunk
        self._apow = powers
        self._obs = np.einsum("j,kji->ki", c, powers[:chunk])  # C A^k, (chunk, n)
        ab = powers[:chunk] @ b  # A^m B, (chunk, n)
        h = ab @ c  # C A^m B
        t = np.zeros((chunk, chunk))
        for k in range(1, chunk):
            t[k, :k] = h[k - 1 :: -1][:k]
        t[np.diag_indices(chunk)] = float(d)
        self._toeplitz = t
        self._reach = np.ascontiguousarray(ab[::-1].T)  # column m: A^(chunk-1-m) B
        self._pad = np.zeros(chunk)

    def run(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outputs for the 1-D input ``u`` from state ``x`` (n,), and the final state."""
        c = self.chunk
        out = np.empty(u.size)
        for s in range(0, u.size, c):
            seg = u[s : s + c]
            n_seg = seg.size
            if n_seg == c:
                full = seg
            else:
                full = self._pad.copy()
                full[:n_seg] = seg
            y = self._obs @ x + self._toeplitz @ full
            out[s : s + n_seg] = y[:n_seg]
            x = self._apow[n_seg] @ x + self._reach[:, c - n_seg :] @ seg
        return out, x
