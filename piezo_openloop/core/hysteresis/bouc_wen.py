"""Bouc-Wen (Duhem-class) hysteresis model with a quadratic output map, and its inverse.

::

    dw = dx (1 - b sgn(dx) w - g |w|)                         (Bouc-Wen, n = 1, A = 1)
    y  = c0 + c1 x + c2 w + c3 x^2 + c4 x w + c5 w^2

x the drive (V), w the hysteretic state (V: the Bouc-Wen state divided by its A), y the
displacement (m).  b > 0 and -b <= g <= b (1/V) keep w bounded (|w| <= 1 / (b + g) on
the loading curve).  The quadratic output map gives the rising and falling branches
shapes of their own (the asymmetric Bouc-Wen forms of the piezo literature, e.g. Zhu and
Wang 2012); with c3 = c4 = c5 = 0 it is the classic y = k x - h w form used for piezo
actuators by Rakotondrabe (2011).

Why a Duhem model beside the Prandtl-Ishlinskii family: every PI / Preisach model has
return-point memory and congruent minor loops, so its ascending branch from a minimum
does not depend on the maximum before it, and a periodic input repeats its first cycle.
A Bouc-Wen actuator does neither: from rest its loop drifts over the first cycles to a
periodic loop, and the valley state after a reversal depends on the peak before it.
No PI can represent that, whatever the data (docs/models.md s.2).

Discretisation: per sample the input increment is split into ``ceil(|dx| / max_step_v)``
equal substeps, each an explicit Euler step of the equation above (rate independent: the
output depends on the sequence of x values only).  The inverse
(:class:`BoucWenHysteresisInverse`) solves the same discrete step for x: within one
substep w is linear in dx for a given direction, so y is quadratic in dx and the root is
closed form; larger jumps take a root finder on a bracket grown from the current x
(:mod:`.bouc_wen_solve`, which runs a whole block in one loop of local floats).
Identification:
:func:`piezo_openloop.identify.bouc_wen_fit.fit_bouc_wen_records` (b, g by a search, the
c_i by least squares).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.bouc_wen_solve import advance, fast_box, invert_block

ArrayLike = Sequence[float] | np.ndarray
N_COEFFS = 6


def states(x: np.ndarray, b: float, g: float, max_step: float, x0: float, w0: float = 0.0):
    """w per sample of ``x`` from the state (x0, w0) before the first sample."""
    out = np.empty(x.size)
    xp, w = float(x0), float(w0)
    for k, xk in enumerate(x.tolist()):
        dx = xk - xp
        if dx != 0.0:
            if abs(dx) <= max_step:
                w += dx * (1.0 - b * (1.0 if dx > 0 else -1.0) * w - g * abs(w))
            else:
                w = advance(xp, w, xk, b, g, max_step)
            xp = xk
        out[k] = w
    return out


def basis(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Output regressors (6, N): 1, x, w, x^2, x w, w^2."""
    return np.vstack([np.ones_like(x), x, w, x * x, x * w, w * w])


