"""Two hidden effects at once on the foreign plants (issue 28: pairs are both found).

The pair row ``creep+thermal_drift``: a foreign plant (:mod:`.foreign_plants`) whose
measured run (the thermal-drift row's staircase with a temperature ramp) has creep and
a thermal drift both on, each of contribution RMS ``EFFECT_MULTIPLE`` x the sensor
noise (log-uniform, each sized by bisection with the other already on); calibration
and reference records as for the single rows.  A hit names both.
"""

from __future__ import annotations

import numpy as np

from piezo_openloop.workflows.studies.foreign_plants import (
    EFFECT_MULTIPLE,
    Case,
    measured_signal,
    plant_and_references,
    set_effect_size,
)

PAIR = ("creep", "thermal_drift")
PAIR_ROW = "+".join(PAIR)


def make_pair_case(rng: np.random.Generator) -> Case:
    """One random pair case (module docstring); ``effect_rms_m``: the smaller of the two
    contributions (m)."""
    plant, cal, refs = plant_and_references(rng)
    t, v, temp = measured_signal("thermal_drift", rng)
    on: dict = {}
    sizes = []
    for name in PAIR:
        target = plant.noise_m * float(np.exp(rng.uniform(*np.log(EFFECT_MULTIPLE))))
        sign = float(rng.choice([-1.0, 1.0]))
        sizes.append(set_effect_size(plant, name, t, v, temp, target, sign, on))
        on = dict(plant.effect)
    return Case(PAIR_ROW, plant, cal, refs, plant.measure(t, v, temp, rng), min(sizes))


__all__ = ["PAIR", "PAIR_ROW", "make_pair_case"]
