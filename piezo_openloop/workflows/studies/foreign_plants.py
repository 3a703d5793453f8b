"""Foreign test plants for the discrepancy workflow (issue 17): not ``piezo_openloop.plant``.

Actuators of other structures than the project's plant module, with randomized
parameters, to judge ``diagnose`` on cases it was not developed against.  Chain (drive
voltage v in V, displacement y in m)::

    v -> [amplifier lag] -> [clip] -> H -> [bend] -> [gain] -> [creep] -> [modes]
      -> [thermal] -> sensor lag -> [delay] -> quantiser + noise

- H: a **Preisach** model (relays (alpha >= beta) over 0..v_max with a random smooth
  density and a reversible part; Mayergoyz 1991), either on a coarse 14-level grid
  (``preisach``: a stepped loading curve, a hard case) or at 800 random points of the
  triangle (``preisach_smooth``: a smooth one), or a rate-independent
  **Duhem** model (Coleman-Hodgdon: dy = a |dx| (f(x) - y) + b dx, x = v / v_max, f a
  bent anhysteretic curve);
- creep: step-response kernel convolved with the increments of H's output, either the
  **log law** lam log10(1 + t / t0) or the **fractional** law lam ((1 + t/t0)^alpha - 1);
- modes: **two** unit-gain second-order modes, y = c1 G1[y] + (1 - c1) G2[y];
- sensor: its own first-order lag (1..3 kHz), a quantiser (5..20 nm) and white noise
  (20..80 nm); a temperature channel (degC).

Each hidden effect (``ROWS``) is switched on in the measured run only; its strength is
set by bisection so that its contribution (noise-free output with minus without it) has
an RMS of ``effect_multiple`` x the sensor noise, ``effect_multiple`` log-uniform in
[5, 40] (issue 17: effect RMS from about 5x the sensor noise upward); the mode of
``vibration`` stays lightly damped (zeta <= 0.1), so its contribution is often larger.
The nominal model is ``identify --parts hysteresis`` on 0.1 Hz calibration triangles;
the case's ``references`` are calibration-like records of the same actuator, effect off,
that the model was not fitted to: a triangle of another amplitude and rate, a
staircase and an offset sine.
numpy/scipy only (plus RunData).

Modules: :mod:`.foreign_chain` (the blocks and :class:`ForeignPlant`),
:mod:`.foreign_signals` (the drive signals), :mod:`.foreign_ringing` (the issue-28
ringing case); this one: the rows, the effects and their sizes, the cases and the
compensator chain's drive (:func:`feedforward_drive`).  It re-exports the others' names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from piezo_openloop.io.run_data import RunData

# the names that moved to the sibling modules stay importable from here
from .foreign_chain import PREISACH_GRID_LEVELS as PREISACH_GRID_LEVELS
from .foreign_chain import PREISACH_KINDS as PREISACH_KINDS
from .foreign_chain import PREISACH_SMOOTH_RELAYS as PREISACH_SMOOTH_RELAYS
from .foreign_chain import V_MAX, ForeignPlant
from .foreign_chain import creep_kernel as creep_kernel
from .foreign_chain import duhem_output as duhem_output
from .foreign_chain import first_order as first_order
from .foreign_chain import mode_output as mode_output
from .foreign_chain import preisach_output as preisach_output
from .foreign_ringing import RINGING_DECAY_S as RINGING_DECAY_S
from .foreign_ringing import RINGING_EDGE_S as RINGING_EDGE_S
from .foreign_ringing import RINGING_FS as RINGING_FS
from .foreign_ringing import RINGING_JUMP_S as RINGING_JUMP_S
from .foreign_ringing import RINGING_MODE_HZ as RINGING_MODE_HZ
from .foreign_ringing import RINGING_MULTIPLE as RINGING_MULTIPLE
from .foreign_ringing import RINGING_ROW, RingingCase, make_ringing_case
from .foreign_ringing import RINGING_SINE_CYCLES as RINGING_SINE_CYCLES
from .foreign_ringing import RINGING_SINE_S as RINGING_SINE_S
from .foreign_ringing import ringing_signal as ringing_signal
from .foreign_ringing import smeared_jump as smeared_jump
from .foreign_signals import measured_signal, sines, staircase, triangle

ROWS = (
    "none",
    "creep",
    "vibration",
    "rate_dependence",
    "hysteresis_asymmetry",
    "thermal_drift",
    "static_gain",
    "time_delay",
    "saturation",
)
EFFECT_MULTIPLE = (5.0, 40.0)  # effect RMS / sensor noise, log-uniform


# ----------------------------------------------------------------------------- effects
def effect_params(row: str, s: float, rng_sign: float, plant: ForeignPlant, v) -> dict:
    """The effect of ``row`` at strength s > 0 (monotone in the contribution)."""
    if row == "creep":
        return {"name": row, "lambda": s}
    if row == "vibration":
        return {"name": row, "zeta": 1.0 / s}
    if row == "rate_dependence":
        return {"name": row, "cutoff_hz": 1.0 / (2 * np.pi * s)}
    if row == "hysteresis_asymmetry":
        return {"name": row, "bend": rng_sign * s}
    if row == "thermal_drift":
        return {"name": row, "gain_per_k": rng_sign * s, "offset_m_per_k": 0.0}
    if row == "static_gain":
        return {"name": row, "gain": 1.0 + rng_sign * s}
    if row == "time_delay":
        return {"name": row, "delay_s": s}
    if row == "saturation":
        return {"name": row, "v_max": float(np.max(v)) * (1 - s)}
    return {"name": "none"}


STRENGTH_RANGE: dict[str, tuple[float, float]] = {
    "creep": (1e-4, 0.5),
    "vibration": (10.0, 200.0),  # 1 / zeta: a lightly damped mode (zeta <= 0.1)
    "rate_dependence": (1e-5, 0.5),  # s
    "hysteresis_asymmetry": (1e-4, 0.5),
    "thermal_drift": (1e-5, 0.1),
    "static_gain": (1e-4, 0.5),
    "time_delay": (1e-5, 0.2),
    "saturation": (1e-4, 0.5),
}


def set_effect_size(
    plant: ForeignPlant, row: str, t, v, temp, target_rms: float, sign: float, on=None
):
    """Bisection (log strength) for the effect's contribution RMS = target_rms (m); ``on``:
    an effect already on (a pair's first: ``{"names": [...], params}``), kept on."""
    on = dict(on or {})
    plant.effect = on
    base = plant.noise_free(t, v, temp)
    names = [*on.get("names", []), row]

    def contribution(s: float) -> float:
        plant.effect = {**on, **effect_params(row, s, sign, plant, v), "names": names}
        return float(np.sqrt(np.mean((plant.noise_free(t, v, temp) - base) ** 2)))

    lo, hi = np.log(STRENGTH_RANGE[row][0]), np.log(STRENGTH_RANGE[row][1])
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        if contribution(float(np.exp(mid))) < target_rms:
            lo = mid
        else:
            hi = mid
    size = contribution(float(np.exp(0.5 * (lo + hi))))
    return size


@dataclass
class Case:
    """One random case: the plant, its calibration and reference runs, the measured run
    with the hidden effect ``row`` of contribution RMS ``effect_rms_m``."""

    row: str
    plant: ForeignPlant
    calibration: list[RunData]
    references: list[RunData]
    measured: RunData
    effect_rms_m: float


def make_case(row: str, rng: np.random.Generator) -> Case:
    if row not in ROWS:
        raise ValueError(f"row: unknown {row!r}; known: {list(ROWS)}")
    plant, cal, refs = plant_and_references(rng)
    t, v, temp = measured_signal(row, rng)
    size = 0.0
    if row != "none":
        target = plant.noise_m * float(np.exp(rng.uniform(*np.log(EFFECT_MULTIPLE))))
        size = set_effect_size(plant, row, t, v, temp, target, float(rng.choice([-1.0, 1.0])))
    return Case(row, plant, cal, refs, plant.measure(t, v, temp, rng), size)


def plant_and_references(rng: np.random.Generator):
    """(a random plant, its calibration triangles, its reference records), effect off."""
    plant = ForeignPlant.random(rng)
    flat = 25.0
    cal = []
    for amp in (0.3, 0.6, 0.9):
        t, v = triangle(amp * V_MAX, 0.1, 20.0, 50.0)
        cal.append(plant.measure(t, v, np.full(t.size, flat), rng))
    refs = []  # calibration-like records of three kinds, the model not fitted to them
    t, v = triangle(rng.uniform(0.4, 0.8) * V_MAX, 0.2, 10.0, 50.0)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    t, v = staircase(rng, 1.0, 6, 50.0)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    f = rng.uniform(0.1, 0.3)
    t, v = sines(rng, 50.0, (f,), 2.0 / f)
    refs.append(plant.measure(t, v, np.full(t.size, flat), rng))
    return plant, cal, refs


def identify_nominal(case: Case, identify: Callable[..., Any]) -> Any:
    """The nominal model: ``identify(runs, parts)`` on the calibration triangles (the
    IdentifiedModel: its params and the records' sensor offset, which ``diagnose``
    takes from it)."""
    return identify([("hysteresis", r) for r in case.calibration], ["hysteresis"])


__all__ = [
    "RINGING_ROW",
    "ROWS",
    "Case",
    "ForeignPlant",
    "RingingCase",
    "identify_nominal",
    "make_case",
    "make_ringing_case",
]


def feedforward_drive(model_file: str, reference_m: np.ndarray, fs: float) -> np.ndarray:
    """Drive voltage (V) of the compensator chain for ``reference_m`` (m) with the stages
    the model file has (input shaper, creep compensator, hysteresis inverse; the others
    bypassed) and the default driver limits, as ``piezo-openloop feedforward`` runs it."""
    from piezo_openloop.graph.chain import BUILDERS, build_driver
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.params.files import load_params

    params = load_params(model_file)
    has = {"input_shaper": "shaper", "creep_compensator": "creep",
           "hysteresis_inverse": "hysteresis"}  # fmt: skip
    over: dict[str, Any] = {
        s: ({"model_file": str(model_file)} if part in params else {"enabled": False})
        for s, part in has.items()
    }
    over["*"] = {"sample_rate_hz": float(fs)}
    over["actuator_driver"] = {"limits": {"v_min": 0.0, "v_max": V_MAX}}
    run = resolve_run("default", None, over)
    x = np.asarray(reference_m, dtype=float)
    for stage in ("input_shaper", "creep_compensator", "hysteresis_inverse"):
        x = BUILDERS[stage](run[stage]).process(x)
    return np.asarray(build_driver(run["actuator_driver"]).process(x))
