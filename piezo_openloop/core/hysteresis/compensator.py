"""Which object a node uses: model from parameters, and the hysteresis compensator.

The model YAML always holds the *forward* model (what identification produces, x in V ->
y in m).  The ``hysteresis_inverse`` stage of the chain (docs/models.md s.1) runs
:class:`HysteresisCompensator`, which maps desired displacement (m) to voltage (V) with
the model's analytic inverse.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import Gain, StreamingBlock
from piezo_openloop.core.hysteresis.asymmetric import (
    ModifiedPrandtlIshlinskii,
    ModifiedPrandtlIshlinskiiInverse,
)
from piezo_openloop.core.hysteresis.bouc_wen import BoucWenHysteresis, BoucWenHysteresisInverse
from piezo_openloop.core.hysteresis.generalized import (
    GeneralizedPrandtlIshlinskii,
    GeneralizedPrandtlIshlinskiiInverse,
)
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii
from piezo_openloop.core.hysteresis.rate_dependent import RateDependentPI, RateDependentPIInverse
from piezo_openloop.core.hysteresis.shaped import (
    ShapedPrandtlIshlinskii,
    ShapedPrandtlIshlinskiiInverse,
)

HysteresisModel = (
    PrandtlIshlinskii
    | ModifiedPrandtlIshlinskii
    | ShapedPrandtlIshlinskii
    | RateDependentPI
    | BoucWenHysteresis
    | GeneralizedPrandtlIshlinskii
)
FORWARD_MODELS = (
    PrandtlIshlinskii,
    ModifiedPrandtlIshlinskii,
    ShapedPrandtlIshlinskii,
    RateDependentPI,
    BoucWenHysteresis,
    GeneralizedPrandtlIshlinskii,
)

_TYPES: dict[str, Any] = {
    cls.type_name: cls
    for cls in (
        PrandtlIshlinskii,
        ModifiedPrandtlIshlinskii,
        ModifiedPrandtlIshlinskiiInverse,
        RateDependentPI,
        RateDependentPIInverse,
        ShapedPrandtlIshlinskii,
        ShapedPrandtlIshlinskiiInverse,
        BoucWenHysteresis,
        BoucWenHysteresisInverse,
        GeneralizedPrandtlIshlinskii,
        GeneralizedPrandtlIshlinskiiInverse,
    )
}


def hysteresis_from_params(params: Mapping[str, Any]) -> StreamingBlock:
    """Build the model named by ``params['type']``.

    Types: "pi", "modified_pi", "shaped_pi", "rate_dependent_pi", "bouc_wen",
    "generalized_pi" (forward models) and "modified_pi_inverse", "shaped_pi_inverse",
    "rate_dependent_pi_inverse", "bouc_wen_inverse", "generalized_pi_inverse" (an inverse
    of type "pi" is "pi").
    """
    if not isinstance(params, Mapping):
        raise ValueError(f"hysteresis params must be a mapping, got {type(params).__name__}")
    kind = params.get("type")
    if kind not in _TYPES:
        raise ValueError(f"hysteresis params: 'type' is {kind!r}, expected one of {sorted(_TYPES)}")
    return _TYPES[kind].from_params(params)


class HysteresisCompensator(StreamingBlock):
    """Hysteresis-inverse stage: desired displacement y_d (m) -> voltage (V).

    ``model`` is a forward model (V -> m: PI, modified PI, shaped PI, rate-dependent
    PI, Bouc-Wen or generalized PI); the
    compensator runs ``model.inverse()`` (created when constructed, from the model's
    current state).  ``to_params``/``from_params`` carry the forward model's parameters,
    so the same YAML section serves identification, simulation and compensation.
    """

    def __init__(self, model: HysteresisModel) -> None:
        if not isinstance(model, FORWARD_MODELS):
            raise ValueError(
                "model must be a forward hysteresis model (PrandtlIshlinskii, "
                "ModifiedPrandtlIshlinskii, ShapedPrandtlIshlinskii, RateDependentPI, "
                "BoucWenHysteresis or GeneralizedPrandtlIshlinskii), "
                f"got {type(model).__name__}"
            )
        self.model = model
        self.inverse_block = model.inverse()
        self._step = self.inverse_block.step

    @property
    def delay_samples(self) -> int:
        """Pure delay of the compensated path (samples): nonzero only for rate_dependent_pi."""
        return int(getattr(self.inverse_block, "delay_samples", 0))

    def reset(self) -> None:
        self.inverse_block.reset()

    def step(self, u: float) -> float:
        """One sample: desired displacement (m) -> voltage (V)."""
        return self._step(u)

    def process(self, u: Sequence[float] | np.ndarray) -> np.ndarray:
        return self.inverse_block.process(u)

    def to_params(self) -> dict[str, Any]:
        return self.model.to_params()

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> HysteresisCompensator:
        model = hysteresis_from_params(params)
        if not isinstance(model, FORWARD_MODELS):
            raise ValueError(
                f"hysteresis params: type {params.get('type')!r} is an inverse; the "
                "compensator takes the forward model"
            )
        return cls(model)


def scale_hysteresis(tree: Mapping[str, Any], factor: float) -> dict[str, Any]:
    """Forward hysteresis params whose output is ``factor`` times the original (m).

    A deep copy of ``tree`` with: ``pi``: weights and offset scaled; ``modified_pi``: the
    dead-zone weights and the offset (y = offset + S[P[x]] with S linear in its weights);
    ``shaped_pi``, ``generalized_pi``: the segment slopes and the offset;
    ``rate_dependent_pi`` (y = G[P[x]], G linear): its static ``pi`` part scaled as
    above; ``bouc_wen``: the output-map coefficients.
    """
    k = float(factor)
    out = copy.deepcopy(dict(tree))
    kind = out.get("type")
    if kind == "rate_dependent_pi":
        out["pi"] = scale_hysteresis(out["pi"], k)
        return out
    if kind == "pi":
        out["weights"] = [float(w) * k for w in out["weights"]]
    elif kind == "modified_pi":
        out["dead_zone"]["weights"] = [float(w) * k for w in out["dead_zone"]["weights"]]
    elif kind in ("shaped_pi", "generalized_pi"):
        out["slopes"] = [float(w) * k for w in out["slopes"]]
    elif kind == "bouc_wen":
        out["coefficients"] = [float(w) * k for w in out["coefficients"]]
        return out
    else:
        raise ValueError(f"hysteresis: cannot rescale a model of type {kind!r}")
    out["offset"] = float(out.get("offset", 0.0)) * k
    return out


def static_model(params: Mapping[str, Any]):
    """Static model x (V) -> predicted displacement (m), a fresh block from params."""
    if "hysteresis" in params:
        return hysteresis_from_params(params["hysteresis"])
    return Gain(float(params["static_gain_m_per_v"]))
