"""The linear part L of the forward model in the model file (key ``linear``; no ROS import).

docs/models.md s.1 "Model file": dead time, amplifier (and sensor) lag and modes, the
unit-DC-gain filter L(z) = z^-d (1 - p) / (1 - p z^-1) sum_m s_m M_m(z) that
:mod:`piezo_openloop.identify.linear_fit` identifies, stored continuous-time so that it
runs at any sample period:

- ``delay_s``: the dead time d Ts (s);
- ``lag_s``: the first-order lag's time constant tau, p = exp(-Ts / tau) (s; 0: none);
- ``wn`` (rad/s), ``zeta``, ``shares``: one entry per mode, lowest first (shares sum 1).

``validate`` predicts through it (:mod:`piezo_openloop.identify.validation`), so step
edges are scored with the dead time and the lag; the chain inverts the lag in the shaper
(``shaper.lag_s``, :func:`piezo_openloop.core.shaping.lag_inverse_taps`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from piezo_openloop.identify.linear_fit import LinearDynamics


def linear_to_params(dyn: LinearDynamics) -> dict[str, Any]:
    """The ``linear`` section of ``dyn`` (module docstring; ROS 2 parameter types only)."""
    ts = dyn.sample_period
    lag_s = -ts / math.log(dyn.pole) if dyn.pole > 0 else 0.0
    return {
        "delay_s": float(dyn.delay * ts),
        "lag_s": float(lag_s),
        "wn": [float(w) for w, _ in dyn.modes],
        "zeta": [float(z) for _, z in dyn.modes],
        "shares": [float(s) for s in dyn.mode_shares()],
    }


def linear_from_params(params: Mapping[str, Any], sample_period: float) -> LinearDynamics:
    """L at ``sample_period`` (s) from a ``linear`` section (dead time rounded to samples);
    ValueError naming the key when a value is out of range."""
    try:
        delay_s, lag_s = float(params["delay_s"]), float(params["lag_s"])
        wn = [float(v) for v in params["wn"]]
        zeta = [float(v) for v in params["zeta"]]
        shares = [float(v) for v in params.get("shares", [1.0 / max(1, len(wn))] * len(wn))]
    except KeyError as exc:
        raise ValueError(f"linear.{exc.args[0]}: missing from the linear part") from None
    if not (delay_s >= 0 and lag_s >= 0):
        raise ValueError(f"linear.delay_s, lag_s: must be >= 0 (s), got {delay_s}, {lag_s}")
    if not (len(wn) == len(zeta) == len(shares)) or any(w <= 0 for w in wn):
        raise ValueError("linear.wn: one positive wn, zeta and share per mode")
    pole = math.exp(-sample_period / lag_s) if lag_s > 0 else 0.0
    return LinearDynamics(
        sample_period,
        round(delay_s / sample_period),
        pole,
        tuple(zip(wn, zeta, strict=True)),
        tuple(shares),
    )


__all__ = ["linear_from_params", "linear_to_params"]
