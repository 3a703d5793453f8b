"""The experiments of the papers, run offline on a simulated plant (no ROS import).

Open-loop experiments use the same offline chain as ``piezo-openloop simulate``
(:func:`piezo_openloop.graph.simulate.simulate_run`), so they are what the node graph would
record for the same scenarios.  With every stage bypassed the drive voltage is the
reference divided by the bypass gain:

- hysteresis: unipolar triangles of 30, 60 and 90 V peak, 10 s period (bimorph paper),
  three separate recordings, each from rest; a sine of 40 V amplitude at 0.1 Hz
  (cantilever paper: :func:`bipolar_sine`, or 0 -> 40 V -> 0 with :func:`sine`);
  optionally the same triangles continued below 0 V (0 -> peak -> -undershoot -> 0), for
  a compensator that has to drive there (the bimorph's falling branch ends above 0 um
  at 0 V, so its compensated triangles need down to about -16 V);
- creep: a 30 V step held ``creep_hold_s`` (the bimorph paper holds 1200 s);
- dynamics: a 30 V step sampled at ``dynamics_rate_hz`` for the lightly damped mode.

:func:`closed_loop_hold_runs` are the calibration runs of the bimorph creep controller
(docs/models.md s.3): a slowing integral loop
(:class:`~piezo_openloop.core.feedback.SlowingIntegralController`) holds the simulated
displacement at 6, 12, ..., 120 um and the drive voltage is recorded.
:func:`compensated_run` runs the identified chain on any scenario.  SI units.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.feedback import (
    PIDController,
    SlowingIntegralController,
    simulate_closed_loop,
)
from piezo_openloop.graph.chain import build_plant
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.io import RunData
from piezo_openloop.registry import STAGES

BYPASS = {s: {"enabled": False} for s in STAGES}
#: separate recordings get stamps this far apart (ns), so identification never joins them
RECORDING_GAP_NS = 3_600_000_000_000
#: hold targets of the bimorph paper's creep controller calibration (m)
HOLD_TARGETS_M = tuple(6e-6 * k for k in range(1, 21))

# Identification options that suit each preset's plant (IdentifyOptions fields): the
# bimorph's rising and falling branches have shapes of their own (shaped PI), its creep
# spans four decades.
IDENTIFY_OPTIONS: dict[str, dict[str, object]] = {
    "bimorph": {"hysteresis_model": "shaped_pi", "creep_elements": 6},
}
#: per preset, how far (V) the extra identification triangles go below 0 V (default 0)
UNDERSHOOT_V: dict[str, float] = {"bimorph": 15.0}
#: the bimorph amplifier's own output floor, for runs that drive below 0 V (V)
NEGATIVE_DRIVE = {"v_min": -30.0, "v_max": 100.0}
#: a driver floor of 0 V (the ceiling stays the configuration's): what a unipolar amplifier
#: allows, for the runs that show what the negative drive buys (V)
ZERO_FLOOR_DRIVE = {"v_min": 0.0}
#: the cantilever amplifier's +-150 V, for its bipolar sines (V)
BIPOLAR_DRIVE = {"v_min": -150.0, "v_max": 150.0}
HYSTERESIS_SCENARIOS = ("triangle", "sine", "bipolar_sine")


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
    driver_limits: Mapping[str, float] | None = None,
) -> RunData:
    """``scenario`` (reference in m) with every stage bypassed: V = y_r / bypass gain.

    ``driver_limits``: e.g. :data:`NEGATIVE_DRIVE` (V) for a run below 0 V.
    """
    overrides: dict[str, Any] = dict(BYPASS)
    overrides["plant_simulator"] = {"preset": preset, "seed": seed}
    overrides["reference_generator"] = {"scenario": dict(scenario)}
    if driver_limits:
        overrides["actuator_driver"] = {"limits": dict(driver_limits)}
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
    """``scenario`` through the chain with the identified model (docs/models.md s.1).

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


def undershoot_triangle(
    peak_m: float, undershoot_m: float, frequency_hz: float = 0.1
) -> dict[str, Any]:
    """0 -> ``peak_m`` -> -``undershoot_m`` -> 0 (m): the rise and the fall of
    :func:`triangle` (half a period each, the fall steeper), then back to 0 at the
    rising rate."""
    half = 0.5 / float(frequency_hz)
    back = half * float(undershoot_m) / float(peak_m)
    return {
        "type": "piecewise_linear",
        "times_s": [0.0, half, 2 * half, 2 * half + back],
        "levels_m": [0.0, float(peak_m), -float(undershoot_m), 0.0],
        "start_time_s": 0.0,
        "duration_s": 2 * half + back,
    }


