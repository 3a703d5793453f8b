"""The thesis's port-Hamiltonian (PHS) hysteron model: parameters and linear matrices.

Thesis eq. 2.5 with the dead-zone conductances of eq. 2.6 (seed ``001_*``, docs/models.md
s.5).  State ``x = [Q_1 .. Q_n, q, p]`` (hysteron charges C, displacement m, momentum
kg m/s), the ordering of thesis Proposition 2.2.1:

    dq/dt   = p / M
    dp/dt   = -alpha sum_i Q_i / C_i - k q - b p / M + alpha V - F_ext
    dQ_i/dt = -g_i dz(Q_i / C_i; d_i) + alpha p / M

``dz(v; d)`` is the dead zone (``v + d/2`` below ``-d/2``, 0 inside, ``v - d/2`` above),
so the model is linear in each of the ``3^n`` regions of the dead zones
(:func:`phs_region_matrices`; the simulated actuator
:class:`piezo_openloop.plant.phs.PortHamiltonianActuator` discretises each region).
With the dead zones neglected: the linearised state space of the thesis's global
stability test (eqs. 3.5, 3.29, 3.30, :func:`linearised_phs_state_space`) and, the
hysterons also quasi-static, its reduced second-order model (eqs. 3.6-3.9,
:func:`reduce_phs_model`).  SI units throughout.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# Thesis Table 2.1 (PHS model of the PB4VB2S bender), SI units: the one copy of the
# table (the plant's default ``hysteresis.phs`` section is built from it).  ``g`` is the
# hysteron conductance rho_i^-1 (S), ``d`` the dead-zone width (V), ``C`` the
# capacitance (F).
THESIS_PHS_PARAMS: dict[str, Any] = {
    "M": 1.0148e-3,  # kg
    "k": 24579.0,  # N/m
    "b": 3.7356,  # N s/m
    "alpha": 0.046311,  # C/m (= N/V)
    "C": [5.6425e-7, 5.2125e-7],  # F
    "g": [0.6002, 1.1528e-4],  # S
    "d": [14.5126, 8.6838],  # V
}

# The thesis's symbols (THESIS_PHS_PARAMS) for the parameter names of the plant's
# ``hysteresis.phs`` section (PhsParameters fields).
THESIS_SYMBOLS = {
    "M": "mass_kg",
    "k": "stiffness_n_per_m",
    "b": "damping_n_s_per_m",
    "alpha": "transducer_ratio_c_per_m",
    "C": "capacitance_f",
    "g": "conductance_s",
    "d": "deadzone_width_v",
}


def _finite(values: Sequence[float]) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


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
        for name in ("mass_kg", "stiffness_n_per_m", "transducer_ratio_c_per_m"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"phs.{name} must be > 0, got {v!r}")
        if not (self.damping_n_s_per_m >= 0 and np.isfinite(self.damping_n_s_per_m)):
            raise ValueError("phs.damping_n_s_per_m must be >= 0")
        if not _finite(self.capacitance_f) or any(c <= 0 for c in self.capacitance_f):
            raise ValueError("phs.capacitance_f must be > 0")
        if not _finite(self.conductance_s) or any(g < 0 for g in self.conductance_s):
            raise ValueError("phs.conductance_s must be >= 0")
        if not _finite(self.deadzone_width_v) or any(d < 0 for d in self.deadzone_width_v):
            raise ValueError("phs.deadzone_width_v must be >= 0")

    @classmethod
    def from_params(cls, params: PhsParameters | Mapping[str, Any]) -> PhsParameters:
        """From the plant's ``phs`` mapping (or any tree holding ``[plant.]hysteresis.phs``),
        or from a mapping in the thesis's symbols (:data:`THESIS_PHS_PARAMS`: M, k, b,
        alpha, C, g and optionally d, the dead zones, 0 if left out)."""
        if isinstance(params, PhsParameters):
            return params
        tree: Any = params
        if not isinstance(tree, Mapping):
            raise ValueError(f"phs parameters must be a mapping, got {type(tree).__name__}")
        if any(symbol in tree for symbol in THESIS_SYMBOLS):
            return cls._from_thesis_symbols(tree)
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

    @classmethod
    def _from_thesis_symbols(cls, tree: Mapping[str, Any]) -> PhsParameters:
        for symbol in ("M", "k", "b", "alpha", "C", "g"):
            if symbol not in tree:
                raise ValueError(f"params is missing '{symbol}'")
        cap = tuple(float(v) for v in np.atleast_1d(np.asarray(tree["C"], dtype=float)))
        dead = tree.get("d", [0.0] * len(cap))
        return cls(
            mass_kg=float(tree["M"]),
            stiffness_n_per_m=float(tree["k"]),
            damping_n_s_per_m=float(tree["b"]),
            transducer_ratio_c_per_m=float(tree["alpha"]),
            capacitance_f=cap,
            conductance_s=tuple(float(v) for v in np.atleast_1d(tree["g"])),
            deadzone_width_v=tuple(float(v) for v in np.atleast_1d(dead)),
        )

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


def phs_region_matrices(
    params: PhsParameters | Mapping[str, Any], region: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x' = A x + b V + f`` in one dead-zone region: (A, b, f).

    ``region`` holds -1 (below the dead zone), 0 (inside) or +1 (above) per hysteron;
    inside, the hysteron conducts nothing; outside, ``-g_i (Q_i/C_i -+ d_i/2)``.  A is
    (n+2, n+2), b and f are (n+2,), b = ``[0 .. 0, alpha]`` (input V).
    """
    p = PhsParameters.from_params(params)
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
    return a, b, f


