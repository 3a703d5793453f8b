"""Prandtl-Ishlinskii (PI) hysteresis model and its analytic inverse.

docs/models.md s.2 (bimorph paper eqs. (1)-(3), (6), (10), (11); Kuhnen & Janocha 2001)::

    y(k) = offset + sum_i w_i z_{r_i}(k),   0 = r_0 < r_1 < ... < r_n,  z_{r_0} = x

The inverse of a PI model is again a PI model (Kuhnen & Janocha 2001)::

    r'_i = phi(r_i) = sum_{j<=i} w_j (r_i - r_j)
    w'_0 = 1 / w_0,   w'_i = -w_i / (W_i W_{i-1}),   W_i = w_0 + ... + w_i
    z'_i = W_i z_i + sum_{j>i} w_j z_j + offset          (states, see below)
    offset' = -offset / W_n

It exists when every cumulative weight W_i > 0 (strictly increasing loading curve).
The ``+ offset`` in the inverse states and ``offset'`` come from applying the offset-free
inverse to (y - offset): play_r(y - c) with state s equals play_r(y) with state s + c, minus c.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.play import _as_1d, play_operator_matrix

ArrayLike = Sequence[float] | np.ndarray

#: blocks longer than this go through the vectorised play scan; shorter ones step
_SCAN_ABOVE = 256


def _check_thresholds(thresholds: np.ndarray) -> None:
    if thresholds.size < 1:
        raise ValueError("thresholds must hold at least r_0 = 0")
    if not np.all(np.isfinite(thresholds)):
        raise ValueError("thresholds must be finite")
    if thresholds[0] != 0.0:
        raise ValueError(f"thresholds[0] must be 0 (the linear part), got {thresholds[0]!r}")
    if np.any(np.diff(thresholds) <= 0):
        raise ValueError("thresholds must be strictly increasing: 0 = r_0 < r_1 < ...")


def _initial_state(initial_state: ArrayLike | None, thresholds: np.ndarray) -> np.ndarray:
    """Play states z_i(-1), one per threshold (default 0: demagnetised), checked finite."""
    if initial_state is None:
        return np.zeros_like(thresholds)
    z0 = _as_1d(initial_state, "initial_state").copy()
    if z0.shape != thresholds.shape:
        raise ValueError(
            f"initial_state must have one entry per threshold ({thresholds.size}), got {z0.size}"
        )
    if not np.all(np.isfinite(z0)):
        raise ValueError("initial_state must be finite")
    return z0


class PrandtlIshlinskii(StreamingBlock):
    """PI hysteresis model, input x -> output y (e.g. V -> m); one instance per channel.

    Parameters
    ----------
    thresholds : r_0 = 0 < r_1 < ... < r_n, unit of x (e.g. V).
    weights : w_0 .. w_n, unit of y per unit of x (e.g. m/V); individual w_i (i >= 1) may
        be negative; the inverse needs every cumulative sum W_i > 0.
    offset : constant added to the output (unit of y).
    initial_state : play operator states z_i(-1), one per threshold (unit of x); default 0
        (the demagnetised state).  Entry 0 (r_0 = 0) is the previous input and has no
        effect on the output.  Any values are accepted by the forward model; the inverse
        needs an admissible state (one that an input history can produce:
        |z_i - z_j| <= |r_i - r_j| for i, j >= 1).

    ``step`` uses plain Python floats (no allocation); ``process`` uses the exact
    vectorised play scan of :mod:`.play` and equals ``step`` bit for bit.
    """

    type_name = "pi"

    def __init__(
        self,
        thresholds: ArrayLike,
        weights: ArrayLike,
        offset: float = 0.0,
        initial_state: ArrayLike | None = None,
    ) -> None:
        r = _as_1d(thresholds, "thresholds").copy()
        w = _as_1d(weights, "weights").copy()
        _check_thresholds(r)
        if w.shape != r.shape:
            raise ValueError(f"weights must have one entry per threshold ({r.size}), got {w.size}")
        if not np.all(np.isfinite(w)):
            raise ValueError("weights must be finite")
        if not np.isfinite(offset):
            raise ValueError(f"offset must be finite, got {offset!r}")
        z0 = _initial_state(initial_state, r)
        self.thresholds = r
        self.weights = w
        self.offset = float(offset)
        self.initial_state = z0
        # Hot-path copies as Python floats / lists (operators i >= 1 only).
        self._w0 = float(w[0])
        self._r = [float(v) for v in r[1:]]
        self._w = [float(v) for v in w[1:]]
        self._n = len(self._r)
        self.reset()

    # ------------------------------------------------------------------ streaming
    def reset(self) -> None:
        """Return to ``initial_state``."""
        self._z = [float(v) for v in self.initial_state[1:]]
        self._x_last = float(self.initial_state[0])

    @property
    def state(self) -> np.ndarray:
        """Current play states z_i (entry 0: the last input), unit of x."""
        return np.array([self._x_last, *self._z])

    def step(self, u: float) -> float:
        """One sample: input x (e.g. V) -> output y (e.g. m)."""
        x = float(u)
        self._x_last = x
        z = self._z
        r = self._r
        w = self._w
        y = self.offset + self._w0 * x
        for i in range(self._n):
            zi = z[i]
            lo = x - r[i]
            if zi < lo:
                z[i] = zi = lo
            else:
                hi = x + r[i]
                if zi > hi:
                    z[i] = zi = hi
            y += w[i] * zi
        return y

    def process(self, u: ArrayLike) -> np.ndarray:
        """Batch of samples from the current state; equals repeated ``step`` exactly."""
        x = _as_1d(u, "u")
        if x.size == 0:
            return np.empty(0)
        if x.size <= _SCAN_ABOVE:  # a short block: step's loop (the scan costs ~80 us)
            step = self.step
            return np.array([step(v) for v in x.tolist()])
        y = self.offset + self._w0 * x
        if self._n:
            z = play_operator_matrix(x, self._r, self._z)
            for i in range(self._n):
                y += self._w[i] * z[i]
            self._z = [float(v) for v in z[:, -1]]
        self._x_last = float(x[-1])
        return y

    # ------------------------------------------------------------------ model maths
    @property
    def cumulative_weights(self) -> np.ndarray:
        """W_i = w_0 + ... + w_i: slope of the loading curve on [r_i, r_{i+1})."""
        return np.cumsum(self.weights)

    def loading_curve(self, x: ArrayLike | float) -> np.ndarray:
        """Output along the initial loading curve from the zero state, unit of y.

        offset + phi(x) with phi(x) = sum_{r_i <= |x|} w_i (|x| - r_i) sign(x)
        (docs/models.md s.2); the output the model gives when its input moves monotonically
        from 0 to x starting at the demagnetised state.
        """
        xs = np.asarray(x, dtype=float)
        ax = np.abs(xs)[..., None]
        phi = np.sum(self.weights * np.maximum(ax - self.thresholds, 0.0), axis=-1)
        return self.offset + np.sign(xs) * phi

    def is_admissible_state(self, state: ArrayLike | None = None, rtol: float = 1e-9) -> bool:
        """True if the play states are 1-Lipschitz in r (reachable by some input history)."""
        z = self.initial_state if state is None else _as_1d(state, "state")
        if z.size < 3:
            return True
        scale = max(1.0, float(np.max(np.abs(z))), float(self.thresholds[-1]))
        return bool(np.all(np.abs(np.diff(z[1:])) <= np.diff(self.thresholds[1:]) + rtol * scale))

    def _inverse_states(self, z: np.ndarray) -> np.ndarray:
        w = self.weights
        big_w = self.cumulative_weights
        # tail_i = sum_{j>i} w_j z_j
        prod = w * z
        tail = np.concatenate([np.cumsum(prod[::-1])[::-1][1:], [0.0]])
        return big_w * z + tail + self.offset

    def inverse(self, current_state: bool = False) -> PrandtlIshlinskii:
        """Analytic inverse (Kuhnen & Janocha 2001) mapping y -> x, as a PI model.

        Its initial state is the transform of this model's ``initial_state``, and it
        starts there; with ``current_state=True`` it starts instead from the transform of
        this model's current state (to take over from a running model).  So
        ``inverse().process(forward(x)) == x`` when both start from the same history.
        Raises ValueError if any cumulative weight W_i <= 0 or the state is not admissible.
        """
        big_w = self.cumulative_weights
        if np.any(big_w <= 0):
            bad = int(np.argmax(big_w <= 0))
            raise ValueError(
                f"weights: cumulative weight W_{bad} = {big_w[bad]!r} <= 0, the PI model is "
                "not invertible (loading curve not strictly increasing)"
            )
        checks = [("initial_state", self.initial_state)]
        if current_state:
            checks.append(("state", self.state))
        for name, z in checks:
            if not self.is_admissible_state(z):
                raise ValueError(
                    f"{name} is not admissible (|z_i - z_j| > |r_i - r_j|): no input history "
                    "produces it and the PI inverse is not exact for it"
                )
        r, w = self.thresholds, self.weights
        r_inv = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(r.size)])
        w_inv = np.empty_like(w)
        w_inv[0] = 1.0 / w[0]
        w_inv[1:] = -w[1:] / (big_w[1:] * big_w[:-1])
        inv = PrandtlIshlinskii(
            r_inv,
            w_inv,
            offset=-self.offset / big_w[-1],
            initial_state=self._inverse_states(self.initial_state),
        )
        if current_state:
            current = self._inverse_states(self.state)
            inv._z = [float(v) for v in current[1:]]
            inv._x_last = float(current[0])
        return inv

    # ------------------------------------------------------------------ parameters
    def to_params(self) -> dict[str, Any]:
        """ROS 2-parameter-safe dict (type, thresholds, weights, offset, initial_state)."""
        return {
            "type": self.type_name,
            "thresholds": [float(v) for v in self.thresholds],
            "weights": [float(v) for v in self.weights],
            "offset": self.offset,
            "initial_state": [float(v) for v in self.initial_state],
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PrandtlIshlinskii:
        """Inverse of :meth:`to_params`; ``offset`` and ``initial_state`` are optional."""
        _check_type(params, cls.type_name)
        for key in ("thresholds", "weights"):
            if key not in params:
                raise ValueError(f"PI params: missing '{key}'")
        state = params.get("initial_state")
        return cls(
            params["thresholds"],
            params["weights"],
            offset=float(params.get("offset", 0.0)),
            initial_state=None if state is None or len(state) == 0 else state,
        )

    def __repr__(self) -> str:
        return (
            f"PrandtlIshlinskii(n_operators={self.thresholds.size}, "
            f"r_max={self.thresholds[-1]:.4g}, offset={self.offset:.4g})"
        )


def _check_type(params: Mapping[str, Any], expected: str) -> None:
    if not isinstance(params, Mapping):
        raise ValueError(f"params must be a mapping, got {type(params).__name__}")
    kind = params.get("type", expected)
    if kind != expected:
        raise ValueError(f"params 'type' is {kind!r}, expected {expected!r}")
