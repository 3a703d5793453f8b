"""The thesis's closed-loop PI baseline as a run: parameters, factory, offline loop (no ROS).

The ``pi_controller`` node replaces the open-loop chain (input shaper, creep compensator,
hysteresis inverse): it subscribes ``reference`` and ``displacement`` and publishes
``voltage_command``, which goes through the ``actuator_driver`` to the actuator.  Control
law (thesis eqs. 3.1, 3.11, 3.28; :class:`piezo_openloop.core.feedback.PIController`):

    u(k) = Kp e(k) + Ki I(k) + ff r(k),  e(k) = r(k) - y(k-1),  u clipped to [u_min, u_max]

with conditional-integration anti-windup at the limits.  ``y(k-1)`` is the displacement
measured after the previous drive sample: the one-sample delay of a sampled loop, as in
:func:`piezo_openloop.core.feedback.simulate_closed_loop`.

:data:`piezo_openloop.params.schema.PI_CONTROLLER` is the node's parameter schema;
:func:`pi_params` validates a mapping against it, :func:`build_pi_controller` makes one
controller per channel,
and :func:`simulate_pi_run` runs generator -> PI -> driver -> plant offline, the same
blocks sample for sample as the node graph in lockstep pairing.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core.feedback import PIController
from piezo_openloop.core.phs import THESIS_PHS_PARAMS
from piezo_openloop.params.files import ParamsError, flatten, load_params
from piezo_openloop.params.resources import resolve_config
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import validate

NODE_NAME = "pi_controller"

# Thesis eq. 3.28: V* = (k / alpha) r, the voltage that holds q = r with Q_i = 0 (V/m).
THESIS_FEEDFORWARD_GAIN = THESIS_PHS_PARAMS["k"] / THESIS_PHS_PARAMS["alpha"]


def pi_params(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Validate nested or flat ``pi_controller`` parameters; flat values with defaults.

    Raises ParamsError naming the parameter at fault (unknown names included).
    """
    return validate(NODE_NAME, raw)


def load_pi_params(
    config: str | Path = "closed_loop_pi", overrides: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The ``pi_controller`` parameters of a run configuration (path or name in config/),
    with nested ``overrides`` on top, validated (:func:`pi_params`)."""
    raw = load_params(resolve_config(config), NODE_NAME)
    flat = {**flatten(raw), **flatten(dict(overrides or {}))}
    return pi_params(flat)


def build_pi_controller(params: Mapping[str, Any]) -> PIController:
    """One channel's PI controller from validated ``pi_controller`` parameters.

    Sample period 1 / sample_rate_hz (s); gains in V/m and V/(m s); limits in V.
    """
    return PIController(
        kp=params["kp"],
        ki=params["ki"],
        sample_period=1.0 / params["sample_rate_hz"],
        u_min=params["u_min"],
        u_max=params["u_max"],
        feedforward_gain=params["feedforward_gain"],
        anti_windup=params["anti_windup"],
    )


def simulate_pi_run(run: Mapping[str, Mapping[str, Any]], pi: Mapping[str, Any], channel: int = 0):
    """Offline closed loop of a resolved run: generator -> PI -> driver -> plant.

    ``run``: :func:`piezo_openloop.graph.runconfig.resolve_run` output (its reference_generator,
    actuator_driver and plant_simulator are used; the chain stages are not).  ``pi``:
    validated ``pi_controller`` parameters.  Returns a RunData (reference m,
    voltage_command V = PI output, drive_voltage V, displacement m, temperature degC).
    """
    from piezo_openloop.core.feedback import simulate_closed_loop
    from piezo_openloop.core.reference import (
        reference_signal,
        sample_count,
        sample_times,
        stamp_offsets_ns,
    )
    from piezo_openloop.graph.chain import build_driver, build_plant
    from piezo_openloop.io import RunData

    gen = run["reference_generator"]
    fs = gen["sample_rate_hz"]
    if pi["sample_rate_hz"] != fs:
        raise ParamsError(
            f"parameter 'sample_rate_hz': pi_controller has {pi['sample_rate_hz']} Hz, "
            f"the run {fs} Hz"
        )
    scenario = subtree(gen, "scenario")
    n = sample_count(scenario, fs)
    reference = reference_signal(scenario, sample_times(n, fs))
    driver = build_driver(run["actuator_driver"])
    plant = build_plant(run["plant_simulator"], channel)
    drive = np.empty(n)
    temperature = np.empty(n)
    k = 0

    def plant_step(u: float) -> float:
        nonlocal k
        v = driver.step(u)
        y = plant.step(v)
        drive[k] = v
        temperature[k] = plant.temperature
        k += 1
        return y

    u, y = simulate_closed_loop(
        build_pi_controller(pi), plant_step, reference, pi["initial_measurement_m"]
    )
    return RunData(
        time=stamp_offsets_ns(n, fs) * 1e-9,
        reference=reference,
        voltage_command=u,
        drive_voltage=drive,
        displacement=y,
        temperature=temperature,
        channel=gen["channels"][channel],
        sample_rate_hz=fs,
    )
