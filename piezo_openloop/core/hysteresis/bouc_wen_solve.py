"""The per-sample solve of the Bouc-Wen inverse (:mod:`.bouc_wen`), one block at a time.

The discrete model (:func:`advance`): the input step x - x_prev (V) is split into
``n = ceil(|dx| / h)`` equal substeps (h = ``max_step_v``), each an explicit Euler step
of ``dw = dx (1 - b sgn(dx) w - g |w|)``.  The inverse finds, per sample, the x whose
step from the state (x_prev, w) gives the target output y (m):

1. *Closed form* (one substep, |dx| <= h): w is linear in dx for a direction s = sgn(dx),
   w + k_s dx with k_s = 1 - b s w - g |w|, so y is quadratic in dx,
   ``y0 + a1 dx + a2 dx^2``, and its roots are closed form (the smallest |dx| of the
   right sign and within h wins; both directions are tried).
2. *Bracket and root* (larger jumps, or no root within h): a bracket grown from x_prev in
   steps doubling from h, then :func:`bracketed_root` to full precision.

:func:`invert_block` runs a block with local floats and one direction per sample:
the one the target lies in (sgn(target - y0)).  The other direction is skipped only
where it provably has no root within h: in a box of states (x, w) checked per sample,
where every a1 > 0 and a1 >= 4 h |a2| in both directions (then the opposite direction's
quadratic keeps the sign of y0 - target over [0, h]).  The box's bounds come from the
model's coefficients once, at construction (:func:`fast_box`).  Anything else (a state
outside the box, no root within h) takes the general path above, the same arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

LINEAR = 1e-9  # |a2| h <= LINEAR |a1|: the step is solved as linear in dx


def advance(x_prev: float, w_prev: float, x: float, b: float, g: float, max_step: float) -> float:
    """The state w after the input moves from ``x_prev`` to ``x`` (V), substepped."""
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


def output(c: Sequence[float], x: float, w: float) -> float:
    """y = c0 + c1 x + c2 w + c3 x^2 + c4 x w + c5 w^2 (m)."""
    c0, c1, c2, c3, c4, c5 = c
    return c0 + c1 * x + c2 * w + c3 * x * x + c4 * x * w + c5 * w * w


def closed_form(
    c: Sequence[float], b: float, g: float, h: float, xp: float, w: float, target: float
) -> float | None:
    """The x (V) one substep from (xp, w) whose output is ``target`` (m), or None."""
    y0 = output(c, xp, w)
    best = None
    for s in (1.0, -1.0):
        k = 1.0 - b * s * w - g * abs(w)
        a2 = c[3] + c[4] * k + c[5] * k * k
        a1 = c[1] + c[2] * k + 2 * c[3] * xp + c[4] * (xp * k + w) + 2 * c[5] * w * k
        a0 = y0 - target
        roots: list[float] = []
        if abs(a2) * h <= LINEAR * max(abs(a1), 1e-300):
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


def bracketed_root(f: Callable[[float], float], lo: float, hi: float) -> float:
    """A root of the increasing ``f`` in [lo, hi] (f(lo) <= 0 <= f(hi)), to full precision.

    Regula falsi with the Illinois halving, and a bisection wherever the bracket has not
    halved in two steps; it stops when the bracket is a few ulps or 1e-15 wide (or f = 0)
    and returns the end with the smaller |f|: where f jumps across zero (the substep
    count changes at multiples of h), the side of the jump nearer the target.
    """
    f_lo, f_hi = f(lo), f(hi)
    if f_lo == 0.0:
        return lo
    if f_hi == 0.0:
        return hi
    v_lo, v_hi = f_lo, f_hi  # the secant's weights (halved by Illinois)
    side, width = 0, hi - lo
    for it in range(400):
        if hi - lo <= 4e-16 * max(abs(lo), abs(hi)) + 1e-15:
            break
        if it % 2 == 0 and it > 0 and hi - lo > 0.5 * width:
            x = lo + 0.5 * (hi - lo)
        else:
            x = lo - v_lo * (hi - lo) / (v_hi - v_lo)
        if it % 2 == 0:
            width = hi - lo
        if not lo < x < hi:
            x = lo + 0.5 * (hi - lo)
            if not lo < x < hi:
                break
        fx = f(x)
        if fx == 0.0:
            return x
        if fx < 0.0:
            lo, f_lo, v_lo = x, fx, fx
            if side == -1:
                v_hi *= 0.5
            side = -1
        else:
            hi, f_hi, v_hi = x, fx, fx
            if side == 1:
                v_lo *= 0.5
            side = 1
    return lo if abs(f_lo) <= abs(f_hi) else hi


def jump(
    c: Sequence[float],
    b: float,
    g: float,
    h: float,
    x_range: tuple[float, float],
    xp: float,
    w: float,
    target: float,
) -> float:
    """The x in ``x_range`` whose (substepped) step from (xp, w) gives ``target`` (y
    increases with x): a bracket grown from xp in steps doubling from h (each trial
    substeps only from xp), then :func:`bracketed_root`; the range's end where the
    target lies beyond it."""

    def f(x: float) -> float:
        return output(c, x, advance(xp, w, x, b, g, h)) - target

    lo_lim, hi_lim = x_range
    x0 = min(max(xp, lo_lim), hi_lim)
    f0 = f(x0)
    if f0 == 0.0:
        return x0
    step = h
    if f0 < 0.0:  # the target lies above: grow the bracket upwards
        lo = x0
        while True:
            hi = min(x0 + step, hi_lim)
            if f(hi) >= 0.0:
                break
            if hi >= hi_lim:
                return hi_lim
            lo, step = hi, 2.0 * step
    else:
        hi = x0
        while True:
            lo = max(x0 - step, lo_lim)
            if f(lo) <= 0.0:
                break
            if lo <= lo_lim:
                return lo_lim
            hi, step = lo, 2.0 * step
    return bracketed_root(f, lo, hi)


def fast_box(
    c: Sequence[float], b: float, g: float, h: float, x_range: tuple[float, float], x0: float
) -> tuple[float, float, float] | None:
    """(x_lo, x_hi, w_max): a box of states where one direction per sample is exact.

    In it, for both directions, a1 = P(x, w) + k Q(x, w) > 0 and a1 >= 4 h |a2(k)| with
    k in [1 - (b + g) w_max, 1 + (b - g) w_max]: a1 is linear in each of x, w and k, so
    its least value over the box is at a corner; a2 is a quadratic in k.  None where the
    model has no such box (then every sample tries both directions).
    """
    if b + g <= 0.0:
        return None
    w_max = 1.0 / (b + g)  # the loading curve's bound: |w| stays below it from rest
    x_lo, x_hi = min(x_range[0], x0) - 2.0 * h, max(x_range[1], x0) + 2.0 * h
    k_lo, k_hi = 1.0 - (b + g) * w_max, 1.0 + max(b - g, 0.0) * w_max
    _, c1, c2, c3, c4, c5 = c
    a1_min, scale = math.inf, 0.0
    for x in (x_lo, x_hi):
        for w in (-w_max, w_max):
            for k in (k_lo, k_hi):
                terms = (c1, c2 * k, 2 * c3 * x, c4 * x * k, c4 * w, 2 * c5 * w * k)
                a1_min = min(a1_min, sum(terms))
                scale = max(scale, sum(abs(t) for t in terms))
    ks = [k_lo, k_hi]
    if c5 != 0.0 and k_lo < -c4 / (2 * c5) < k_hi:
        ks.append(-c4 / (2 * c5))
    a2_max = max(abs(c3 + c4 * k + c5 * k * k) for k in ks)
    a1_safe = a1_min - 1e-12 * scale  # the rounding of a1 at any state of the box
    if a1_safe > 1e-290 and a1_safe >= 4.0 * h * a2_max:
        return x_lo, x_hi, w_max
    return None


def invert_block(
    targets: list[float],
    xp: float,
    w: float,
    c: Sequence[float],
    b: float,
    g: float,
    h: float,
    x_range: tuple[float, float],
    box: tuple[float, float, float] | None,
) -> tuple[list[float], float, float]:
    """The inputs x (V) for ``targets`` (m) from the state (xp, w); returns
    ``(xs, x_last, w_last)``.  Per sample the same values as :func:`closed_form`, or
    where it has none :func:`jump`, followed by :func:`advance` (module docstring)."""
    c0, c1, c2, c3, c4, c5 = c
    c3x2, c5x2 = 2 * c3, 2 * c5
    nb = -b  # b * s for s = -1
    x_lo, x_hi, w_max = box if box is not None else (math.inf, -math.inf, 0.0)
    w_min = -w_max
    out: list[float] = []
    append = out.append
    for target in targets:
        if x_lo <= xp <= x_hi and w_min <= w <= w_max:
            gw = g * (w if w >= 0.0 else -w)
            a0 = (c0 + c1 * xp + c2 * w + c3 * xp * xp + c4 * xp * w + c5 * w * w) - target
            x = None
            if a0 < 0.0:  # up: dx > 0
                k = 1.0 - b * w - gw
                a2 = c3 + c4 * k + c5 * k * k
                a1 = c1 + c2 * k + c3x2 * xp + c4 * (xp * k + w) + c5x2 * w * k
                if (a2 if a2 >= 0.0 else -a2) * h <= LINEAR * a1:
                    dx = -a0 / a1
                    if dx <= h:
                        x = xp + dx
                else:
                    disc = a1 * a1 - 4 * a2 * a0  # > a1^2 where a2 > 0
                    if disc >= 0.0:
                        q = -0.5 * (a1 + math.sqrt(disc))
                        dx = a0 / q
                        if a2 < 0.0:  # q / a2 > 0: a second root of the right sign
                            r = q / a2
                            if r <= h and not (dx <= h and dx < r):
                                dx = r
                        if dx <= h:
                            x = xp + dx
            elif a0 > 0.0:  # down: dx < 0
                k = 1.0 - nb * w - gw
                a2 = c3 + c4 * k + c5 * k * k
                a1 = c1 + c2 * k + c3x2 * xp + c4 * (xp * k + w) + c5x2 * w * k
                if (a2 if a2 >= 0.0 else -a2) * h <= LINEAR * a1:
                    dx = -a0 / a1
                    if dx >= -h:
                        x = xp + dx
                else:
                    disc = a1 * a1 - 4 * a2 * a0
                    if disc >= 0.0:
                        q = -0.5 * (a1 + math.sqrt(disc))
                        dx = a0 / q
                        if a2 > 0.0:  # q / a2 < 0
                            r = q / a2
                            if r >= -h and not (dx >= -h and dx > r):
                                dx = r
                        if dx >= -h:
                            x = xp + dx
            else:
                k = 0.0
                x = xp
            if x is not None:
                d = x - xp
                if d == 0.0:
                    pass
                elif -h <= d <= h:
                    w += d * k
                else:
                    w = advance(xp, w, x, b, g, h)
                xp = x
                append(x)
                continue
        # the general path: both directions, then a bracket
        x = closed_form(c, b, g, h, xp, w, target)
        if x is None:
            x = jump(c, b, g, h, x_range, xp, w, target)
        w = advance(xp, w, x, b, g, h)
        xp = x
        append(x)
    return out, xp, w
