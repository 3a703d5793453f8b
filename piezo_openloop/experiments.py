"""The identification experiments of the papers, run offline on a simulated plant.

The same offline chain as ``piezo-openloop simulate`` (every stage bypassed: the drive
voltage is the reference divided by the bypass gain), so these runs are what the node
graph would record for the same scenarios:

- hysteresis: unipolar triangles of 30, 60 and 90 V peak, 10 s period (bimorph paper);
- creep: a 30 V step held ``creep_hold_s`` (the paper holds 1200 s);
- dynamics: a 30 V step sampled at ``dynamics_rate_hz`` for the lightly damped mode.
"""

from __future__ import annotations

from piezo_openloop.io import RunData
from piezo_openloop.runconfig import resolve_run
from piezo_openloop.simulate import simulate_run

BYPASS = {
    s: {"enabled": False} for s in ("input_shaper", "creep_compensator", "hysteresis_inverse")
}


def _experiment(config: str, preset: str, seed: int, scenario: dict, rate: float | None) -> RunData:
    overrides = dict(BYPASS)
    overrides["plant_simulator"] = {"preset": preset, "seed": seed}
    overrides["reference_generator"] = {"scenario": scenario}
    if rate is not None:
        overrides["*"] = {"sample_rate_hz": rate}
    run = resolve_run(config, None, overrides)
    return simulate_run(run)


def identification_runs(
    config: str = "default",
    preset: str = "bimorph",
    seed: int = 1000,
    creep_hold_s: float = 300.0,
    dynamics_rate_hz: float = 10000.0,
) -> list[tuple[str, RunData]]:
    """Labelled (part, run) pairs for :func:`piezo_openloop.identify.identify_model`."""
    gain = resolve_run(config, None, BYPASS)["hysteresis_inverse"]["static_gain_m_per_v"]
    runs: list[tuple[str, RunData]] = []
    for i, volts in enumerate((30.0, 60.0, 90.0)):
        tri = {
            "type": "triangle",
            "amplitude_m": volts * gain,
            "frequency_hz": 0.1,
            "start_time_s": 0.0,
            "duration_s": 10.0,
        }
        runs.append(("hysteresis", _experiment(config, preset, seed + i, tri, None)))
    hold = {
        "type": "step",
        "amplitude_m": 30.0 * gain,
        "start_time_s": 1.0,
        "duration_s": creep_hold_s + 1.0,
    }
    runs.append(("creep", _experiment(config, preset, seed + 3, hold, None)))
    step = {"type": "step", "amplitude_m": 30.0 * gain, "start_time_s": 0.01, "duration_s": 0.2}
    runs.append(("dynamics", _experiment(config, preset, seed + 4, step, dynamics_rate_hz)))
    return runs
