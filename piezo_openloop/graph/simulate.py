"""The node graph's chain offline (no ROS): the same blocks, the same samples.

reference -> input shaper -> creep compensator -> hysteresis inverse -> driver -> plant,
built by :mod:`piezo_openloop.graph.chain` from the resolved run parameters, so a topic-level
run and this offline run of the same configuration agree sample for sample.
:func:`open_loop_chain` runs the stages and the driver on an array (the ``feedforward``
command's whole work); :func:`simulate_run` adds the reference and the plant.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from piezo_openloop.core.reference import (
    reference_signal,
    sample_count,
    sample_times,
    stamp_offsets_ns,
)
from piezo_openloop.graph.chain import BUILDERS, build_driver, build_plant
from piezo_openloop.graph.runconfig import RunParams
from piezo_openloop.io import RunData
from piezo_openloop.params.schema import subtree
from piezo_openloop.registry import NODES, STAGES

#: the signal (topic basename, RunData field) each open-loop stage publishes
STAGE_OUTPUTS = {s: NODES[s].publishes[0] for s in STAGES}


def open_loop_chain(
    run: RunParams, reference: Sequence[float] | np.ndarray, channel: int = 0
) -> dict[str, np.ndarray]:
    """The open-loop chain of a resolved run on channel ``channel``'s reference (m),
    offline (each channel may have its own model files).

    The stages (input shaper, creep compensator, hysteresis inverse; a bypassed stage
    passes its input on) and the actuator driver, each a fresh block built from the
    run's parameters as its node builds it, run in chain order.  Returns the signal
    after each, by topic name: ``shaped_reference``, ``creep_compensated_reference``
    (m), ``voltage_command`` and ``drive_voltage`` (V).
    """
    x = np.asarray(reference, dtype=float)
    out: dict[str, np.ndarray] = {}
    for stage in STAGES:
        x = BUILDERS[stage](run[stage], channel).process(x)
        out[STAGE_OUTPUTS[stage]] = x
    out["drive_voltage"] = build_driver(run["actuator_driver"]).process(x)
    return out


def simulate_channels(run: RunParams, t0_ns: int = 0) -> list[RunData]:
    """Every channel of a resolved run (``channels``), each with its own models
    (``channel_model_files``) and plant (``channel_presets``, seed + channel)."""
    names = run["reference_generator"]["channels"]
    return [simulate_run(run, t0_ns, channel) for channel in range(len(names))]


def simulate_run(run: RunParams, t0_ns: int = 0, channel: int = 0) -> RunData:
    """Simulate one channel of a resolved run; stamps t0_ns + k / fs (exact ns grid).
    A closed-loop run (a ``pi_controller`` node) is the sampled PI loop instead."""
    if "pi_controller" in run:
        from piezo_openloop.graph.closed_loop import simulate_pi_run

        data = simulate_pi_run(run, run["pi_controller"], channel)
        data.t0_ns = int(t0_ns)
        return data
    gen = run["reference_generator"]
    fs = gen["sample_rate_hz"]
    scenario = subtree(gen, "scenario")
    n = sample_count(scenario, fs)
    # The generator publishes Python floats computed by the same function.
    reference = reference_signal(scenario, sample_times(n, fs))
    signals = {"reference": reference, **open_loop_chain(run, reference, channel)}
    drive = signals.pop("drive_voltage")
    plant = build_plant(run["plant_simulator"], channel)
    sim = plant.simulate(drive)
    displacement, temperature = sim["measured"], sim["temperature"]
    offsets_ns = stamp_offsets_ns(n, fs)
    return RunData(
        time=offsets_ns * 1e-9,
        drive_voltage=drive,
        displacement=displacement,
        temperature=temperature,
        channel=gen["channels"][channel],
        sample_rate_hz=fs,
        t0_ns=t0_ns,
        **signals,
    )