def bipolar_sine(amplitude_m: float, frequency_hz: float, periods: float = 1.0) -> dict[str, Any]:
    """``amplitude_m`` sin(2 pi f t) from t = 0 (m): 0 -> +A -> -A -> 0 per period (the
    cantilever paper's sine of 40 V amplitude); a one-component multisine."""
    return {
        "type": "multisine",
        "amplitude_m": float(amplitude_m),
        "frequencies_hz": [float(frequency_hz)],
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
    undershoot_v: float | None = None,
) -> list[tuple[str, RunData]]:
    """Labelled (part, run) pairs for :func:`piezo_openloop.identify.identify_model`.

    Hysteresis: one run per peak (V), each from rest and stamped as a separate
    recording, ``hysteresis_scenario`` "triangle" (10 s period, bimorph paper), "sine"
    (0.1 Hz, 0 -> peak -> 0) or "bipolar_sine" (0.1 Hz, amplitude = peak, two periods,
    driver :data:`BIPOLAR_DRIVE`: the cantilever paper's 40 V sine); with
    ``undershoot_v`` > 0 (V; None: the preset's :data:`UNDERSHOOT_V`, else 0) one more
    triangle run per peak that continues to
    -``undershoot_v`` (:func:`undershoot_triangle`, driver floor :data:`NEGATIVE_DRIVE`);
    creep: a ``step_v`` step held ``creep_hold_s``; dynamics: the same step, 0.2 s at
    ``dynamics_rate_hz``.
    """
    if hysteresis_scenario not in HYSTERESIS_SCENARIOS:
        raise ValueError(
            f"hysteresis_scenario: one of {HYSTERESIS_SCENARIOS}, got {hysteresis_scenario!r}"
        )
    under = UNDERSHOOT_V.get(preset, 0.0) if undershoot_v is None else float(undershoot_v)
    if not 0.0 <= under <= -NEGATIVE_DRIVE["v_min"]:
        raise ValueError(
            f"undershoot_v: must be within 0..{-NEGATIVE_DRIVE['v_min']:g} V, got {undershoot_v!r}"
        )
    gain = bypass_gain(config)
    runs: list[tuple[str, RunData]] = []
    for i, volts in enumerate(hysteresis_peaks_v):
        limits = None
        if hysteresis_scenario == "triangle":
            scen = triangle(volts * gain)
        elif hysteresis_scenario == "sine":
            scen = sine(volts * gain, 0.1)
        else:
            scen, limits = bipolar_sine(volts * gain, 0.1, 2), BIPOLAR_DRIVE
        run = open_loop_run(
            scen, config, preset, seed + i, t0_ns=i * RECORDING_GAP_NS, driver_limits=limits
        )
        runs.append(("hysteresis", run))
    if under > 0:
        for volts in hysteresis_peaks_v:
            k = len(runs)
            scen = undershoot_triangle(volts * gain, under * gain)
            run = open_loop_run(
                scen, config, preset, seed + k, t0_ns=k * RECORDING_GAP_NS,
                driver_limits=NEGATIVE_DRIVE,
            )  # fmt: skip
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


def hold_controller(
    sample_rate_hz: float, plant_gain_m_per_v: float = 120e-6 / 90.0
) -> SlowingIntegralController:
    """The calibration-hold loop: integral action, time constant max(20 ms, t / 10).

    Within the bimorph amplifier's -30..150 V.  A per-sample PID (:func:`hold_pid`) holds
    the displacement as closely but chatters on the sensor noise, which ratchets the
    Bouc-Wen plant (docs/models.md s.3 needs a hold voltage a smooth law can replay).
    """
    return SlowingIntegralController(
        1.0 / float(sample_rate_hz), plant_gain_m_per_v, 0.1, 0.02, -30.0, 150.0
    )


def closed_loop_hold_runs(
    targets_m: Sequence[float] = HOLD_TARGETS_M,
    hold_s: float = 1200.0,
    preset: str = "bimorph",
    seed: int = 3000,
    sample_rate_hz: float = 100.0,
    config: str = "default",
    controller: Callable[[float], Any] | None = None,
) -> list[RunData]:
    """Closed-loop hold experiments of the bimorph creep controller (docs/models.md s.3).

    For each target d (m) the plant starts at rest, the reference steps to d at t = 0
    and the hold loop (``controller(sample_rate_hz)``, default :func:`hold_controller`;
    e.g. :func:`hold_pid` for comparison) holds the simulated measured displacement there for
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
        ctrl = (controller or hold_controller)(sample_rate_hz)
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