def linearised_phs_state_space(
    params: PhsParameters | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the PHS model with linearised hysterons (thesis eqs. 3.5, 3.29, 3.30).

    The dead zones neglected (every hysteron conducting, eq. 3.4):

        dQ_i/dt = -(g_i/C_i) Q_i + (alpha/M) p
        dq/dt   = p / M
        dp/dt   = -sum (alpha/C_i) Q_i - k q - (b/M) p + alpha V

    State ``[Q_1 .. Q_n, q, p]``, so q is state index n (K1 = [0 .. Kp 0]).  ``params``:
    as :meth:`PhsParameters.from_params` (e.g. :data:`THESIS_PHS_PARAMS` or the plant's
    ``hysteresis.phs`` section).  A is (n+2, n+2), B = ``[0 .. 0, alpha]^T`` (n+2, 1).
    """
    p = PhsParameters.from_params(params)
    a, b, _ = phs_region_matrices(p, (1,) * len(p.capacitance_f))
    return a, b.reshape(-1, 1)


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return v


def reduce_phs_model(
    M: float, k: float, b: float, alpha: float, *g: float
) -> tuple[np.ndarray, np.ndarray]:
    """Quasi-static, linearised 2nd-order PHS model (thesis eqs. 3.6-3.9, 3.20).

    The hysterons are linearised (dead zone neglected, eq. 3.4) and taken as instantaneous
    (dQ_i/dt = 0, eq. 3.6), so each adds a viscous term alpha^2 / g_i to the damping:

        G(s) = (alpha/M) / (s^2 + beta s + k/M),  beta = (alpha^2/M) sum_i 1/g_i + b/M

    Units: M kg, k N/m, b N s/m, alpha C/m, conductances g1, g2, ... S (one per
    hysteron).  Returns (num, den), G in m/V.
    """
    M = _positive("M", M)
    k = _positive("k", k)
    b = float(b)
    if not np.isfinite(b) or b < 0.0:
        raise ValueError(f"b must be finite and >= 0, got {b!r}")
    alpha = _positive("alpha", alpha)
    if not g:
        raise ValueError("g: need the conductance of at least one hysteron")
    gs = [_positive(f"g{i + 1}", gi) for i, gi in enumerate(g)]
    beta = alpha**2 / M * sum(1.0 / gi for gi in gs) + b / M
    return np.array([alpha / M]), np.array([1.0, beta, k / M])


def reduced_phs_transfer_function(
    params: PhsParameters | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """Thesis eq. (3.9) for a parameter set: :func:`reduce_phs_model` of ``params``
    (as :meth:`PhsParameters.from_params`); displacement (m) per volt, ``(num, den)`` in
    descending powers of s."""
    p = PhsParameters.from_params(params)
    if any(g <= 0 for g in p.conductance_s):
        raise ValueError("phs.conductance_s must be > 0 for the reduced model")
    return reduce_phs_model(
        p.mass_kg,
        p.stiffness_n_per_m,
        p.damping_n_s_per_m,
        p.transducer_ratio_c_per_m,
        *p.conductance_s,
    )
