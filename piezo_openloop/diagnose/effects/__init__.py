"""The catalogue of missing effects: one module per effect (issue 28).

Each module holds one :class:`.base.Effect`: its signature in the residual (``signature``,
the tests of :mod:`..evidence`), its augmentation of the model (``available``, ``fit``,
``apply``, ``n_params``), how it is written into the model tree (``write``: the section
of the compensator stage that uses it, or ``diagnosed.<name>``), why a stage cannot use
it (``not_compensable``) and what to do then (``action``: what to record or measure, or
which model class to identify).  The stage chain and the record are in :mod:`.base`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from piezo_openloop.diagnose.effects.base import (
    DIAGNOSED_KEY,
    SAMPLES_PER_CREEP_TAU,
    STAGES,
    Effect,
    LinearEffect,
    Record,
    Tail,
    _sse,
    centre_units,
    event_gains,
    fastest_creep_time_constant,
    window_labels,
)
from piezo_openloop.diagnose.effects.creep import ELEMENTS_PER_DECADE, Creep
from piezo_openloop.diagnose.effects.hysteresis import Hysteresis, _nominal_pi, _pi_plus
from piezo_openloop.diagnose.effects.hysteresis_asymmetry import (
    HysteresisAsymmetry,
    dead_zone_output,
    piecewise_linear,
)
from piezo_openloop.diagnose.effects.rate_dependence import RateDependence
from piezo_openloop.diagnose.effects.saturation import Saturation
from piezo_openloop.diagnose.effects.static_gain import StaticGain
from piezo_openloop.diagnose.effects.thermal_drift import ThermalDrift
from piezo_openloop.diagnose.effects.time_delay import TimeDelay
from piezo_openloop.diagnose.effects.vibration import MAX_MODE_DAMPING, Vibration

CATALOGUE: dict[str, Effect] = {
    e.name: e
    for e in (
        Creep(),
        Vibration(),
        RateDependence(),
        HysteresisAsymmetry(),
        ThermalDrift(),
        TimeDelay(),
        StaticGain(),
        Saturation(),
        Hysteresis(),
    )
}
EFFECT_NAMES = tuple(CATALOGUE)


def signature(
    name: str,
    t: np.ndarray,
    v: np.ndarray,
    r: np.ndarray,
    y_hat: np.ndarray,
    change: np.ndarray,
    temperature: np.ndarray | None,
    params: dict[str, Any] | None,
    fs: float,
) -> dict[str, Any]:
    """The signature test of effect ``name`` on residual r = measured - y_hat (m),
    ``change`` the candidate's contribution (m) (:meth:`.base.Effect.signature`)."""
    return CATALOGUE[name].signature(t, v, r, y_hat, change, temperature, params, fs)


__all__ = [
    "CATALOGUE",
    "DIAGNOSED_KEY",
    "EFFECT_NAMES",
    "ELEMENTS_PER_DECADE",
    "MAX_MODE_DAMPING",
    "SAMPLES_PER_CREEP_TAU",
    "STAGES",
    "Effect",
    "LinearEffect",
    "Record",
    "Tail",
    "_nominal_pi",
    "_pi_plus",
    "_sse",
    "centre_units",
    "dead_zone_output",
    "event_gains",
    "fastest_creep_time_constant",
    "piecewise_linear",
    "signature",
    "window_labels",
]
