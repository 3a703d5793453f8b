"""``static_gain``: the displacement off by a constant factor."""

from __future__ import annotations

import numpy as np

from piezo_openloop.core.hysteresis import scale_hysteresis
from piezo_openloop.diagnose.effects.base import LinearEffect


class StaticGain(LinearEffect):
    """Gain error: the static model output scaled by k (one parameter).  Written by
    scaling the ``hysteresis`` model and ``static_gain_m_per_v``."""

    name = "static_gain"
    stage = "static_gain"
    summary = "displacement off by a constant factor"
    not_compensable = "the fitted gain is not positive"
    action = (
        "identify the hysteresis again (`identify --parts hysteresis`) on a record of the "
        "same actuator, mounting and sensor calibration as the run"
    )

    def regressors(self, x, rec, meta):
        return [x]

    def pack(self, meta, theta):
        return {"gain": float(1.0 + theta[0])}

    def unpack(self, params):
        return np.array([float(params["gain"]) - 1.0])

    def write(self, model, params, rec):
        k = float(params["gain"])
        if not k > 0:
            return super().write(model, params, rec)
        if "hysteresis" in model:
            model["hysteresis"] = scale_hysteresis(model["hysteresis"], k)
        if "static_gain_m_per_v" in model:
            model["static_gain_m_per_v"] = k * float(model["static_gain_m_per_v"])
        return "hysteresis" if "hysteresis" in model else "static_gain_m_per_v"
