"""Check a resolved run before anything starts (no ROS import): every block the graph and
the offline chain will build is built once here, and the scenario is evaluated, so a bad
value is one :class:`~piezo_openloop.errors.ParamsError` naming the node and parameter,
never a traceback in a node's log beside a valid-looking empty bag."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from piezo_openloop.errors import ParamsError
from piezo_openloop.graph.chain import BUILDERS, build_driver, build_plant
from piezo_openloop.params.schema import subtree

#: samples of the scenario the pre-start check evaluates at most, in three parts: the
#: first, the last and an even spread over the run (memory and time bounded, however
#: long the run)
CHECK_SAMPLES = 3 * 65536


def check_scenario(gen: Mapping[str, Any]) -> int:
    """The reference generator's scenario: valid fields, playable at the run's sample rate
    (nothing above fs/2, no event after the end), a finite signal; its length n.

    Finiteness is checked on at most :data:`CHECK_SAMPLES` samples (the first, the last
    and an even spread: the scenarios' arguments grow with time, so the last samples are
    where an overflow shows), never the whole run in memory."""
    import numpy as np

    from piezo_openloop.core.reference import (
        check_rate_and_events,
        reference_signal,
        sample_count,
        sample_times,
    )

    scenario = subtree(gen, "scenario")
    fs = gen["sample_rate_hz"]
    try:
        n = sample_count(scenario, fs)
        if n < 1:
            raise ValueError(
                f"scenario.duration_s: {scenario.get('duration_s')} s at {fs:g} Hz is no sample"
            )
        check_rate_and_events(scenario, fs)
        part = CHECK_SAMPLES // 3
        if n <= CHECK_SAMPLES:
            parts = [sample_times(n, fs)]
        else:
            spread = np.unique(np.linspace(0, n - 1, part).round()).astype(float) / fs
            parts = [sample_times(part, fs), sample_times(part, fs, first=n - part), spread]
        finite = all(np.all(np.isfinite(reference_signal(scenario, t))) for t in parts)
    except (KeyError, ValueError, TypeError) as exc:
        raise ParamsError(f"reference_generator: {exc}") from None
    if not finite:
        raise ParamsError("reference_generator: the scenario gives non-finite reference values")
    return n


def check_run(run: Mapping[str, Mapping[str, Any]]) -> None:
    """Build every block of ``run`` once (ParamsError on the first bad value).  A scenario
    of any length is accepted: the generator node and ``simulate`` both stream it
    (:class:`piezo_openloop.core.stream.ReferenceStream`), memory does not grow with it."""
    if "reference_generator" in run:
        check_scenario(run["reference_generator"])
    for stage, build in BUILDERS.items():
        if stage in run:
            build(run[stage])
    if "actuator_driver" in run:
        build_driver(run["actuator_driver"])
    if "plant_simulator" in run:
        build_plant(run["plant_simulator"])


def protection_warnings(run: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Configuration values that switch the actuator's protection off: no watchdog, no
    frequency guard, or voltage limits beyond the simulated preset's amplifier."""
    p = run.get("actuator_driver")
    if p is None:
        return []
    out = driver_warnings(p)
    plant = run.get("plant_simulator")
    if plant is not None:
        try:
            from piezo_openloop.params.files import load_params
            from piezo_openloop.plant.presets import preset_path

            tree = load_params(preset_path(plant["preset"]))
            electronics = tree.get("plant", {}).get("electronics", {})
        except (ValueError, OSError, AttributeError):
            electronics = {}
        lo, hi = electronics.get("output_min_v"), electronics.get("output_max_v")
        if hi is not None and p["limits.v_max"] > hi:
            out.append(
                f"actuator_driver: limits.v_max = {p['limits.v_max']:g} V is beyond the "
                f"'{plant['preset']}' amplifier's {hi:g} V"
            )
        if lo is not None and p["limits.v_min"] < lo:
            out.append(
                f"actuator_driver: limits.v_min = {p['limits.v_min']:g} V is beyond the "
                f"'{plant['preset']}' amplifier's {lo:g} V"
            )
    return out


def driver_warnings(p: Mapping[str, Any]) -> list[str]:
    """The driver's own protection switched off (watchdog, frequency guard)."""
    out = []
    if not p["watchdog_timeout_s"]:
        out.append(
            "actuator_driver: watchdog_timeout_s = 0: no watchdog, a stalled command "
            "stream holds the last voltage"
        )
    if not (p["limits.max_frequency_hz"] and p["limits.max_amplitude_v"]):
        out.append(
            "actuator_driver: the frequency guard is off (limits.max_frequency_hz or "
            "limits.max_amplitude_v = 0): nothing refuses an oscillation at the mode"
        )
    return out
