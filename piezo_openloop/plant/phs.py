"""Port-Hamiltonian hysteron model of the thesis (eq. 2.5, dead-zone conductances eq. 2.6).

State ``x = [Q_1 .. Q_n, q, p]`` (hysteron charges C, displacement m, momentum kg m/s):

    dq/dt   = p / M
    dp/dt   = -alpha sum_i Q_i / C_i - k q - b p / M + alpha V - F_ext
    dQ_i/dt = -g_i dz(Q_i / C_i; d_i) + alpha p / M

``dz(v; d)`` is the dead zone (``v + d/2`` below ``-d/2``, 0 inside, ``v - d/2`` above).
The model is linear in each of the ``3^n`` regions of the dead zones, so each region is
discretised exactly with the matrix exponential (shape hold of the driver voltage, see
:mod:`.discretise`); this is stable for any step, including the stiff hysteron poles
(``g_1 / C_1 ~ 1e6 1/s``).  A step that ends in another region than it started in is
redone in ``2**refine_levels`` shorter steps, re-deciding the region at each.

Also here: the thesis's reduced second-order model (eq. 3.9) and the linearised
state-space matrices of its global stability test (eq. 3.29).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.plant.discretise import shape_fractions, shape_hold


@dataclass(frozen=True)
class PhsParameters:
    """Thesis Table 2.1 (SI): M kg, k N/m, b N s/m, alpha C/m, C_i F, g_i S, d_i V."""

    mass_kg: float
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    transducer_ratio_c_per_m: float
    capacitance_f: tuple[float, ...]
    conductance_s: tuple[float, ...]
    deadzone_width_v: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.capacitance_f)
        if n == 0 or len(self.conductance_s) != n or len(self.deadzone_width_v) != n:
            raise ValueError(
                "phs.capacitance_f, phs.conductance_s and phs.deadzone_width_v must have"
                " equal length >= 1"
            )
        for name in ("mass_kg", "stiffness_n_per_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"phs.{name} must be > 0, got {getattr(self, name)!r}")
        if self.damping_n_s_per_m < 0:
            raise ValueError("phs.damping_n_s_per_m must be >= 0")
        if any(c <= 0 for c in self.capacitance_f):
            raise ValueError("phs.capacitance_f must be > 0")
        if any(g < 0 for g in self.conductance_s):
            raise ValueError("phs.conductance_s must be >= 0")
        if any(d < 0 for d in self.deadzone_width_v):
            raise ValueError("phs.deadzone_width_v must be >= 0")

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PhsParameters:
        """From the ``phs`` mapping, or any tree holding ``[plant.]hysteresis.phs``."""
        tree: Any = params
        if "plant" in tree:
            tree = tree["plant"]
        if "hysteresis" in tree:
            tree = tree["hysteresis"]
        if "phs" in tree:
            tree = tree["phs"]
        try:
            return cls(
                mass_kg=float(tree["mass_kg"]),
                stiffness_n_per_m=float(tree["stiffness_n_per_m"]),
                damping_n_s_per_m=float(tree["damping_n_s_per_m"]),
                transducer_ratio_c_per_m=float(tree["transducer_ratio_c_per_m"]),
                capacitance_f=tuple(float(v) for v in tree["capacitance_f"]),
                conductance_s=tuple(float(v) for v in tree["conductance_s"]),
                deadzone_width_v=tuple(float(v) for v in tree["deadzone_width_v"]),
            )
        except KeyError as exc:
            raise ValueError(f"phs parameter '{exc.args[0]}' is missing") from None

    def to_params(self) -> dict[str, Any]:
        return {
            "mass_kg": self.mass_kg,
            "stiffness_n_per_m": self.stiffness_n_per_m,
            "damping_n_s_per_m": self.damping_n_s_per_m,
            "transducer_ratio_c_per_m": self.transducer_ratio_c_per_m,
            "capacitance_f": list(self.capacitance_f),
            "conductance_s": list(self.conductance_s),
            "deadzone_width_v": list(self.deadzone_width_v),
        }


def _as_parameters(params: PhsParameters | Mapping[str, Any]) -> PhsParameters:
    return params if isinstance(params, PhsParameters) else PhsParameters.from_params(params)


def reduced_phs_transfer_function(
    params: PhsParameters | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """Thesis eq. (3.9): hysterons quasi-static and linearised (dead zones neglected).

    ``G(s) = (alpha / M) / (s^2 + beta s + k / M)``,
    ``beta = (alpha^2 / M) sum_i 1 / g_i + b / M``; displacement (m) per volt.
    Returns ``(num, den)`` in descending powers of s (``num = [alpha / M]``).
    """
    p = _as_parameters(params)
    if any(g <= 0 for g in p.conductance_s):
        raise ValueError("phs.conductance_s must be > 0 for the reduced model")
    m, alpha = p.mass_kg, p.transducer_ratio_c_per_m
    beta = alpha * alpha / m * sum(1.0 / g for g in p.conductance_s) + p.damping_n_s_per_m / m
    return np.array([alpha / m]), np.array([1.0, beta, p.stiffness_n_per_m / m])


def linearised_phs_state_space(
    params: PhsParameters | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """Thesis eq. (3.29): ``x' = A x + B V`` with the dead zones neglected.

    State ``[Q_1 .. Q_n, q, p]``; A is (n+2, n+2), B is (n+2, 1) = ``[0 .. 0, alpha]^T``.
    """
    p = _as_parameters(params)
    a, b = _continuous_matrices(p, (1,) * len(p.capacitance_f), with_offsets=False)
    return a, b.reshape(-1, 1)


def _continuous_matrices(
    p: PhsParameters, region: Sequence[int], with_offsets: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B (input V) and the affine term f of the region ``region`` (-1, 0, +1 each)."""
    n = len(p.capacitance_f)
    m, alpha = p.mass_kg, p.transducer_ratio_c_per_m
    a = np.zeros((n + 2, n + 2))
    f = np.zeros(n + 2)
    for i, (c, g, d, s) in enumerate(
        zip(p.capacitance_f, p.conductance_s, p.deadzone_width_v, region, strict=True)
    ):
        if s != 0:
            a[i, i] = -g / c
            f[i] = s * g * d / 2.0
        a[i, n + 1] = alpha / m
        a[n + 1, i] = -alpha / c
    a[n, n + 1] = 1.0 / m
    a[n + 1, n] = -p.stiffness_n_per_m
    a[n + 1, n + 1] = -p.damping_n_s_per_m / m
    b = np.zeros(n + 2)
    b[n + 1] = alpha
    if not with_offsets:
        return a, b
    return a, b, f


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
        self.params = _as_parameters(params)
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
            a, b, f = _continuous_matrices(self.params, region)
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
