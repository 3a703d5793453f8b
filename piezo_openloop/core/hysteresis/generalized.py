"""Generalized Prandtl-Ishlinskii model: play operators with a rising and a falling envelope.

docs/models.md s.2 "Generalized PI" (Al Janaideh, Rakheja & Su 2009, the generalized play;
each operator through a shape function as in :mod:`.shaped`)::

    y(k) = offset + G_0(x(k)) + sum_{i>=1} G_i(z_i(k))
    z_i(k) = max( g_u(x(k)) - r_i , min( g_d(x(k)) + r_i , z_i(k-1) ) )

The plain play follows x - r on a rising and x + r on a falling input; the generalized
play follows the rising envelope g_u(x) - r and the falling envelope g_d(x) + r, so the
two branches of every loop curve differently (a plain PI draws point-symmetric loops;
the shaped PI bends each operator's output, not the branch it is on).  The envelopes
are quadratic on the envelope range [lo, hi] (V) and the identity outside it::

    g_c(x) = x + c (x - lo)(hi - x) / (hi - lo),   lo <= x <= hi;   g_c(x) = x otherwise

with c = ``curvature[0]`` (c_u, rising) or ``curvature[1]`` (c_d, falling), |c| < 1 so
that g is strictly increasing.  The operators are well defined (g_u - r_i <= g_d + r_i
everywhere) when max(0, c_u - c_d) (hi - lo) / 4 <= 2 r_1, checked.  G_i piecewise
linear (knots k_i0 < .. < k_iK-1 in V, G_i(k_i0) = 0, segment slopes in m/V, the end
segments extended), G_0 strictly increasing, the others nondecreasing (with two knots
each, G_i(z) = w_i (z - k_i0): the generalized PI with weights); then the output of one
step, as a function of that step's input from any state, is continuous and strictly
increasing (every clamp bound rises with x), which is what the inverse uses.

Inverse (:class:`GeneralizedPrandtlIshlinskiiInverse`, numerical): per target t it
solves f(x) = t for the x of the next step, f the strictly increasing one-step output
above, by Newton's method safeguarded by bisection on a bracket (f is piecewise
quadratic in x), to |f(x) - t| <= ``INVERSE_TOL`` times the output scale, then steps the
forward model with that x.  Units: x V, y m.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.play import _as_1d, _clamp_prefix_scan
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import (
    _check_thresholds,
    _check_type,
    _initial_state,
)

ArrayLike = Sequence[float] | np.ndarray

INVERSE_TOL = 1e-12  # relative to the output scale (sum of the weights times the range)
MAX_ITER = 200
NEWTON_STEPS = 8
_BIG = 1e300  # V: the open ends of the bracket before both sides are found
_CHUNK = 8192


class GeneralizedPrandtlIshlinskii(StreamingBlock):
    """Generalized PI, input x (V) -> output y (m); one instance per channel.

    Parameters
    ----------
    thresholds : r_0 = 0 < r_1 < ... < r_n (V); operator 0 is x itself.
    knots : (n + 1, K) or flat, K >= 2 strictly increasing knots per operator (V).
    slopes : (n + 1, K - 1) or flat, segment slopes (m/V): operator 0's > 0, the
        others' >= 0.
    envelope_v : (lo, hi), the range (V) on which the envelopes are curved, lo < hi.
    curvature : (c_u, c_d), rising and falling envelope curvatures, each in (-1, 1).
    offset : added to the output (m).
    initial_state : z_i(-1), one per threshold (V; entry 0: the previous input, no
        effect); default 0.

    ``step`` uses Python floats; ``process`` a clamp scan; they agree bit for bit.
    """

    type_name = "generalized_pi"

    def __init__(
        self,
        thresholds: ArrayLike,
        knots: ArrayLike,
        slopes: ArrayLike,
        envelope_v: ArrayLike,
        curvature: ArrayLike,
        offset: float = 0.0,
        initial_state: ArrayLike | None = None,
    ) -> None:
        r = _as_1d(thresholds, "thresholds").copy()
        _check_thresholds(r)
        k, s = _shape_arrays(knots, slopes, r.size)
        if np.any(s[0] <= 0) or np.any(s < 0):
            raise ValueError("slopes: operator 0's must be > 0, the others' >= 0 (monotone)")
        env = _as_1d(envelope_v, "envelope_v")
        cur = _as_1d(curvature, "curvature")
        if env.size != 2 or not (np.all(np.isfinite(env)) and env[0] < env[1]):
            raise ValueError(f"envelope_v: need (lo, hi) with lo < hi (V), got {env.tolist()}")
        if cur.size != 2 or not np.all(np.abs(cur) < 1.0):
            raise ValueError(f"curvature: need (c_u, c_d) each in (-1, 1), got {cur.tolist()}")
        span = float(env[1] - env[0])
        if r.size > 1 and max(0.0, float(cur[0] - cur[1])) * span / 4 > 2 * float(r[1]):
            raise ValueError(
                "curvature: c_u - c_d too large for the smallest threshold (the rising "
                "envelope must stay below the falling one plus 2 r_1)"
            )
        if not math.isfinite(offset):
            raise ValueError(f"offset must be finite, got {offset!r}")
        self.thresholds = r
        self.knots = k
        self.slopes = s
        self.knot_values = np.hstack(
            [np.zeros((r.size, 1)), np.cumsum(s * np.diff(k, axis=1), axis=1)]
        )
        self.envelope_v = (float(env[0]), float(env[1]))
        self.curvature = (float(cur[0]), float(cur[1]))
        self.offset = float(offset)
        self.initial_state = _initial_state(initial_state, r)
        self._lo, self._hi = self.envelope_v
        self._ku, self._kd = (c / span for c in self.curvature)
        self._r = [float(v) for v in r[1:]]
        self._k = [[float(v) for v in row] for row in k]
        self._s = [[float(v) for v in row] for row in s]
        self._g = [[float(v) for v in row] for row in self.knot_values]
        self._last = k.shape[1] - 2
        self._n = len(self._r)
        self.reset()

    # ------------------------------------------------------------------ shapes, envelopes
    def _seg(self, i: int, z: float) -> int:
        j = bisect_right(self._k[i], z) - 1
        return 0 if j < 0 else (self._last if j > self._last else j)

    def _shape(self, i: int, z: float) -> float:
        j = self._seg(i, z)
        return self._g[i][j] + self._s[i][j] * (z - self._k[i][j])

    def shape(self, i: int, z: ArrayLike) -> np.ndarray:
        """G_i(z), vectorised, the same arithmetic as ``step`` (m)."""
        zs = np.asarray(z, dtype=float)
        j = np.clip(np.searchsorted(self.knots[i], zs, side="right") - 1, 0, self._last)
        return self.knot_values[i][j] + self.slopes[i][j] * (zs - self.knots[i][j])

    def _env(self, x: float, k: float) -> float:
        if self._lo <= x <= self._hi:
            return x + k * ((x - self._lo) * (self._hi - x))
        return x

    def envelopes(self, x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(g_u(x), g_d(x)), vectorised, the same arithmetic as ``step`` (V)."""
        xs = np.asarray(x, dtype=float)
        inside = (xs >= self._lo) & (xs <= self._hi)
        q = (xs - self._lo) * (self._hi - xs)
        return (
            np.where(inside, xs + self._ku * q, xs),
            np.where(inside, xs + self._kd * q, xs),
        )

    # ------------------------------------------------------------------ streaming
    def reset(self) -> None:
        """Return to ``initial_state``."""
        self._z = [float(v) for v in self.initial_state[1:]]
        self._x_last = float(self.initial_state[0])

    @property
    def state(self) -> np.ndarray:
        """Current operator states z_i (entry 0: the last input), V."""
        return np.array([self._x_last, *self._z])

    def trial(self, x: float) -> tuple[float, float]:
        """(output, slope dy/dx) of one step with input x from the current state, the
        state left unchanged (what the inverse solves)."""
        gu, gd = self._env(x, self._ku), self._env(x, self._kd)
        inside = self._lo <= x <= self._hi
        du = 1.0 + self._ku * (self._lo + self._hi - 2 * x) if inside else 1.0
        dd = 1.0 + self._kd * (self._lo + self._hi - 2 * x) if inside else 1.0
        j = self._seg(0, x)
        y = self.offset + (self._g[0][j] + self._s[0][j] * (x - self._k[0][j]))
        slope = self._s[0][j]
        for i in range(self._n):
            zi, ri, dz = self._z[i], self._r[i], 0.0
            lo = gu - ri
            if zi < lo:
                zi, dz = lo, du
            else:
                hi = gd + ri
                if zi > hi:
                    zi, dz = hi, dd
            j = self._seg(i + 1, zi)
            y += self._g[i + 1][j] + self._s[i + 1][j] * (zi - self._k[i + 1][j])
            slope += self._s[i + 1][j] * dz
        return y, slope

    def step(self, u: float) -> float:
        """One sample: input x (V) -> output y (m)."""
        x = float(u)
        self._x_last = x
        gu, gd = self._env(x, self._ku), self._env(x, self._kd)
        z = self._z
        y = self.offset + self._shape(0, x)
        for i in range(self._n):
            zi = z[i]
            lo = gu - self._r[i]
            if zi < lo:
                z[i] = zi = lo
            else:
                hi = gd + self._r[i]
                if zi > hi:
                    z[i] = zi = hi
            y += self._shape(i + 1, zi)
        return y

    def operator_outputs(self, u: ArrayLike) -> np.ndarray:
        """Generalized play outputs z_1 .. z_n, shape (n, len(u)), from the current
        state, the state advanced (V); the regressors of identification."""
        x = _as_1d(u, "u")
        out = np.empty((self._n, x.size))
        if x.size:
            self._x_last = float(x[-1])
        if x.size == 0 or self._n == 0:
            return out
        gu, gd = self.envelopes(x)
        rc = np.asarray(self._r)[:, None]
        z = np.asarray(self._z)
        for s in range(0, x.size, _CHUNK):
            lo = gu[None, s : s + _CHUNK] - rc
            hi = gd[None, s : s + _CHUNK] + rc
            a, b = _clamp_prefix_scan(lo, hi)
            block = np.minimum(np.maximum(z[:, None], a), b)
            out[:, s : s + block.shape[1]] = block
            z = block[:, -1].copy()
        self._z = [float(v) for v in z]
        return out

    def process(self, u: ArrayLike) -> np.ndarray:
        """Batch of samples from the current state; equals repeated ``step`` exactly."""
        x = _as_1d(u, "u")
        if x.size == 0:
            return np.empty(0)
        z = self.operator_outputs(x)
        y = self.offset + self.shape(0, x)
        for i in range(self._n):
            y = y + self.shape(i + 1, z[i])
        return y

    def inverse(self, current_state: bool = False) -> GeneralizedPrandtlIshlinskiiInverse:
        """The numerical inverse y -> x (module docstring), starting from this model's
        initial state (``current_state=True``: its current state)."""
        return GeneralizedPrandtlIshlinskiiInverse(self, current_state)

    # ------------------------------------------------------------------ parameters
    def to_params(self) -> dict[str, Any]:
        """ROS 2-parameter-safe dict."""
        return {
            "type": self.type_name,
            "thresholds": [float(v) for v in self.thresholds],
            "knots": [float(v) for v in self.knots.ravel()],
            "slopes": [float(v) for v in self.slopes.ravel()],
            "envelope_v": list(self.envelope_v),
            "curvature": list(self.curvature),
            "offset": self.offset,
            "initial_state": [float(v) for v in self.initial_state],
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> GeneralizedPrandtlIshlinskii:
        _check_type(params, cls.type_name)
        for key in ("thresholds", "knots", "slopes", "envelope_v", "curvature"):
            if key not in params:
                raise ValueError(f"generalized_pi params: missing '{key}'")
        state = params.get("initial_state")
        return cls(
            params["thresholds"],
            params["knots"],
            params["slopes"],
            params["envelope_v"],
            params["curvature"],
            float(params.get("offset", 0.0)),
            None if state is None or len(state) == 0 else state,
        )

    def __repr__(self) -> str:
        c_u, c_d = self.curvature
        return (
            f"GeneralizedPrandtlIshlinskii(n_operators={self.thresholds.size}, "
            f"knots={self.knots.shape[1]}, c=({c_u:.3g}, {c_d:.3g}))"
        )


def _shape_arrays(knots: ArrayLike, slopes: ArrayLike, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Knots (n, K) and slopes (n, K - 1) from flat or 2-D input, checked."""
    k = np.asarray(knots, dtype=float)
    s = np.asarray(slopes, dtype=float)
    if k.ndim == 1:
        if k.size % n or k.size // n < 2:
            raise ValueError(f"knots: need K >= 2 per operator ({n} operators), got {k.size}")
        k = k.reshape(n, -1)
    if s.ndim == 1:
        if s.size != n * (k.shape[1] - 1):
            raise ValueError(f"slopes: need {k.shape[1] - 1} per operator, got {s.size} values")
        s = s.reshape(n, -1)
    if k.shape[0] != n or s.shape != (n, k.shape[1] - 1) or k.shape[1] < 2:
        raise ValueError(f"knots must be ({n}, K >= 2), slopes ({n}, K - 1)")
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(s))):
        raise ValueError("knots and slopes must be finite")
    if np.any(np.diff(k, axis=1) <= 0):
        raise ValueError("knots must be strictly increasing for every operator")
    return k.copy(), s.copy()


class GeneralizedPrandtlIshlinskiiInverse(StreamingBlock):
    """Numerical inverse of :class:`GeneralizedPrandtlIshlinskii`: desired y (m) -> x (V).

    Holds a copy of the forward model; per target it solves the one-step output for x
    (module docstring) and steps the copy with it, so the forward model's output at the
    returned x is the target to ``INVERSE_TOL`` of the output scale.  A non-finite target
    is passed through and leaves the state alone (the driver downstream refuses it).
    ``process`` is ``step`` over the samples.
    """

    type_name = "generalized_pi_inverse"

    def __init__(self, model: GeneralizedPrandtlIshlinskii, current_state: bool = False) -> None:
        if not isinstance(model, GeneralizedPrandtlIshlinskii):
            raise ValueError(
                f"model must be a GeneralizedPrandtlIshlinskii, got {type(model).__name__}"
            )
        params = model.to_params()
        if current_state:
            params["initial_state"] = [float(v) for v in model.state]
        self.model = GeneralizedPrandtlIshlinskii.from_params(params)
        lo, hi = self.model.envelope_v
        scale = float(np.sum(self.model.knot_values[:, -1])) or 1e-12
        scale *= max(1.0, max(hi - lo, abs(lo), abs(hi)) / (hi - lo))
        self._tol = INVERSE_TOL * scale
        self._span = hi - lo
        self.reset()

    def reset(self) -> None:
        self.model.reset()

    @property
    def state(self) -> np.ndarray:
        """The forward copy's operator states (V; entry 0: the last output x)."""
        return self.model.state

    def _solve(self, t: float) -> float:
        """x with f(x) = t: Newton from the last x, each evaluation narrowing a bracket;
        a bisection where Newton leaves the bracket or after ``NEWTON_STEPS`` steps."""
        m = self.model
        x = m._x_last
        a, b = -_BIG, _BIG
        for k in range(MAX_ITER):
            y, s = m.trial(x)
            if abs(y - t) <= self._tol:
                return x
            if y < t:
                a = x
            else:
                b = x
            nxt = x - (y - t) / s
            if k >= NEWTON_STEPS or not a < nxt < b:
                if a == -_BIG or b == _BIG:  # no bracket yet: step twice as far
                    nxt = x - 2 * (y - t) / s
                else:
                    nxt = 0.5 * (a + b)
            if b - a <= 1e-15 * max(1.0, abs(a), abs(b)):
                return x
            x = nxt
        return x  # pragma: no cover - the bracket halves at every pass after NEWTON_STEPS

    def step(self, u: float) -> float:
        """One sample: desired displacement (m) -> voltage (V)."""
        t = float(u)
        if not math.isfinite(t):
            return t
        x = self._solve(t)
        self.model.step(x)
        return x

    def process(self, u: ArrayLike) -> np.ndarray:
        ys = _as_1d(u, "u")
        step = self.step
        return np.array([step(v) for v in ys.tolist()], dtype=float)

    def inverse(self, current_state: bool = False) -> GeneralizedPrandtlIshlinskii:
        params = self.model.to_params()
        if current_state:
            params["initial_state"] = [float(v) for v in self.model.state]
        return GeneralizedPrandtlIshlinskii.from_params(params)

    def to_params(self) -> dict[str, Any]:
        return {"type": self.type_name, "model": self.model.to_params()}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> GeneralizedPrandtlIshlinskiiInverse:
        _check_type(params, cls.type_name)
        if "model" not in params:
            raise ValueError("generalized_pi_inverse params: missing 'model'")
        return cls(GeneralizedPrandtlIshlinskii.from_params(params["model"]))
