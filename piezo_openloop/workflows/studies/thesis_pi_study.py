"""The thesis PI study's runs (:mod:`.thesis_pi`, issue 8): the test cases, one offline
run per (preset, system, case), its figures, and the whole study.

Steps of 30/70/110 um, sines 0..110 um at 1, 50, 100 Hz and 0..15 um at 150 Hz (thesis
s.4.2); the PI loops closed sample by sample, the model systems through the open-loop
graph.  Figures: overshoot %, 2 % settling time (ms), errors (um, % of the peak
reference), fit %, peak drive (V).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.core.pi_design import THESIS_DESIGN1_GAINS, THESIS_DESIGN2_GAINS
from piezo_openloop.graph.closed_loop import (
    THESIS_FEEDFORWARD_GAIN,
    load_pi_params,
    simulate_pi_run,
)
from piezo_openloop.io import RunData
from piezo_openloop.params.files import plain_values
from piezo_openloop.registry import STAGES

CONFIG = "closed_loop_pi"
PRESETS = ("thesis_phs", "thesis_bw")
SYSTEMS: dict[str, str] = {
    "open_loop": "uncompensated open loop, V = r / k_static (identified gain)",
    "chain": "open-loop chain (shaper + creep + PI inverse, identified)",
    "pi1": "PI design 1 (eq. 3.14, reduced PHS model)",
    "pi2": "PI design 2 (eq. 3.16, step model); + feedforward k/alpha on sines",
    "pi2_noff": "PI design 2 without feedforward",
}
MODEL_SYSTEMS = ("open_loop", "chain")
STEP_AMPLITUDES_M = (30e-6, 70e-6, 110e-6)
SINES = ((1.0, 110e-6), (50.0, 110e-6), (100.0, 110e-6), (150.0, 15e-6))  # (Hz, m peak)
STEP_START_S = 0.01
COLUMNS = (
    "overshoot_pct",
    "settling_ms",
    "final_error_um",
    "error_max_um",
    "error_rms_um",
    "error_pct",
    "fit_pct",
    "drive_max_v",
)


@dataclass(frozen=True)
class Case:
    """One test signal: ``kind`` step | sine, ``scenario`` the generator's scenario.*
    mapping, metrics from ``t_eval`` (s) on (sines; the step start for steps)."""

    name: str
    kind: str
    scenario: dict[str, Any]
    t_eval: float
    amplitude_m: float


def thesis_cases(step_hold_s: float = 0.2, sine_periods: int = 3) -> list[Case]:
    """The thesis's test signals.  Steps at STEP_START_S held ``step_hold_s`` (s); sines
    from 0 (zero slope) for ``sine_periods`` periods (>= 2), scored after the first."""
    if not step_hold_s > 0:
        raise ValueError(f"step_hold_s must be > 0 s, got {step_hold_s!r}")
    if int(sine_periods) < 2:
        raise ValueError(f"sine_periods must be >= 2 (the first is not scored), got {sine_periods}")
    cases = [
        Case(
            f"step {a * 1e6:.0f} um",
            "step",
            {
                "type": "step",
                "amplitude_m": a,
                "start_time_s": STEP_START_S,
                "duration_s": STEP_START_S + step_hold_s,
            },
            STEP_START_S,
            a,
        )
        for a in STEP_AMPLITUDES_M
    ]
    for f, a in SINES:
        scenario = {
            "type": "sine",
            "amplitude_m": a,
            "frequency_hz": f,
            "start_time_s": 0.0,
            "duration_s": int(sine_periods) / f,
        }
        cases.append(Case(f"sine {f:g} Hz {a * 1e6:.0f} um", "sine", scenario, 1.0 / f, a))
    return cases


def identify_preset(preset: str, seed: int = 1000, creep_hold_s: float = 120.0) -> dict[str, Any]:
    """Model parameters (identify_model(...).params) of ``preset`` from the paper
    experiments run offline at 1 kHz (dynamics at 10 kHz) with noise seed ``seed``."""
    from piezo_openloop.identify import identify_model
    from piezo_openloop.workflows.experiments import identification_runs

    runs = identification_runs("default", preset, seed, creep_hold_s, 10000.0)
    return plain_values(identify_model(runs).params)


def _stage_overrides(system: str, model: Mapping[str, Any] | None) -> dict[str, Any]:
    if model is None:
        raise ValueError(f"system '{system}' needs an identified model")
    if system == "open_loop":
        out = {s: {"enabled": False} for s in STAGES}
        out["hysteresis_inverse"]["static_gain_m_per_v"] = float(model["static_gain_m_per_v"])
        return out
    return {
        "input_shaper": {"enabled": True, "shaper": dict(model["shaper"])},
        "creep_compensator": {"enabled": True, "creep": dict(model["creep"])},
        "hysteresis_inverse": {"enabled": True, "hysteresis": dict(model["hysteresis"])},
    }


def pi_gains(system: str, case: Case) -> dict[str, float]:
    """The thesis gains (V/m, V/(m s)) and feedforward (V/m) of ``pi1`` / ``pi2`` /
    ``pi2_noff`` for ``case``."""
    if system == "pi1":
        return {"kp": THESIS_DESIGN1_GAINS[0], "ki": THESIS_DESIGN1_GAINS[1]}
    if system in ("pi2", "pi2_noff"):
        ff = THESIS_FEEDFORWARD_GAIN if system == "pi2" and case.kind == "sine" else 0.0
        return {
            "kp": THESIS_DESIGN2_GAINS[0],
            "ki": THESIS_DESIGN2_GAINS[1],
            "feedforward_gain": ff,
        }
    raise ValueError(f"system: '{system}' is not a PI design (pi1, pi2, pi2_noff)")


def run_case(
    preset: str,
    system: str,
    case: Case,
    model: Mapping[str, Any] | None = None,
    seed: int = 0,
    pi_overrides: Mapping[str, Any] | None = None,
) -> RunData:
    """One offline run of ``system`` (a SYSTEMS key) on ``preset`` for ``case``."""
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.graph.simulate import simulate_run

    if system not in SYSTEMS:
        raise ValueError(f"system: '{system}' is not one of {list(SYSTEMS)}")
    overrides: dict[str, Any] = {
        "plant_simulator": {"preset": preset, "seed": int(seed)},
        "reference_generator": {"scenario": dict(case.scenario)},
    }
    if system in MODEL_SYSTEMS:
        overrides.update(_stage_overrides(system, model))
        return simulate_run(resolve_run(CONFIG, None, overrides, graph="open_loop"))
    pi = load_pi_params(CONFIG, {**pi_gains(system, case), **dict(pi_overrides or {})})
    return simulate_pi_run(resolve_run(CONFIG, None, overrides), pi)


def case_metrics(run: RunData, case: Case) -> dict[str, float]:
    """The figures of one run (units as named; nan where not applicable).

    Steps: overshoot % and 2 % settling time relative to the *reference* level (a
    response that stays off the reference never settles: inf), final error = mean of
    y - r over the last 5 % of the record, errors from the step on, fit % over the whole
    record.  Sines: errors and fit % after the first period.  ``drive_max_v``: peak drive.
    """
    t, y, r = run.time, run.displacement, run.reference
    out = dict.fromkeys(COLUMNS, math.nan)
    out["drive_max_v"] = float(np.max(run.drive_voltage))
    if case.kind == "step":
        ts = case.t_eval
        out["overshoot_pct"] = metrics.overshoot_percent(t, y, ts, initial=0.0, final=r[-1])
        out["settling_ms"] = 1e3 * metrics.settling_time(t, y, 0.02, ts, initial=0.0, final=r[-1])
        tail = max(1, t.size // 20)
        out["final_error_um"] = 1e6 * float(np.mean(y[-tail:] - r[-tail:]))
        # errors from the step on; fit over the whole record (r is constant after it)
        sel, fit_sel = t >= ts, np.ones(t.size, dtype=bool)
    else:
        sel = fit_sel = t >= case.t_eval - 0.5 / run.sample_rate_hz
    e = y[sel] - r[sel]
    out["error_max_um"] = 1e6 * float(np.max(np.abs(e)))
    out["error_rms_um"] = 1e6 * float(np.sqrt(np.mean(e**2)))
    out["error_pct"] = 100.0 * float(np.max(np.abs(e))) / case.amplitude_m
    out["fit_pct"] = metrics.fit_percent(r[fit_sel], y[fit_sel])
    return out


@dataclass
class StudyResult:
    """``rows``: one dict per (preset, system, case); ``runs``: the RunData of each."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    runs: dict[tuple[str, str, str], RunData] = field(default_factory=dict)
    cases: list[Case] = field(default_factory=list)
    models: dict[str, dict[str, Any]] = field(default_factory=dict)


