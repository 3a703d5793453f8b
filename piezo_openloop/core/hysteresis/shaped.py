"""Shaped Prandtl-Ishlinskii model: play operators through nondecreasing shape functions.

::

    y(k) = offset + sum_i G_i( z_{r_i}(k) ),   0 = r_0 < r_1 < ... < r_n,  z_{r_0} = x

with z_r the play operators of :mod:`.play` and each G_i a nondecreasing piecewise-linear
function (knots k_i0 < ... < k_iK, segment slopes s_ij >= 0, G_i(k_i0) = 0; the first
and last segments extend linearly beyond the knots).  With every G_i linear this is the
PI model (docs/models.md s.2).  With nonlinear G_i it is the Preisach model written over play
operators (Krejci: a relay (alpha, beta) is up iff z_r > s with r = (alpha - beta)/2,
s = (alpha + beta)/2), so it keeps the wiping-out property but not Masing's rule: the
branches after a reversal no longer all have the shape of the doubled loading curve, and
the rising and falling strokes get shapes of their own (the bimorph paper models its lift
and return strokes separately for this reason).

The model is linear in the slopes s_ij, so identification is one bounded least-squares
problem (:func:`piezo_openloop.identify.hysteresis_fit.fit_shaped_pi_records`).  With
s_0j > 0 (operator 0, the reversible part) the output is strictly increasing along every
branch, and the inverse (:class:`ShapedPrandtlIshlinskiiInverse`) is exact: on a rising
branch y(x) = offset + sum_i G_i(max(x - r_i, z_i)) is piecewise linear in x, and the
inverse walks its breakpoints (operators starting to move, knots crossed) to the segment
that holds the target; a falling branch is the mirror image.

Units: x in V, y in m (any consistent pair works).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.play import _as_1d, play_operator_matrix
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import (
    _check_thresholds,
    _check_type,
    _initial_state,
)

ArrayLike = Sequence[float] | np.ndarray

#: breakpoints one inverse sample may walk before it is taken as non-convergent
MAX_WALK = 100_000


class ShapedPrandtlIshlinskii(StreamingBlock):
    """Forward model x -> y (e.g. V -> m), one instance per channel.

    Parameters
    ----------
    thresholds : r_0 = 0 < r_1 < ... < r_n (unit of x), n + 1 operators.
    knots : (n + 1, K) knots of each G_i, strictly increasing per row (unit of x), K >= 2;
        a flat sequence of (n + 1) * K values is accepted (ROS 2 parameters are flat).
    slopes : (n + 1, K - 1) segment slopes of each G_i (unit of y per unit of x), >= 0,
        row 0 (the reversible part) > 0; flat is accepted.
    offset : constant added to the output (unit of y).
    initial_state : play states z_i(-1) (unit of x), default 0 (demagnetised at 0);
        entry 0 is the previous input.

    ``step`` runs plain Python floats; ``process`` is vectorised and equals ``step`` bit
    for bit (same segment choice and summation order).
    """

    type_name = "shaped_pi"

    def __init__(
        self,
        thresholds: ArrayLike,
        knots: ArrayLike,
        slopes: ArrayLike,
        offset: float = 0.0,
        initial_state: ArrayLike | None = None,
    ) -> None:
        r = _as_1d(thresholds, "thresholds").copy()
        _check_thresholds(r)
        n = r.size
        k = np.asarray(knots, dtype=float)
        s = np.asarray(slopes, dtype=float)
        if k.ndim == 1:
            if k.size % n or k.size // n < 2:
                raise ValueError(
                    f"knots: need K >= 2 knots per operator ({n} operators), got {k.size} values"
                )
            k = k.reshape(n, -1)
        n_k = k.shape[1]
        if s.ndim == 1:
            if s.size != n * (n_k - 1):
                raise ValueError(
                    f"slopes: need {n_k - 1} per operator ({n * (n_k - 1)} values), got {s.size}"
                )
            s = s.reshape(n, -1)
        if k.shape != (n, n_k) or s.shape != (n, n_k - 1):
            raise ValueError(
                f"knots must be ({n}, K) and slopes ({n}, K - 1), got {k.shape} and {s.shape}"
            )
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(s))):
            raise ValueError("knots and slopes must be finite")
        if np.any(np.diff(k, axis=1) <= 0):
            raise ValueError("knots must be strictly increasing for every operator")
        if np.any(s < 0):
            raise ValueError("slopes must be >= 0 (every shape function nondecreasing)")
        if np.any(s[0] <= 0):
            raise ValueError("slopes of operator 0 (the reversible part) must be > 0")
        if not math.isfinite(offset):
            raise ValueError(f"offset must be finite, got {offset!r}")
        z0 = _initial_state(initial_state, r)
        self.thresholds = r
        self.knots = k
        self.slopes = s
        self.offset = float(offset)
        self.initial_state = z0
        # G_i at its knots: g_i0 = 0, g_ij = sum of slope * segment length
        self.knot_values = np.hstack([np.zeros((n, 1)), np.cumsum(s * np.diff(k, axis=1), axis=1)])
        self._r = [float(v) for v in r]
        self._k = [[float(v) for v in row] for row in k]
        self._s = [[float(v) for v in row] for row in s]
        self._g = [[float(v) for v in row] for row in self.knot_values]
        self._n = n
        self._last_segment = n_k - 2
        self.reset()

    # ------------------------------------------------------------------ shape functions
    def _segment(self, i: int, z: float) -> int:
        return min(max(bisect_right(self._k[i], z) - 1, 0), self._last_segment)

    def _shape(self, i: int, z: float, j: int) -> float:
        return self._g[i][j] + self._s[i][j] * (z - self._k[i][j])

    def shape(self, i: int, z: ArrayLike) -> np.ndarray:
        """G_i(z), vectorised (unit of y)."""
        zs = np.asarray(z, dtype=float)
        j = np.clip(np.searchsorted(self.knots[i], zs, side="right") - 1, 0, self._last_segment)
        return self.knot_values[i][j] + self.slopes[i][j] * (zs - self.knots[i][j])

    # ------------------------------------------------------------------ streaming
    def reset(self) -> None:
        """Return to ``initial_state``."""
        self._z = [float(v) for v in self.initial_state]

    @property
    def state(self) -> np.ndarray:
        """Current play states z_i (entry 0: the last input), unit of x."""
        return np.array(self._z)

    def output(self) -> float:
        """Model output for the current state (unit of y)."""
        y = self.offset
        for i, zi in enumerate(self._z):
            y += self._shape(i, zi, self._segment(i, zi))
        return y

    def step(self, u: float) -> float:
        """One sample: input x (e.g. V) -> output y (e.g. m)."""
        x = float(u)
        z = self._z
        y = self.offset
        for i in range(self._n):
            r = self._r[i]
            zi = min(max(z[i], x - r), x + r)
            z[i] = zi
            y += self._shape(i, zi, self._segment(i, zi))
        return y

    def process(self, u: ArrayLike) -> np.ndarray:
        """Batch form of :meth:`step` (same result, state carried over)."""
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError("input must be 1-D")
        if x.size == 0:
            return np.empty(0)
        z = play_operator_matrix(x, self.thresholds, np.array(self._z))
        y = np.full(x.size, self.offset)
        for i in range(self._n):
            y = y + self.shape(i, z[i])
        self._z = [float(v) for v in z[:, -1]]
        return y

    def inverse(self) -> ShapedPrandtlIshlinskiiInverse:
        """The exact inverse y -> x, starting from this model's current state."""
        return ShapedPrandtlIshlinskiiInverse(self)

    # ------------------------------------------------------------------ params
    def to_params(self) -> dict[str, Any]:
        return {
            "type": self.type_name,
            "thresholds": [float(v) for v in self.thresholds],
            "knots": [float(v) for v in self.knots.ravel()],
            "slopes": [float(v) for v in self.slopes.ravel()],
            "offset": self.offset,
            "initial_state": [float(v) for v in self.initial_state],
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> ShapedPrandtlIshlinskii:
        _check_type(params, cls.type_name)
        for key in ("thresholds", "knots", "slopes"):
            if key not in params:
                raise ValueError(f"shaped_pi params: missing '{key}'")
        return cls(
            params["thresholds"],
            params["knots"],
            params["slopes"],
            float(params.get("offset", 0.0)),
            params.get("initial_state"),
        )


class ShapedPrandtlIshlinskiiInverse(StreamingBlock):
    """Exact inverse of :class:`ShapedPrandtlIshlinskii`: desired y -> x (e.g. m -> V).

    The targets are followed branch by branch.  A branch starts where the target sequence
    reverses (rising while each target is >= the previous one, falling while <=), from the
    play states z0_i and input x0 of that instant; along it the model output is the fixed
    piecewise-linear function of x

        rising:  y(x) = offset + sum_i G_i(max(x - r_i, z0_i)),   x >= x0
        falling: y(x) = offset + sum_i G_i(min(x + r_i, z0_i)),   x <= x0

    (docs/models.md s.2; the play states are z_i = clamp(z0_i, x - r_i, x + r_i) on it).
    Its segments (between operators starting to move and knots crossed) are walked
    lazily: each segment is described once by its start x_a, the output y_a there, its
    slope s_a and its end x_b, and a target t gives x = x_a + (t - y_a) / s_a on the first
    segment whose x stays <= x_b (rising; >= x_b falling), clamped to x >= x_a (<= x_a).
    Every x is thus a function of the branch and the target only, not of the samples
    before it on the branch: a sample that stays on the current segment costs one
    division, ``process`` (a lean loop over the same formula) equals ``step`` bit for bit,
    and x is monotone along a branch.  A non-finite target is
    passed through unchanged and leaves the state alone (the driver downstream refuses
    it).
    """

    type_name = "shaped_pi_inverse"

    def __init__(self, model: ShapedPrandtlIshlinskii) -> None:
        if not isinstance(model, ShapedPrandtlIshlinskii):
            raise ValueError(f"model must be a ShapedPrandtlIshlinskii, got {type(model).__name__}")
        self.model = model
        self.initial_state = model.state
        # knots in x on a rising (k + r_i) and a falling (k - r_i) branch
        self._knots_up = [[k + ri for k in row] for row, ri in zip(model._k, model._r, strict=True)]
        self._knots_down = [
            [k - ri for k in row] for row, ri in zip(model._k, model._r, strict=True)
        ]
        self.reset()

    def reset(self) -> None:
        m = self.model
        z = [float(v) for v in self.initial_state]
        self._x = z[0]
        self._t_prev = m.offset + sum(m._shape(i, zi, m._segment(i, zi)) for i, zi in enumerate(z))
        self._z0 = z  # play states at the start of the current branch
        self._gz = [m._shape(i, zi, m._segment(i, zi)) for i, zi in enumerate(z)]
        self._dir = 0  # +1 rising, -1 falling, 0 no branch yet
        # current segment: start x_a, output y_a there, slope s_a, end x_b
        self._seg = (self._x, self._t_prev, 1.0, self._x)

    # ------------------------------------------------------------------ state
    @property
    def _z(self) -> list[float]:
        """Current play states: clamp(z0_i, x - r_i, x + r_i) on the current branch."""
        x = self._x
        return [
            min(max(z0, x - ri), x + ri) for z0, ri in zip(self._z0, self.model._r, strict=True)
        ]

    @property
    def state(self) -> np.ndarray:
        """Current play states z_i (entry 0: the last output x), unit of x."""
        return np.array(self._z)

    # ------------------------------------------------------------------ branches
    def _eval_up(self, x: float) -> tuple[float, float, float]:
        """Rising branch at x: (y(x), right-hand slope, next breakpoint above x)."""
        m, z0, gz = self.model, self._z0, self._gz
        r, kx, k, g, s, last = m._r, self._knots_up, m._k, m._g, m._s, m._last_segment
        y, slope, nxt = m.offset, 0.0, math.inf
        for i in range(m._n):
            start = z0[i] + r[i]
            if x >= start:  # moving with x: G_i(x - r_i)
                kxi = kx[i]
                j = bisect_right(kxi, x) - 1
                j = 0 if j < 0 else (last if j > last else j)
                sij = s[i][j]
                y += g[i][j] + sij * (x - r[i] - k[i][j])
                slope += sij
                if j < last and kxi[j + 1] < nxt:
                    nxt = kxi[j + 1]
            else:  # held until x reaches z0_i + r_i
                y += gz[i]
                if start < nxt:
                    nxt = start
        return y, slope, nxt

    def _eval_down(self, x: float) -> tuple[float, float, float]:
        """Falling branch at x: (y(x), left-hand slope, next breakpoint below x)."""
        m, z0, gz = self.model, self._z0, self._gz
        r, kx, k, g, s, last = m._r, self._knots_down, m._k, m._g, m._s, m._last_segment
        y, slope, nxt = m.offset, 0.0, -math.inf
        for i in range(m._n):
            start = z0[i] - r[i]
            if x <= start:  # moving with x: G_i(x + r_i)
                kxi = kx[i]
                j = bisect_left(kxi, x) - 1
                j = 0 if j < 0 else (last if j > last else j)
                sij = s[i][j]
                y += g[i][j] + sij * (x + r[i] - k[i][j])
                slope += sij
                if j > 0 and kxi[j] > nxt:
                    nxt = kxi[j]
            else:  # held until x falls to z0_i - r_i
                y += gz[i]
                if start > nxt:
                    nxt = start
        return y, slope, nxt

    def _new_branch(self, up: bool) -> None:
        """Start a branch at the current x: play states clamped to x, first segment."""
        m = self.model
        x, r, z0, gz = self._x, m._r, self._z0, self._gz
        for i in range(m._n):
            zi = z0[i]
            lo, hi = x - r[i], x + r[i]
            zn = lo if zi < lo else (hi if zi > hi else zi)
            if zn != zi:
                z0[i] = zn
                gz[i] = m._shape(i, zn, m._segment(i, zn))
        self._dir = 1 if up else -1
        ya, sa, xb = (self._eval_up if up else self._eval_down)(x)
        self._seg = (x, ya, sa, xb)

    def _walk(self, t: float) -> float:
        """x for target t on the current branch: the first segment, from the current one
        on, whose linear piece reaches t before its end (then the current segment)."""
        xa, ya, sa, xb = self._seg
        up = self._dir > 0
        ev = self._eval_up if up else self._eval_down
        for _ in range(MAX_WALK):
            x = xa + (t - ya) / sa
            if up:
                if x <= xb:
                    x = xa if x < xa else x
                    break
            elif x >= xb:
                x = xa if x > xa else x
                break
            xa = xb
            ya, sa, xb = ev(xa)
        else:  # pragma: no cover
            raise RuntimeError("shaped_pi inverse: no convergence")
        self._seg = (xa, ya, sa, xb)
        return x

    # ------------------------------------------------------------------ streaming
    def step(self, u: float) -> float:
        """One sample: desired output y (e.g. m) -> input x (e.g. V)."""
        t = float(u)
        if not math.isfinite(t):
            return t
        d, tp = self._dir, self._t_prev
        if (d > 0 and t >= tp) or (d < 0 and t <= tp):
            pass
        elif t > tp:
            self._new_branch(True)
        elif t < tp:
            self._new_branch(False)
        else:  # no branch yet and the target is the initial output
            return self._x
        self._t_prev = t
        self._x = x = self._walk(t)
        return x

    def process(self, u: ArrayLike) -> np.ndarray:
        """:meth:`step` over a 1-D array: the same formula, with the targets that stay on
        the current segment handled inline."""
        ys = np.asarray(u, dtype=float)
        if ys.ndim != 1:
            raise ValueError("input must be 1-D")
        out = ys.tolist()
        step = self.step
        d, tp = self._dir, self._t_prev
        xa, ya, sa, xb = self._seg
        xl = self._x
        for k, t in enumerate(out):
            if d > 0:
                if t >= tp:  # rising, same branch
                    x = xa + (t - ya) / sa
                    if x <= xb:
                        out[k] = xl = xa if x < xa else x
                        tp = t
                        continue
            elif d < 0 and t <= tp:  # falling, same branch
                x = xa + (t - ya) / sa
                if x >= xb:
                    out[k] = xl = xa if x > xa else x
                    tp = t
                    continue
            self._t_prev, self._x = tp, xl
            out[k] = step(t)  # a new segment or branch (or a non-finite target)
            d, tp, xl = self._dir, self._t_prev, self._x
            xa, ya, sa, xb = self._seg
        self._t_prev, self._x = tp, xl
        return np.array(out, dtype=float)

    def to_params(self) -> dict[str, Any]:
        return {"type": self.type_name, "model": self.model.to_params()}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> ShapedPrandtlIshlinskiiInverse:
        _check_type(params, cls.type_name)
        if "model" not in params:
            raise ValueError("shaped_pi_inverse params: missing 'model'")
        return cls(ShapedPrandtlIshlinskii.from_params(params["model"]))