class BoucWenHysteresis(StreamingBlock):
    """Forward model x (V) -> y (m), one instance per channel.

    Parameters
    ----------
    b, g : Bouc-Wen shape parameters (1/V), b > 0, |g| <= b.
    coefficients : c0..c5 of the output map (m, m/V, m/V, m/V^2, m/V^2, m/V^2).
    x0 : input (V) of the rest state before the first sample (w = 0 there).
    max_step_v : largest input substep of the discretisation (V).
    x_range : (lo, hi) input range (V) the inverse searches beyond the identification
        range (the driver clamps anyway).
    """

    type_name = "bouc_wen"

    def __init__(
        self,
        b: float,
        g: float,
        coefficients: ArrayLike,
        x0: float = 0.0,
        max_step_v: float = 0.5,
        x_range: Sequence[float] = (-1e3, 1e3),
    ) -> None:
        b, g = float(b), float(g)
        if not (math.isfinite(b) and b > 0):
            raise ValueError(f"b: must be finite and > 0 (1/V), got {b!r}")
        if not (math.isfinite(g) and abs(g) <= b * (1 + 1e-12)):
            raise ValueError(f"g: must satisfy |g| <= b (1/V), got {g!r}")
        c = np.asarray(coefficients, dtype=float).ravel()
        if c.size != N_COEFFS or not np.all(np.isfinite(c)):
            raise ValueError(f"coefficients: expected {N_COEFFS} finite values, got {c.size}")
        if not (math.isfinite(float(max_step_v)) and max_step_v > 0):
            raise ValueError(f"max_step_v: must be > 0 (V), got {max_step_v!r}")
        lo, hi = (float(v) for v in x_range)
        if not lo < hi:
            raise ValueError(f"x_range: lo < hi required, got {x_range!r}")
        self.b, self.g = b, g
        self.c = c.copy()
        self.c.flags.writeable = False  # _coef is derived from it
        self._coef = tuple(float(v) for v in c)  # per-sample arithmetic on Python floats
        self.x0 = float(x0)
        self.max_step_v = float(max_step_v)
        self.x_range = (lo, hi)
        self.reset()

    def reset(self) -> None:
        """Return to rest at x0 (w = 0)."""
        self._x, self._w = self.x0, 0.0

    @property
    def state(self) -> tuple[float, float]:
        """(x, w) after the last sample (V, V)."""
        return self._x, self._w

    def output_at(self, x: float, w: float) -> float:
        c0, c1, c2, c3, c4, c5 = self._coef
        return float(c0 + c1 * x + c2 * w + c3 * x * x + c4 * x * w + c5 * w * w)

    def step(self, u: float) -> float:
        x = float(u)
        self._w = advance(self._x, self._w, x, self.b, self.g, self.max_step_v)
        self._x = x
        return self.output_at(x, self._w)

    def process(self, u: ArrayLike) -> np.ndarray:
        x = np.asarray(u, dtype=float)
        if x.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {x.shape}")
        if x.size == 0:
            return np.empty(0)
        w = states(x, self.b, self.g, self.max_step_v, self._x, self._w)
        self._x, self._w = float(x[-1]), float(w[-1])
        return self.c @ basis(x, w)

    def inverse(self) -> BoucWenHysteresisInverse:
        return BoucWenHysteresisInverse(self)

    def scaled(self, factor: float) -> BoucWenHysteresis:
        """The model whose output is ``factor`` times this one's."""
        return BoucWenHysteresis(
            self.b, self.g, float(factor) * self.c, self.x0, self.max_step_v, self.x_range
        )

    def to_params(self) -> dict[str, Any]:
        return {
            "type": self.type_name,
            "b_per_v": self.b,
            "g_per_v": self.g,
            "coefficients": [float(v) for v in self.c],
            "x0_v": self.x0,
            "max_step_v": self.max_step_v,
            "x_range_v": [float(v) for v in self.x_range],
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> BoucWenHysteresis:
        if params.get("type") != cls.type_name:
            raise ValueError(f"type: expected {cls.type_name!r}, got {params.get('type')!r}")
        return cls(
            params["b_per_v"],
            params["g_per_v"],
            params["coefficients"],
            params.get("x0_v", 0.0),
            params.get("max_step_v", 0.5),
            params.get("x_range_v", (-1e3, 1e3)),
        )


class BoucWenHysteresisInverse(StreamingBlock):
    """Inverse of :class:`BoucWenHysteresis`: desired y (m) -> x (V).

    Each sample finds the x whose discrete model step from the current state gives y
    (module docstring; :func:`.bouc_wen_solve.invert_block`); without one inside
    ``x_range`` (a target the model cannot reach) the end of the range it lies beyond.
    The model state then advances with that x, so the forward model driven by the output
    reproduces the targets exactly.
    """

    type_name = "bouc_wen_inverse"

    def __init__(self, model: BoucWenHysteresis) -> None:
        self.model = model
        self.initial_state = model.state
        m, x_start = model, self.initial_state[0]
        self._box = fast_box(m._coef, m.b, m.g, m.max_step_v, m.x_range, x_start)
        self.reset()

    def reset(self) -> None:
        self._x, self._w = self.initial_state

    def _run(self, targets: list[float]) -> list[float]:
        m = self.model
        xs, self._x, self._w = invert_block(
            targets, self._x, self._w, m._coef, m.b, m.g, m.max_step_v, m.x_range, self._box
        )
        return xs

    def step(self, u: float) -> float:
        return self._run([float(u)])[0]

    def process(self, u: ArrayLike) -> np.ndarray:
        y = np.asarray(u, dtype=float)
        if y.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {y.shape}")
        return np.array(self._run(y.tolist()), dtype=float)

    def to_params(self) -> dict[str, Any]:
        return {**self.model.to_params(), "type": self.type_name}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> BoucWenHysteresisInverse:
        return cls(BoucWenHysteresis.from_params({**params, "type": "bouc_wen"}))
