"""Hysteresis models and compensators (docs/models.md s.2): PI, modified PI, shaped PI,
rate-dependent PI, generalized PI (rising and falling envelopes).

Forward models map drive voltage x (V) to displacement y (m); their ``inverse()`` blocks
map y (m) to x (V).  The chain's hysteresis-inverse stage uses
:class:`HysteresisCompensator` (built from a forward model or its params).
"""

from __future__ import annotations

from piezo_openloop.core.hysteresis.asymmetric import (
    DeadZoneSuperposition,
    ModifiedPrandtlIshlinskii,
    ModifiedPrandtlIshlinskiiInverse,
    branch_errors,
    identify_modified_pi,
)
from piezo_openloop.core.hysteresis.compensator import (
    HysteresisCompensator,
    hysteresis_from_params,
    scale_hysteresis,
    static_model,
)
from piezo_openloop.core.hysteresis.generalized import (
    GeneralizedPrandtlIshlinskii,
    GeneralizedPrandtlIshlinskiiInverse,
)
from piezo_openloop.core.hysteresis.identification import (
    extract_loading_curve,
    fit_percent,
    identify_pi,
    partition_thresholds,
    select_operator_count,
    uniform_thresholds,
)
from piezo_openloop.core.hysteresis.play import (
    dead_zone_operator,
    play_operator,
    play_operator_matrix,
)
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii
from piezo_openloop.core.hysteresis.rate_dependent import (
    DiscreteTransferFunction,
    RateDependentPI,
    RateDependentPIInverse,
    identify_arx,
    identify_rate_dependent_pi,
    stable_inverse,
)
from piezo_openloop.core.hysteresis.shaped import (
    ShapedPrandtlIshlinskii,
    ShapedPrandtlIshlinskiiInverse,
)

__all__ = [
    "DeadZoneSuperposition",
    "DiscreteTransferFunction",
    "GeneralizedPrandtlIshlinskii",
    "GeneralizedPrandtlIshlinskiiInverse",
    "HysteresisCompensator",
    "ModifiedPrandtlIshlinskii",
    "ModifiedPrandtlIshlinskiiInverse",
    "PrandtlIshlinskii",
    "RateDependentPI",
    "RateDependentPIInverse",
    "ShapedPrandtlIshlinskii",
    "ShapedPrandtlIshlinskiiInverse",
    "branch_errors",
    "dead_zone_operator",
    "extract_loading_curve",
    "fit_percent",
    "hysteresis_from_params",
    "identify_arx",
    "identify_modified_pi",
    "identify_pi",
    "identify_rate_dependent_pi",
    "partition_thresholds",
    "play_operator",
    "play_operator_matrix",
    "scale_hysteresis",
    "select_operator_count",
    "stable_inverse",
    "static_model",
    "uniform_thresholds",
]
