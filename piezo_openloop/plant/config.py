"""Plant configuration: defaults, merging and validation of the ``plant:`` parameter tree.

The tree is what a ROS 2 params file holds under ``ros__parameters.plant`` (see
``config/plants/*.yaml``).  Every section is optional except ``hysteresis``; a missing
section takes the defaults below, which switch that effect *off* (ideal electronics,
no creep, no mechanical mode, no thermal effect, ideal sensor).  So a plant with exactly
one effect present is a file with that one section, and each effect can be switched or
scaled on its own:

=====================  ==============================================================
effect                 switch / scale
=====================  ==============================================================
hysteresis             ``hysteresis.enabled`` (false: ``linear_gain_m_per_v``)
hysteresis_asymmetry   ``hysteresis.output_quadratic_per_m`` (0: symmetric map)
creep                  ``creep.enabled``, ``creep.lambda_per_decade``
vibration              ``mechanics.enabled`` (modes ``natural_frequency_hz`` ...)
rate_dependence        ``electronics.bandwidth_hz`` (0: infinite bandwidth)
thermal_drift          ``thermal.enabled`` and ``thermal.profile``
time_delay             ``sensor.delay_samples``
static_gain            ``gain_scale``
saturation             ``electronics.saturation_enabled``, ``output_min_v/max_v``
=====================  ==============================================================

All values are SI (m, V, s, K; temperatures in degC).  No ROS import here.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from piezo_openloop.core.phs import THESIS_PHS_PARAMS, PhsParameters

HYSTERESIS_MODELS = ("bouc_wen", "phs", "pi", "linear")
CREEP_DRIVES = ("strain", "voltage")
TEMPERATURE_PROFILES = ("constant", "ramp", "sine", "steps")

DEFAULTS: dict[str, Any] = {
    "substeps": 1,
    "gain_scale": 1.0,
    "electronics": {
        "dac_bits": 0,
        "dac_range_v": 10.0,
        "amplifier_gain": 1.0,
        "bandwidth_hz": 0.0,
        "saturation_enabled": False,
        "output_min_v": -200.0,
        "output_max_v": 200.0,
    },
    "hysteresis": {
        "model": "linear",
        "enabled": True,
        "linear_gain_m_per_v": 1.0e-6,
        "output_quadratic_per_m": 0.0,
        "bouc_wen": {
            "a_per_v": 0.008743,
            "beta_per_v": 0.00637,
            "gamma_per_v": 0.0144905,
            "kv_n_per_v": 0.048676,
            "kh_n": 1.9767,
            "stiffness_n_per_m": 24579.0,
        },
        # thesis Table 2.1 (core.phs.THESIS_PHS_PARAMS) in the plant's parameter names
        "phs": {
            **PhsParameters.from_params(THESIS_PHS_PARAMS).to_params(),
            "refine_levels": 4,
        },
        "pi": {
            "thresholds_v": [0.0],
            "weights_m_per_v": [1.0e-6],
            "offset_m": 0.0,
            "deadzone_thresholds_m": [0.0],
            "deadzone_weights": [1.0],
        },
    },
    "creep": {
        "enabled": False,
        "lambda_per_decade": 0.0,
        "t0_s": 0.05,
        "drive": "strain",
        "voltage_gain_m_per_v": 1.0e-6,
        "tau_min_s": 0.05,
        "tau_max_s": 5000.0,
        "n_elements": 12,
        "fit_t_max_s": 2000.0,
    },
    "mechanics": {
        "enabled": False,
        "natural_frequency_hz": [1000.0],
        "damping_ratio": [0.5],
        "modal_gain": [1.0],
    },
    "thermal": {
        "enabled": False,
        "reference_c": 22.0,
        "gain_per_k": 0.0,
        "creep_per_k": 0.0,
        "offset_m_per_k": 0.0,
        "time_constant_s": 0.0,
        "profile": "constant",
        "ambient_c": 22.0,
        "ramp_c_per_s": 0.0,
        "ramp_duration_s": 0.0,
        "sine_amplitude_c": 0.0,
        "sine_period_s": 3600.0,
        "step_times_s": [0.0],
        "step_values_c": [22.0],
    },
    "sensor": {
        "enabled": True,
        "resolution_m": 0.0,
        "noise_std_m": 0.0,
        "delay_samples": 0,
        "offset_m": 0.0,
    },
}


def merge_defaults(plant: Mapping[str, Any], prefix: str = "plant") -> dict[str, Any]:
    """Return the full plant tree: ``plant`` over :data:`DEFAULTS`, types checked.

    Unknown keys raise ValueError naming the dotted parameter (a typo must not silently
    leave an effect at its default).
    """
    if not isinstance(plant, Mapping):
        raise ValueError(f"{prefix}: expected a mapping of plant parameters")
    return _merge(DEFAULTS, plant, prefix)


def _merge(default: Mapping[str, Any], given: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    out = copy.deepcopy(dict(default))
    for key, value in given.items():
        name = f"{prefix}.{key}"
        if key not in default:
            raise ValueError(f"unknown plant parameter '{name}'")
        ref = default[key]
        if isinstance(ref, Mapping):
            if not isinstance(value, Mapping):
                raise ValueError(f"plant parameter '{name}' must be a mapping")
            out[key] = _merge(ref, value, name)
        else:
            out[key] = _coerce(value, ref, name)
    return out


def _coerce(value: Any, ref: Any, name: str) -> Any:
    if isinstance(value, np.generic):  # numpy scalars from computed configs
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(ref, bool):
        if not isinstance(value, bool):
            raise ValueError(f"plant parameter '{name}' must be true or false, got {value!r}")
        return value
    if isinstance(ref, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"plant parameter '{name}' must be an integer, got {value!r}")
        return int(value)
    if isinstance(ref, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"plant parameter '{name}' must be a number, got {value!r}")
        return float(value)
    if isinstance(ref, str):
        if not isinstance(value, str):
            raise ValueError(f"plant parameter '{name}' must be a string, got {value!r}")
        return value
    if isinstance(ref, list):
        if not isinstance(value, (list, tuple)) or len(value) == 0:
            raise ValueError(f"plant parameter '{name}' must be a non-empty list of numbers")
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise ValueError(f"plant parameter '{name}' must be a list of numbers")
        return [float(v) for v in value]
    raise ValueError(f"plant parameter '{name}' has an unsupported type")  # pragma: no cover


def require_positive(value: float, name: str, allow_zero: bool = False) -> float:
    """Return ``value`` or raise ValueError naming ``name`` if it is not > 0 (>= 0)."""
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not ok or value != value:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"plant parameter '{name}' must be {bound}, got {value!r}")
    return value