def run_study(
    presets: Sequence[str] = PRESETS,
    systems: Sequence[str] = tuple(SYSTEMS),
    cases: Sequence[Case] | None = None,
    seed: int = 0,
    models: Mapping[str, Mapping[str, Any]] | None = None,
    progress: bool = False,
) -> StudyResult:
    """Run every (preset, system, case); identify a preset's model when a system needs
    one and ``models`` (preset -> identify_model params) does not give it."""
    bad = [s for s in systems if s not in SYSTEMS]
    if bad or not systems:
        raise ValueError(f"systems: must be a non-empty subset of {list(SYSTEMS)}, got {systems!r}")
    cases = list(cases) if cases is not None else thesis_cases()
    result = StudyResult(cases=cases)
    for preset in presets:
        model = (models or {}).get(preset)
        if model is None and any(s in MODEL_SYSTEMS for s in systems):
            if progress:
                print(f"identifying the open-loop chain on {preset} ...", flush=True)
            model = identify_preset(preset)
        if model is not None:
            result.models[preset] = dict(model)
        for system in systems:
            if progress:
                print(f"  {preset} {system}", flush=True)
            for case in cases:
                run = run_case(preset, system, case, model, seed)
                result.runs[(preset, system, case.name)] = run
                row = {"preset": preset, "system": system, "case": case.name, "kind": case.kind}
                row.update(case_metrics(run, case))
                result.rows.append(row)
    return result


def find_row(rows: Iterable[Mapping[str, Any]], preset: str, system: str, case: str) -> dict:
    """The row of (preset, system, case); KeyError when absent."""
    for row in rows:
        if (row["preset"], row["system"], row["case"]) == (preset, system, case):
            return dict(row)
    raise KeyError(f"no row for {preset}/{system}/{case}")
