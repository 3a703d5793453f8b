"""The Bouc-Wen model and its inverse against a frozen copy of the per-sample algorithm.

``_Reference`` below is the implementation of ``core/hysteresis/bouc_wen.py`` as it was
before its inverse got a block loop of its own (commit 40aeabf): substepped explicit
Euler, a closed-form root per substep in both directions, and Brent's method
(scipy.optimize.brentq) on a bracket grown from the current input for larger jumps.
The module's ``reset()``, ``step()`` and ``process()`` must give the same values to
1e-12 relative (of the output's scale), whatever the path they take: bit for bit on the
closed-form path; after a jump the root finders agree to brentq's own tolerance (about
1e-14 V), a difference the following samples shrink.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from piezo_openloop.core.hysteresis.bouc_wen import BoucWenHysteresis
from piezo_openloop.core.hysteresis.bouc_wen_solve import fast_box

RTOL = 1e-12


def _advance(x_prev, w_prev, x, b, g, max_step):
    dx = x - x_prev
    if dx == 0.0:
        return w_prev
    n = 1 if abs(dx) <= max_step else math.ceil(abs(dx) / max_step)
    h = dx / n
    s = 1.0 if h > 0 else -1.0
    w = w_prev
    for _ in range(n):
        w += h * (1.0 - b * s * w - g * abs(w))
    return w


class _Reference:
    """The forward model and the inverse, one sample at a time (the frozen algorithm)."""

    def __init__(self, b, g, coefficients, x0=0.0, max_step_v=0.5, x_range=(-1e3, 1e3)):
        self.b, self.g, self.c = float(b), float(g), tuple(float(v) for v in coefficients)
        self.h, self.x_range = float(max_step_v), tuple(float(v) for v in x_range)
        self.x0 = float(x0)
        self.reset()

    def reset(self):
        self.x, self.w = self.x0, 0.0

    def out(self, x, w):
        c0, c1, c2, c3, c4, c5 = self.c
        return float(c0 + c1 * x + c2 * w + c3 * x * x + c4 * x * w + c5 * w * w)

    def forward(self, u):
        self.w = _advance(self.x, self.w, float(u), self.b, self.g, self.h)
        self.x = float(u)
        return self.out(self.x, self.w)

    def _y(self, x):
        return self.out(x, _advance(self.x, self.w, x, self.b, self.g, self.h))

    def _closed_form(self, target):
        c, xp, w, h = self.c, self.x, self.w, self.h
        y0 = self.out(xp, w)
        best = None
        for s in (1.0, -1.0):
            k = 1.0 - self.b * s * w - self.g * abs(w)
            a2 = c[3] + c[4] * k + c[5] * k * k
            a1 = c[1] + c[2] * k + 2 * c[3] * xp + c[4] * (xp * k + w) + 2 * c[5] * w * k
            a0 = y0 - target
            roots = []
            if abs(a2) * h <= 1e-9 * max(abs(a1), 1e-300):
                if a1 != 0.0:
                    roots = [-a0 / a1]
            else:
                disc = a1 * a1 - 4 * a2 * a0
                if disc >= 0:
                    q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1))
                    roots = [q / a2] + ([a0 / q] if q != 0.0 else [])
            for dx in roots:
                if dx * s >= 0 and abs(dx) <= h and (best is None or abs(dx) < abs(best)):
                    best = dx
        return None if best is None else xp + best

    def _bisect(self, target):
        lo_lim, hi_lim = self.x_range
        xp = min(max(self.x, lo_lim), hi_lim)
        f0 = self._y(xp) - target
        if f0 == 0.0:
            return xp
        step = self.h
        if f0 < 0.0:
            lo = xp
            while True:
                hi = min(xp + step, hi_lim)
                if self._y(hi) - target >= 0.0:
                    break
                if hi >= hi_lim:
                    return hi_lim
                lo, step = hi, 2.0 * step
        else:
            hi = xp
            while True:
                lo = max(xp - step, lo_lim)
                if self._y(lo) - target <= 0.0:
                    break
                if lo <= lo_lim:
                    return lo_lim
                hi, step = lo, 2.0 * step
        return float(brentq(lambda x: self._y(x) - target, lo, hi, xtol=1e-14, rtol=1e-15))

    def inverse(self, u):
        target = float(u)
        x = self._closed_form(target)
        if x is None:
            x = self._bisect(target)
        self.w = _advance(self.x, self.w, x, self.b, self.g, self.h)
        self.x = x
        return x


# The shipped default (config/models/bimorph.yaml), the benchmark's model, a classic
# linear output map (c3 = c4 = c5 = 0), a softening one (g < 0) and a Duhem one (g = 0).
MODELS = {
    "bimorph": (
        0.01237916069221376,
        0.012379160692212596,
        [
            1.0509758349557478e-08,
            1.4421058089533644e-06,
            -6.243773464556177e-07,
            2.2329097206154237e-10,
            -1.9158891764847982e-10,
            4.3871234346010814e-11,
        ],
        0.0,
        0.525,
        (-120.0, 195.0),
    ),
    "bench": (0.02, 0.005, [1e-7, 1.1e-6, -2e-7, 1e-9, 2e-9, -1e-9], 0.0, 0.5, (-10, 150)),
    "linear_map": (0.03, 0.01, [0.0, 1.2e-6, -4e-7, 0.0, 0.0, 0.0], 0.0, 0.4, (-50, 150)),
    "softening": (0.02, -0.015, [2e-8, 1.0e-6, -3e-7, 5e-10, -1e-9, 2e-10], 1.0, 0.3, (-40, 90)),
    "duhem": (0.01, 0.0, [0.0, 1.3e-6, -5e-7, 0.0, 1e-9, 0.0], 0.0, 0.6, (-80, 160)),
}


def _reference_input(n: int, seed: int) -> np.ndarray:
    """Triangles and noise (m), with jumps larger than a substep and targets out of reach."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    tri = 2.0 * np.abs((k / 900.0) % 1.0 - 0.5)
    y = 60e-6 * tri + 5e-6 * np.sin(k / 37.0) + 2e-7 * rng.standard_normal(n)
    y[n // 3 : n // 3 + 40] += 25e-6  # a jump up and back down
    y[n // 2] = 1.0  # out of reach: the end of the range
    y[n // 2 + 1] = -1.0
    return y


def _run_reference(ref: _Reference, y: np.ndarray, inverse: bool) -> np.ndarray:
    ref.reset()
    f = ref.inverse if inverse else ref.forward
    return np.array([f(v) for v in y.tolist()])


@pytest.mark.parametrize("name", sorted(MODELS))
def test_inverse_process_and_step_match_the_frozen_algorithm(name):
    b, g, c, x0, h, rng_ = MODELS[name]
    ref = _Reference(b, g, c, x0, h, rng_)
    inv = BoucWenHysteresis(b, g, c, x0, h, rng_).inverse()
    y = _reference_input(6000, seed=len(name))
    want = _run_reference(ref, y, inverse=True)
    scale = float(np.max(np.abs(want)))
    got = inv.process(y)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * scale)
    inv.reset()
    stepped = np.array([inv.step(v) for v in y[:1500]])
    np.testing.assert_allclose(stepped, want[:1500], rtol=RTOL, atol=RTOL * scale)
    # process() in uneven blocks continues from the state step() left
    parts = [inv.process(y[a:z]) for a, z in ((1500, 1501), (1501, 1777), (1777, 6000))]
    np.testing.assert_allclose(np.concatenate(parts), want[1500:], rtol=RTOL, atol=RTOL * scale)
    # the jumps and the out-of-reach targets were met: the range's ends were reached
    assert np.isclose(want.max(), rng_[1]) and np.isclose(want.min(), rng_[0])


@pytest.mark.parametrize("name", sorted(MODELS))
def test_forward_process_and_step_match_the_frozen_algorithm(name):
    b, g, c, x0, h, rng_ = MODELS[name]
    ref = _Reference(b, g, c, x0, h, rng_)
    model = BoucWenHysteresis(b, g, c, x0, h, rng_)
    x = 2e6 * _reference_input(4000, seed=7)[:4000]
    x = np.clip(x, *rng_)
    want = _run_reference(ref, x, inverse=False)
    scale = float(np.max(np.abs(want)))
    np.testing.assert_allclose(model.process(x), want, rtol=RTOL, atol=RTOL * scale)
    model.reset()
    stepped = np.array([model.step(v) for v in x[:500]])
    np.testing.assert_allclose(stepped, want[:500], rtol=RTOL, atol=RTOL * scale)
    np.testing.assert_allclose(model.process(x[500:]), want[500:], rtol=RTOL, atol=RTOL * scale)


def test_the_shipped_model_has_a_box_for_the_one_direction_loop():
    """The default model runs the one-direction loop (the speed of bench_bouc_wen.py);
    a softening model (g < 0, the state bound 1 / (b + g) large) takes the general path,
    which the tests above check against the same reference."""
    for name, expect in (("bimorph", True), ("bench", True), ("softening", False)):
        b, g, c, x0, h, rng_ = MODELS[name]
        box = fast_box(c, b, g, h, rng_, x0)
        assert (box is not None) is expect, name
        if box is not None:
            assert box[0] < rng_[0] and box[1] > rng_[1] and box[2] == pytest.approx(1 / (b + g))
