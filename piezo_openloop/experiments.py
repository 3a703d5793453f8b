"""The experiments of the papers, run offline on a simulated plant (no ROS import).

Open-loop experiments use the same offline chain as ``piezo-openloop simulate``
(:func:`piezo_openloop.simulate.simulate_run`), so they are what the node graph would
record for the same scenarios.  With every stage bypassed the drive voltage is the
reference divided by the bypass gain:

- hysteresis: unipolar triangles of 30, 60 and 90 V peak, 10 s period (bimorph paper),
  three separate recordings, each from rest; a 40 V sine at 0.1 Hz (cantilever paper);
- creep: a 30 V step held ``creep_hold_s`` (the bimorph paper holds 1200 s);
- dynamics: a 30 V step sampled at ``dynamics_rate_hz`` for the lightly damped mode.

:func:`closed_loop_hold_runs` are the calibration runs of the bimorph creep controller
(MODELS.md s.3): a PID (:class:`~piezo_openloop.core.feedback.PIDController`) holds the
simulated displacement at 6, 12, ..., 120 um and the drive voltage is recorded.
:func:`compensated_run` runs the identified chain on any scenario.  SI units.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.chain import build_plant
from piezo_openloop.core.feedback import PIDController, simulate_closed_loop
from piezo_openloop.io import RunData
from piezo_openloop.runconfig import resolve_run
from piezo_openloop.simulate import simulate_run

BYPASS = {
    s: {"enabled": False} for s in ("input_shaper", "creep_compensator", "hysteresis_inverse")
}
#: separate recordings get stamps this far apart (ns), so identification never joins them
RECORDING_GAP_NS = 3_600_000_000_000
#: hold targets of the bimorph paper's creep controller calibration (m)
HOLD_TARGETS_M = tuple(6e-6 * k for k in range(1, 21))

# Identification options that suit each preset's plant (IdentifyOptions fields): the
# bimorph's loop is asymmetric (Kuhnen's modified PI), its creep spans four decades.
IDENTIFY_OPTIONS: dict[str, dict[str, object]] = {
    "bimorph": {"asymmetric": True, "creep_elements": 6},
}


def bypass_gain(config: str = "default") -> float:
    """The open-loop gain (m/V) the bypassed hysteresis stage divides by."""
    return float(resolve_run(config, None, BYPASS)["hysteresis_inverse"]["static_gain_m_per_v"])


def open_loop_run(
    scenario: Mapping[str, Any],
    config: str = "default",
    preset: str = "bimorph",
    seed: int = 1000,
    sample_rate_hz: float | None = None,
    t0_ns: int = 0,
) -> RunData:
    """``scenario`` (reference in m) with every stage bypassed: V = y_r / bypass gain."""
    overrides: dict[str, Any] = dict(BYPASS)
    overrides["plant_simulator"] = {"preset": preset, "seed": seed}
    overrides["reference_generator"] = {"scenario": dict(scenario)}
    if sample_rate_hz is not None:
        overrides["*"] = {"sample_rate_hz": float(sample_rate_hz)}
    return simulate_run(resolve_run(config, None, overrides), t0_ns=t0_ns)


def compensated_run(
    model_params: Mapping[str, Any],
    scenario: Mapping[str, Any],
    config: str = "default",
    preset: str = "bimorph",
    seed: int = 2000,
    sample_rate_hz: float | None = None,
    stages: Sequence[str] = ("shaper", "creep", "hysteresis"),
    driver_limits: Mapping[str, float] | None = None,
    plant: Mapping[str, Any] | None = None,
) -> RunData:
    """``scenario`` through the chain with the identified model (MODELS.md s.1).

    ``model_params``: an identified model's params (``hysteresis``, ``creep``,
    ``shaper``, ``static_gain_m_per_v``); ``stages``: which of shaper, creep,
    hysteresis run (the others are bypassed; a bypassed hysteresis stage divides by
    ``static_gain_m_per_v``).  ``driver_limits``: e.g. ``{"v_min": -30.0}`` (V).
    ``plant``: ``plant.*`` overrides merged over the preset (e.g. one effect switched
    off, for diagnosis).
    """
    unknown = set(stages) - {"shaper", "creep", "hysteresis"}
    if unknown:
        raise ValueError(f"stages: unknown stage(s) {sorted(unknown)}")
    key = {
        "shaper": "input_shaper",
        "creep": "creep_compensator",
        "hysteresis": "hysteresis_inverse",
    }
    overrides: dict[str, Any] = {}
    for stage, node in key.items():
        if stage in stages:
            overrides[node] = {stage: dict(model_params[stage])}
        else:
            overrides[node] = {"enabled": False}
    overrides["hysteresis_inverse"]["static_gain_m_per_v"] = float(
        model_params["static_gain_m_per_v"]
    )
    overrides["plant_simulator"] = {"preset": preset, "seed": seed}
    if plant:
        overrides["plant_simulator"]["plant"] = dict(plant)
    overrides["reference_generator"] = {"scenario": dict(scenario)}
    if driver_limits:
        overrides["actuator_driver"] = {"limits": dict(driver_limits)}
    if sample_rate_hz is not None:
        overrides["*"] = {"sample_rate_hz": float(sample_rate_hz)}
    return simulate_run(resolve_run(config, None, overrides))


def triangle(peak_m: float, periods: int = 1, frequency_hz: float = 0.1) -> dict[str, Any]:
    """Unipolar triangle 0 -> ``peak_m`` -> 0 (m), ``periods`` periods from t = 0."""
    return {
        "type": "triangle",
        "amplitude_m": float(peak_m),
        "frequency_hz": float(frequency_hz),
        "start_time_s": 0.0,
        "duration_s": periods / frequency_hz,
    }


def sine(peak_m: float, frequency_hz: float, periods: float = 1.0) -> dict[str, Any]:
    """Sine from 0 to ``peak_m`` and back (m, zero slope at the start), ``periods`` long."""
    return {
        "type": "sine",
        "amplitude_m": float(peak_m),
        "frequency_hz": float(frequency_hz),
        "start_time_s": 0.0,
        "duration_s": periods / frequency_hz,
    }


def step(size_m: float, hold_s: float, start_s: float = 0.01) -> dict[str, Any]:
    """Step of ``size_m`` (m) at ``start_s`` held ``hold_s`` (s)."""
    return {
        "type": "step",
        "amplitude_m": float(size_m),
        "start_time_s": float(start_s),
        "duration_s": float(start_s + hold_s),
    }


def identification_runs(
    config: str = "default",
    preset: str = "bimorph",
    seed: int = 1000,
    creep_hold_s: float = 300.0,
    dynamics_rate_hz: float = 10000.0,
    hysteresis_peaks_v: Sequence[float] = (30.0, 60.0, 90.0),
    step_v: float = 30.0,
    hysteresis_scenario: str = "triangle",
) -> list[tuple[str, RunData]]:
    """Labelled (part, run) pairs for :func:`piezo_openloop.identify.identify_model`.

    Hysteresis: one run per peak (V), each from rest and stamped as a separate
    recording, ``hysteresis_scenario`` "triangle" (10 s period, bimorph paper) or
    "sine" (0.1 Hz, cantilever paper); creep: a ``step_v`` step held ``creep_hold_s``;
    dynamics: the same step, 0.2 s at ``dynamics_rate_hz``.
    """
    if hysteresis_scenario not in ("triangle", "sine"):
        raise ValueError(f"hysteresis_scenario: 'triangle' or 'sine', got {hysteresis_scenario!r}")
    gain = bypass_gain(config)
    runs: list[tuple[str, RunData]] = []
    shape = triangle if hysteresis_scenario == "triangle" else sine
    for i, volts in enumerate(hysteresis_peaks_v):
        scen = shape(volts * gain) if shape is triangle else sine(volts * gain, 0.1)
        run = open_loop_run(scen, config, preset, seed + i, t0_ns=i * RECORDING_GAP_NS)
        runs.append(("hysteresis", run))
    n = len(runs)
    hold = step(step_v * gain, creep_hold_s, 1.0)
    runs.append(
        ("creep", open_loop_run(hold, config, preset, seed + n, t0_ns=n * RECORDING_GAP_NS))
    )
    fast = step(step_v * gain, 0.19, 0.01)
    runs.append(
        (
            "dynamics",
            open_loop_run(
                fast, config, preset, seed + n + 1, dynamics_rate_hz, (n + 1) * RECORDING_GAP_NS
            ),
        )
    )
    return runs


def hold_pid(
    sample_rate_hz: float, plant_gain_m_per_v: float = 120e-6 / 90.0, u_max: float = 150.0
) -> PIDController:
    """PID for the calibration holds, tuned per sample for a plant gain (m/V).

    Integral gain 0.5 / (Ts k) (the integrator closes half the error per sample, about
    2 samples time constant), Kp 0.2 / k, a small filtered derivative; output
    within the bimorph amplifier's -30..150 V.  kp V/m, ki V/(m s), kd V s/m.
    """
    ts = 1.0 / float(sample_rate_hz)
    k = float(plant_gain_m_per_v)
    return PIDController(
        kp=0.2 / k,
        ki=0.5 / (ts * k),
        kd=0.02 * ts / k,
        sample_period=ts,
        u_min=-30.0,
        u_max=u_max,
        derivative_filter_tau=2 * ts,
    )


def closed_loop_hold_runs(
    targets_m: Sequence[float] = HOLD_TARGETS_M,
    hold_s: float = 1200.0,
    preset: str = "bimorph",
    seed: int = 3000,
    sample_rate_hz: float = 100.0,
    config: str = "default",
) -> list[RunData]:
    """Closed-loop hold experiments of the bimorph creep controller (MODELS.md s.3).

    For each target d (m) the plant starts at rest, the reference steps to d at t = 0
    and a PID (:func:`hold_pid`) holds the simulated measured displacement there for
    ``hold_s`` (s): :func:`~piezo_openloop.core.feedback.simulate_closed_loop` on the
    plant's ``step``.  Each RunData holds reference (m), drive_voltage (V) and
    displacement (m).  ``sample_rate_hz`` is lower than the 1 kHz of the paper to keep
    the per-sample loop short; the creep law only needs t0 = 0.05 s resolved.
    """
    overrides = {"plant_simulator": {"preset": preset}, "*": {"sample_rate_hz": sample_rate_hz}}
    run = resolve_run(config, None, overrides)
    n = round(hold_s * sample_rate_hz)
    out = []
    for i, d in enumerate(targets_m):
        params = dict(run["plant_simulator"], seed=seed + i)
        plant = build_plant(params)
        ctrl = hold_pid(sample_rate_hz)
        ref = np.full(n, float(d))
        u, y = simulate_closed_loop(ctrl, plant.step, ref)
        out.append(
            RunData(
                time=np.arange(n) / sample_rate_hz,
                reference=ref,
                drive_voltage=u,
                displacement=y,
                sample_rate_hz=sample_rate_hz,
                t0_ns=i * RECORDING_GAP_NS,
                source=f"hold {1e6 * d:.0f} um",
            )
        )
    return out
