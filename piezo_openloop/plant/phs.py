"""The thesis's port-Hamiltonian hysteron actuator, simulated (eq. 2.5, dead zones eq. 2.6).

The model, its parameters (:class:`~piezo_openloop.core.phs.PhsParameters`, thesis
Table 2.1) and its matrices are :mod:`piezo_openloop.core.phs`.  The model is linear in
each of the ``3^n`` regions of the dead zones
(:func:`~piezo_openloop.core.phs.phs_region_matrices`), so each region is discretised
exactly with the matrix exponential (shape hold of the driver voltage, see
:mod:`.discretise`); this is stable for any step, including the stiff hysteron poles
(``g_1 / C_1 ~ 1e6 1/s``).  A step that ends in another region than it started in is
redone in ``2**refine_levels`` shorter steps, re-deciding the region at each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.phs import PhsParameters, phs_region_matrices
from piezo_openloop.plant.discretise import shape_fractions, shape_hold


class PortHamiltonianActuator(StreamingBlock):
    """The thesis's PHS hysteron actuator: voltage (V) in, displacement ``q`` (m) out.

    Args:
        params: :class:`PhsParameters` (or its mapping).
        dt: internal step (s).
        input_time_constant_s: driver time constant (s) for the shape hold; 0 = ZOH.
        refine_levels: a step that changes dead-zone region is redone in
            ``2**refine_levels`` sub-steps (0 = never).
    """

    def __init__(
        self,
        params: PhsParameters | Mapping[str, Any],
        dt: float,
        input_time_constant_s: float = 0.0,
        refine_levels: int = 4,
    ) -> None:
        self.params = PhsParameters.from_params(params)
        if refine_levels < 0 or refine_levels > 10:
            raise ValueError(f"phs.refine_levels must be in 0..10, got {refine_levels!r}")
        p = self.params
        self.n = len(p.capacitance_f)
        self._inv_c = [1.0 / c for c in p.capacitance_f]
        self._half = [d / 2.0 for d in p.deadzone_width_v]
        self._refine = 2**refine_levels if refine_levels else 0
        self._regions = [self._region_of_index(j) for j in range(3**self.n)]
        self._coarse = self._tables(dt, input_time_constant_s)
        if self._refine:
            self._fine = self._tables(dt / self._refine, input_time_constant_s)
            self._fractions = shape_fractions(dt, input_time_constant_s, self._refine)
        self.reset()

    def _region_of_index(self, j: int) -> tuple[int, ...]:
        out = []
        for _ in range(self.n):
            out.append(j % 3 - 1)
            j //= 3
        return tuple(out)

    def _tables(self, dt: float, tau: float) -> list[tuple]:
        tables = []
        for region in self._regions:
            a, b, f = phs_region_matrices(self.params, region)
            phi, bp, bc, fd = shape_hold(a, b, dt, tau, f)
            tables.append(
                (
                    tuple(tuple(row) for row in phi.tolist()),
                    tuple(bp.tolist()),
                    tuple(bc.tolist()),
                    tuple(fd.tolist()),
                )
            )
        return tables

    def reset(self) -> None:
        self.x = [0.0] * (self.n + 2)
        self._u = 0.0

    def _region(self, x: Sequence[float]) -> int:
        j, w = 0, 1
        for i in range(self.n):
            v = x[i] * self._inv_c[i]
            h = self._half[i]
            j += w * (0 if v < -h else (2 if v > h else 1))
            w *= 3
        return j

    @staticmethod
    def _apply(table: tuple, x: Sequence[float], u0: float, u1: float) -> list[float]:
        phi, bp, bc, fd = table
        return [
            sum([r * xc for r, xc in zip(row, x, strict=True)]) + bpi * u0 + bci * u1 + fi
            for row, bpi, bci, fi in zip(phi, bp, bc, fd, strict=True)
        ]

    def _advance(self, x: list[float], u0: float, u1: float) -> list[float]:
        if self.n == 2:
            return self._advance2(x, u0, u1)
        j = self._region(x)
        xn = self._apply(self._coarse[j], x, u0, u1)
        if self._refine and self._region(xn) != j:
            ua, xm = u0, x
            du = u1 - u0
            for fr in self._fractions:
                ub = u0 + du * fr
                xm = self._apply(self._fine[self._region(xm)], xm, ua, ub)
                ua = ub
            xn = xm
        return xn

    def _advance2(self, x: list[float], u0: float, u1: float) -> list[float]:
        """:meth:`_advance` unrolled for two hysterons (four states): the hot loop."""
        ic1, ic2 = self._inv_c
        h1, h2 = self._half
        q1, q2, q, p = x
        v1, v2 = q1 * ic1, q2 * ic2
        j = (0 if v1 < -h1 else (2 if v1 > h1 else 1)) + 3 * (
            0 if v2 < -h2 else (2 if v2 > h2 else 1)
        )
        (r0, r1, r2, r3), bp, bc, fd = self._coarse[j]
        n1 = r0[0] * q1 + r0[1] * q2 + r0[2] * q + r0[3] * p + bp[0] * u0 + bc[0] * u1 + fd[0]
        n2 = r1[0] * q1 + r1[1] * q2 + r1[2] * q + r1[3] * p + bp[1] * u0 + bc[1] * u1 + fd[1]
        w1, w2 = n1 * ic1, n2 * ic2
        jn = (0 if w1 < -h1 else (2 if w1 > h1 else 1)) + 3 * (
            0 if w2 < -h2 else (2 if w2 > h2 else 1)
        )
        if jn == j or not self._refine:
            n3 = r2[0] * q1 + r2[1] * q2 + r2[2] * q + r2[3] * p + bp[2] * u0 + bc[2] * u1 + fd[2]
            n4 = r3[0] * q1 + r3[1] * q2 + r3[2] * q + r3[3] * p + bp[3] * u0 + bc[3] * u1 + fd[3]
            return [n1, n2, n3, n4]
        fine = self._fine
        ua = u0
        du = u1 - u0
        for fr in self._fractions:
            ub = u0 + du * fr
            v1, v2 = q1 * ic1, q2 * ic2
            j = (0 if v1 < -h1 else (2 if v1 > h1 else 1)) + 3 * (
                0 if v2 < -h2 else (2 if v2 > h2 else 1)
            )
            (r0, r1, r2, r3), bp, bc, fd = fine[j]
            q1, q2, q, p = (
                r0[0] * q1 + r0[1] * q2 + r0[2] * q + r0[3] * p + bp[0] * ua + bc[0] * ub + fd[0],
                r1[0] * q1 + r1[1] * q2 + r1[2] * q + r1[3] * p + bp[1] * ua + bc[1] * ub + fd[1],
                r2[0] * q1 + r2[1] * q2 + r2[2] * q + r2[3] * p + bp[2] * ua + bc[2] * ub + fd[2],
                r3[0] * q1 + r3[1] * q2 + r3[2] * q + r3[3] * p + bp[3] * ua + bc[3] * ub + fd[3],
            )
            ua = ub
        return [q1, q2, q, p]

    def step(self, u: float) -> float:
        v = float(u)
        self.x = self._advance(self.x, self._u, v)
        self._u = v
        return self.x[self.n]

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        vs = np.asarray(u, dtype=float)
        if vs.ndim != 1:
            raise ValueError(f"process() takes a 1-D array, got shape {vs.shape}")
        out = np.empty_like(vs)
        x, up, adv, iq = self.x, self._u, self._advance, self.n
        for k, v in enumerate(vs.tolist()):
            x = adv(x, up, v)
            up = v
            out[k] = x[iq]
        self.x, self._u = x, up
        return out
