"""``thermal_drift``: displacement that follows the temperature channel."""

from __future__ import annotations

import numpy as np

from piezo_openloop.diagnose.effects.base import LinearEffect
from piezo_openloop.diagnose.evidence import _result, _z


class ThermalDrift(LinearEffect):
    """Displacement that follows the temperature channel: y' = (1 + g dT) y + o dT,
    dT = T - T(0) (the plant's thermal law).  No compensator stage reads a temperature:
    written under ``diagnosed.thermal_drift`` (reference_c degC, gain_per_k 1/K,
    offset_m_per_k m/K)."""

    beyond_static = True
    name = "thermal_drift"
    stage = "thermal_drift"
    summary = "follows the temperature channel"
    not_compensable = "no stage reads a temperature"
    action = (
        "hold the actuator's temperature (no stage reads one), or record displacement and "
        "temperature at a constant drive over the operating temperature range and identify "
        "the model at the operating temperature"
    )

    def available(self, rec):
        temp = rec.temperature
        if temp is None or not np.all(np.isfinite(temp)) or np.ptp(temp) <= 0:
            return "no varying temperature channel"
        return None

    def design(self, x, rec):
        return {"reference_c": float(rec.temperature[0])}

    def regressors(self, x, rec, meta):
        dt = rec.temperature - float(meta["reference_c"])
        return [x * dt, dt]

    def pack(self, meta, theta):
        return {**meta, "gain_per_k": float(theta[0]), "offset_m_per_k": float(theta[1])}

    def unpack(self, params):
        return np.array([float(params["gain_per_k"]), float(params["offset_m_per_k"])])

    def signature(self, t, v, r, y_hat, change, temperature, params, fs):
        if temperature is None:
            return super().signature(t, v, r, y_hat, change, temperature, params, fs)
        c, z = _z(r, change)  # change = (g y + o) dT: the temperature-driven term
        return _result("correlation with the temperature term", c, z)
