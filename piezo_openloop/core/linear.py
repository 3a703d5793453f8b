"""Streaming discrete-time linear transfer function (shared by creep, dynamics, plants).

``DiscreteTransferFunction(b, a)`` realises

    Y(z)/U(z) = (b0 + b1 z^-1 + ... + bn z^-n) / (a0 + a1 z^-1 + ... + an z^-n)

in direct form II transposed, the same realisation as ``scipy.signal.lfilter``, so that
``step`` (plain floats) and ``process`` (lfilter with ``zi``) give the same numbers to
rounding and share one state vector.  Units are those of the signals (the block is unit
agnostic); the sample period only matters to :meth:`DiscreteTransferFunction.from_continuous`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.block import StreamingBlock


class DiscreteTransferFunction(StreamingBlock):
    """y = B(z^-1)/A(z^-1) u, direct form II transposed (``scipy.signal.lfilter``).

    ``b`` and ``a`` are the coefficient lists in powers of z^-1; they are normalised so
    that a0 = 1 and padded to equal length.  ``feedthrough`` is b0 (the direct term D);
    :meth:`free_response` is the output the block would give at the current sample for a
    zero input, which lets a caller close an algebraic loop through the block (see
    ``LinearCreepCompensator``).
    """

    def __init__(
        self,
        b: Sequence[float] | np.ndarray,
        a: Sequence[float] | np.ndarray,
        sample_period: float | None = None,
    ):
        b_arr = np.atleast_1d(np.asarray(b, dtype=float)).ravel()
        a_arr = np.atleast_1d(np.asarray(a, dtype=float)).ravel()
        if b_arr.size == 0 or not np.all(np.isfinite(b_arr)):
            raise ValueError("b: numerator coefficients must be a non-empty finite sequence")
        if a_arr.size == 0 or not np.all(np.isfinite(a_arr)) or a_arr[0] == 0.0:
            raise ValueError("a: denominator must be finite with a[0] != 0")
        if sample_period is not None and not (np.isfinite(sample_period) and sample_period > 0):
            raise ValueError(f"sample_period must be > 0 (s), got {sample_period!r}")
        self.sample_period = None if sample_period is None else float(sample_period)
        n = max(b_arr.size, a_arr.size)
        self.b = np.zeros(n)
        self.a = np.zeros(n)
        self.b[: b_arr.size] = b_arr / a_arr[0]
        self.a[: a_arr.size] = a_arr / a_arr[0]
        self.order = n - 1
        self._b_list = [float(v) for v in self.b]
        self._a_list = [float(v) for v in self.a]
        self._z = [0.0] * self.order
        self.feedthrough = self._b_list[0]

    @classmethod
    def from_continuous(
        cls,
        num: Sequence[float],
        den: Sequence[float],
        Ts: float,
        method: str = "zoh",
    ) -> DiscreteTransferFunction:
        """Discretise the continuous G(s) = num(s)/den(s) at sample period ``Ts`` (s).

        ``method`` is any ``scipy.signal.cont2discrete`` method; the default "zoh" is exact
        for an input held constant over each sample (a DAC), so the sampled step response
        equals the continuous one at t = k Ts.
        """
        if not (np.isfinite(Ts) and Ts > 0):
            raise ValueError(f"Ts: sample period must be a positive number of seconds, got {Ts}")
        num_arr = np.atleast_1d(np.asarray(num, dtype=float))
        den_arr = np.atleast_1d(np.asarray(den, dtype=float))
        if np.trim_zeros(num_arr, "f").size > np.trim_zeros(den_arr, "f").size:
            raise ValueError("num: G(s) must be proper (deg num <= deg den)")
        from scipy import signal  # here, not at the top: see core/__init__.py

        numd, dend, _ = signal.cont2discrete((num_arr, den_arr), float(Ts), method=method)
        numd = np.asarray(numd, dtype=float).ravel()
        # cont2discrete leaves ~1e-17 residue where the exact coefficient is zero
        numd[np.abs(numd) < 1e-14 * np.max(np.abs(numd))] = 0.0
        return cls(numd, dend)

    @property
    def state(self) -> np.ndarray:
        """The DF-II-T state (same meaning as ``zi`` of ``scipy.signal.lfilter``)."""
        return np.array(self._z, dtype=float)

    @state.setter
    def state(self, z: Sequence[float] | np.ndarray) -> None:
        z_arr = np.asarray(z, dtype=float).ravel()
        if z_arr.size != self.order:
            raise ValueError(f"state: expected {self.order} values, got {z_arr.size}")
        self._z = [float(v) for v in z_arr]

    def dc_gain(self) -> float:
        """B(1)/A(1); inf for a pole at z = 1."""
        den = float(np.sum(self.a))
        return float(np.sum(self.b)) / den if den != 0.0 else float("inf")

    def set_steady_state(self, u: float) -> None:
        """Put the block in the equilibrium for a constant input ``u`` (needs A(1) != 0)."""
        if self.order == 0:
            return
        from scipy import signal  # here, not at the top: see core/__init__.py

        zi = signal.lfilter_zi(self.b, self.a)
        self._z = [float(v) * float(u) for v in zi]

    def reset(self) -> None:
        self._z = [0.0] * self.order

    def free_response(self) -> float:
        """Output at the current sample for u = 0 (no state change)."""
        return self._z[0] if self.order else 0.0

    def step(self, u: float) -> float:
        u = float(u)
        b = self._b_list
        z = self._z
        n = self.order
        if n == 0:
            return b[0] * u
        y = b[0] * u + z[0]
        a = self._a_list
        for i in range(n - 1):
            z[i] = b[i + 1] * u + z[i + 1] - a[i + 1] * y
        z[n - 1] = b[n] * u - a[n] * y
        return y

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"u: process() takes a 1-D array, got shape {x.shape}")
        if self.order == 0:
            return self._b_list[0] * x
        if x.size == 0:
            return x.copy()
        from scipy import signal  # here, not at the top: see core/__init__.py

        y, zf = signal.lfilter(self.b, self.a, x, zi=np.array(self._z))
        self._z = [float(v) for v in zf]
        return y

    def to_params(self) -> dict[str, object]:
        """{"type": "transfer_function", "b": [...], "a": [...]} (a[0] = 1), plus
        ``sample_period`` (s) when the block was given one."""
        out: dict[str, object] = {
            "type": "transfer_function",
            "b": [float(v) for v in self.b],
            "a": [float(v) for v in self.a],
        }
        if self.sample_period is not None:
            out["sample_period"] = self.sample_period
        return out

    @classmethod
    def from_params(cls, params: dict[str, object]) -> DiscreteTransferFunction:
        try:
            ts = params.get("sample_period")
            return cls(params["b"], params["a"], None if ts is None else float(ts))  # type: ignore[arg-type]
        except KeyError as exc:
            raise ValueError(f"{exc.args[0]}: missing from transfer function parameters") from None
