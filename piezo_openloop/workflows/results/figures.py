"""The figures of the reproduction report: identify, compensate, measure (no ROS import).

Each function runs the papers' experiments on a simulated preset and returns plain data
(numbers, tuples, dicts and the identification report text) for
:func:`piezo_openloop.workflows.results.report.render_markdown`.  Metrics: docs/models.md
s.6 (:mod:`piezo_openloop.core.metrics`); SI inside, um and % in the returned figures
where the keys say so.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.core.shaping import InputShaper, residual_vibration
from piezo_openloop.identify import identify_model
from piezo_openloop.identify.workflow import identify_log_creep_controller
from piezo_openloop.workflows.experiments import (
    BIPOLAR_DRIVE,
    IDENTIFY_OPTIONS,
    NEGATIVE_DRIVE,
    ZERO_FLOOR_DRIVE,
    bipolar_sine,
    closed_loop_hold_runs,
    compensated_run,
    hold_pid,
    identification_runs,
    open_loop_run,
    sine,
    step,
    triangle,
)
from piezo_openloop.workflows.studies.hysteresis_range import hysteresis_range_study
from piezo_openloop.workflows.studies.shaper_robustness import (
    SETTLE_S,
    nominal_mode,
    residual_amplitude,
)

BIMORPH_OPTIONS = IDENTIFY_OPTIONS["bimorph"]
RATE_FREQUENCIES_HZ = (0.1, 10.0, 20.0)  # bimorph paper Table 2
RATE_PERIODS = 5  # the same number of periods at every frequency
#: step experiments: a driver slew limit (V/s) that passes a shaper's impulse steps in one
#: 10 kHz sample (100 V), about the rate the 1 kHz amplifier itself can follow
#: (150 V / (1 / 2 pi 1 kHz) = 9.4e5 V/s); the default 1e5 V/s ramps them over samples
STEP_DRIVE = {"slew_rate_v_per_s": 1.0e6}
DEFAULT_SLEW_V_PER_S = 1.0e5


def branch_errors_pct(run, stroke: float, t_from: float = 0.0) -> dict[str, tuple[float, float]]:
    """Tracking error y - y_r per branch of the reference, in % of ``stroke`` (m)."""
    sel = run.time >= t_from
    r, y = run.reference[sel], run.displacement[sel]
    br = metrics.branch_error_ranges(r, y - r)
    return {k: (100 * a / stroke, 100 * b / stroke) for k, (a, b) in br.items()}


def hysteresis_percent(run, t_from: float = 0.0) -> float:
    """Largest gap between the rising and falling branches of y over ptp(y) (%), from
    ``t_from`` (s) on."""
    sel = run.time >= t_from
    r, y = run.reference[sel], run.displacement[sel]
    d = metrics.branch_directions(r)
    grid = np.linspace(np.min(r) + 0.05 * np.ptp(r), np.max(r) - 0.05 * np.ptp(r), 200)
    gaps = []
    for sgn in (1.0, -1.0):
        sel = d == sgn
        order = np.argsort(r[sel])
        gaps.append(np.interp(grid, r[sel][order], y[sel][order]))
    return float(100 * np.max(np.abs(gaps[0] - gaps[1])) / np.ptp(y))


def _drift(run, t_step: float) -> float:
    return float(metrics.creep_drift(run.time, run.displacement, t_step, 0.05, window=0.02))


def _creep_percent(run, t_step: float) -> float:
    """Creep drift in % of the step the run made (y at t0 after the step minus y before)."""
    before = float(np.mean(run.displacement[run.time < t_step][-50:]))
    at_t0 = float(np.interp(t_step + 0.05, run.time, run.displacement))
    return 100 * _drift(run, t_step) / (at_t0 - before)


def _step_figures(run, t_step: float) -> tuple[float, float]:
    over = metrics.overshoot_percent(run.time, run.displacement, t_step)
    settle = metrics.settling_time(run.time, run.displacement, 0.02, t_step)
    return over, settle


def residual_vibration_figures(
    shaped, unshaped, shaper: Mapping[str, Any], t_step: float, fs: float, preset: str
) -> dict[str, float]:
    """Residual vibration of a shaped step, as the shaper robustness study measures it
    (:mod:`piezo_openloop.workflows.studies.shaper_robustness`): the amplitude A_res of
    the oscillation at the plant's mode (``preset``'s nominal wn, zeta) over 3 damped
    periods from :data:`SETTLE_S` after the shaper's span T_s (its last tap), shaped and
    unshaped over the same window.

    Returns v_pct = 100 A_res(shaped) / A_res(unshaped) (%), a_res_um, a_res_se_um,
    unshaped_um (um), span_ms (T_s), taps_pct (the analytic V of the shaper's discrete
    taps at the plant's mode, %), overshoot_pct and settling_ms of the shaped run.
    """
    wn, zeta = nominal_mode(preset)
    sh = InputShaper.from_params(shaper, 1.0 / fs)
    t_from = t_step + sh.duration + SETTLE_S
    a_res, se = residual_amplitude(shaped.time, shaped.displacement, t_from, wn, zeta)
    a_un, _ = residual_amplitude(unshaped.time, unshaped.displacement, t_from, wn, zeta)
    over, settle = _step_figures(shaped, t_step)
    return {
        "v_pct": 100 * a_res / a_un,
        "a_res_um": 1e6 * a_res,
        "a_res_se_um": 1e6 * se,
        "unshaped_um": 1e6 * a_un,
        "span_ms": 1e3 * sh.duration,
        "taps_pct": 100 * float(residual_vibration(sh.coefficients, sh.tap_times, wn, zeta)),
        "overshoot_pct": over,
        "settling_ms": 1e3 * settle,
    }


#: the bar (%) the tests check on the ZVD residual vibration with the identified mode
#: (test/identify/test_preset_targets.py), above the paper's 0.6 %, which that test's
#: model (120 s holds) does not meet; the report states both
ZVD_TESTED_BAR_PCT = 2.0

#: the vibration rows of the bimorph report: the identified shaper, and detuned from the
#: identified mode by +-10 % (ZVD: the paper's robustness target; ZV beside it: a shaper
#: that is not robust, so that the figure is seen to move)
SHAPER_VARIANTS = {
    "zv": {"type": "zv"},
    "zvd": {"type": "zvd"},
    "zvd_wn+10%": {"type": "zvd", "wn_factor": 1.1},
    "zvd_wn-10%": {"type": "zvd", "wn_factor": 0.9},
    "zv_wn+10%": {"type": "zv", "wn_factor": 1.1},
    "zv_wn-10%": {"type": "zv", "wn_factor": 0.9},
}


def _variant(shaper: Mapping[str, Any], change: Mapping[str, Any]) -> dict[str, Any]:
    out = {**shaper, "type": change["type"]}
    out["wn"] = float(shaper["wn"]) * float(change.get("wn_factor", 1.0))
    return out


def bimorph_results(quick: bool = False) -> dict[str, Any]:
    """Figures on the bimorph preset (docs/models.md s.2-4, bimorph paper)."""
    hold = 200.0 if quick else 1200.0
    runs = identification_runs(preset="bimorph", creep_hold_s=hold)
    model = identify_model(runs, options=BIMORPH_OPTIONS)
    p = model.params
    out: dict[str, Any] = {"report": model.report(), "hold_s": hold}
    # hysteresis: the 30/60/90 V triangles, compensated to the strokes they gave open loop
    hyst = {}
    for i, (_, run) in enumerate(runs[:3]):
        peak = float(np.max(run.displacement))
        base = open_loop_run(triangle(peak), seed=2100 + i)
        comp = compensated_run(
            p, triangle(peak), seed=2100 + i, stages=("creep", "hysteresis"),
            driver_limits=NEGATIVE_DRIVE,
        )  # fmt: skip
        # the driver floor forced to 0 V: the default configuration's floor is -30 V
        comp0 = compensated_run(
            p, triangle(peak), seed=2100 + i, stages=("creep", "hysteresis"),
            driver_limits=ZERO_FLOOR_DRIVE,
        )  # fmt: skip
        hyst[f"{(30, 60, 90)[i]} V"] = {
            "stroke_um": 1e6 * peak,
            "baseline": branch_errors_pct(base, peak),
            "compensated": branch_errors_pct(comp, peak),
            "compensated_0V_floor": branch_errors_pct(comp0, peak),
            "min_drive_v": float(np.min(comp.drive_voltage)),
        }
    out["hysteresis"] = hyst
    out["hysteresis_range"] = hysteresis_range_study()
    # creep: a 30 um step held, both compensators
    d = 30e-6
    scen = step(d, hold, 1.0)
    creep = {"baseline": _drift(open_loop_run(scen, seed=2200), 1.0)}
    creep["linear"] = _drift(
        compensated_run(p, scen, seed=2200, stages=("creep", "hysteresis")), 1.0
    )
    few = (12e-6, 30e-6, 60e-6, 90e-6, 120e-6)
    holds = closed_loop_hold_runs(*((few,) if quick else ()), hold_s=hold)
    log_params, log_fit, _ = identify_log_creep_controller(holds, p)
    out["log_fit"] = log_fit
    creep["log"] = _drift(
        compensated_run(
            {**p, "creep": log_params}, scen, seed=2200, stages=("creep", "hysteresis")
        ),
        1.0,
    )
    # the same law from per-sample PID holds (fewer targets): why the holds use a slow loop
    pid_holds = closed_loop_hold_runs(few, hold_s=hold, controller=hold_pid)
    pid_params, pid_fit, _ = identify_log_creep_controller(pid_holds, p)
    creep["log_pid_holds"] = _drift(
        compensated_run(
            {**p, "creep": pid_params}, scen, seed=2200, stages=("creep", "hysteresis")
        ),
        1.0,
    )
    at_30, pid_30 = (
        next(h for h in runs if abs(h.reference[0] - d) < 1e-9) for runs in (holds, pid_holds)
    )
    after = int(10 * at_30.sample_rate_hz)
    out["hold_loops"] = {
        "log_fit_pid": pid_fit,
        "reversals": {
            "slowing": metrics.reversal_fraction(at_30.drive_voltage[after:]),
            "pid": metrics.reversal_fraction(pid_30.drive_voltage[after:]),
        },
        "volts_30um": {
            "slowing": (float(at_30.drive_voltage[after]), float(at_30.drive_voltage[-1])),
            "pid": (float(pid_30.drive_voltage[after]), float(pid_30.drive_voltage[-1])),
        },
    }
    out["creep_um"] = {k: 1e6 * v for k, v in creep.items()}
    # shaping: the full chain, 30 um step at 10 kHz, unshaped and each shaper variant;
    # the figure is the residual vibration after the shaper's span (docstring above)
    fs = 10000.0
    st = step(d, 0.2, 0.01)
    unshaped = compensated_run(
        p, st, seed=2300, sample_rate_hz=fs, stages=("creep", "hysteresis"),
        driver_limits=STEP_DRIVE,
    )  # fmt: skip
    over, settle = _step_figures(unshaped, 0.01)
    shaping: dict[str, Any] = {"none": {"overshoot_pct": over, "settling_ms": 1e3 * settle}}
    for name, change in SHAPER_VARIANTS.items():
        q = {**p, "shaper": _variant(p["shaper"], change)}
        run = compensated_run(
            q, st, seed=2300, sample_rate_hz=fs, stages=("shaper", "creep", "hysteresis"),
            driver_limits=STEP_DRIVE,
        )  # fmt: skip
        shaping[name] = residual_vibration_figures(run, unshaped, q["shaper"], 0.01, fs, "bimorph")
    out["shaping"] = shaping
    out["shaping_diagnosis"] = _shaping_diagnosis(p, st, fs)
    # rate dependence: 30 V (40 um) sines at 0.1, 10, 20 Hz, five periods each
    rate = {}
    for f in RATE_FREQUENCIES_HZ:
        sc = sine(40e-6, f, RATE_PERIODS)
        base = open_loop_run(sc, seed=2400)
        comp = compensated_run(
            p, sc, seed=2400, stages=("creep", "hysteresis"), driver_limits=NEGATIVE_DRIVE
        )
        rows: dict[str, Any] = {}
        for label, run in (("baseline", base), ("compensated", comp)):
            e = np.abs(run.displacement - run.reference) / 40e-6 * 100
            rows[label] = (float(np.mean(e)), float(np.max(e)))
        e = np.abs(comp.displacement - comp.reference) / 40e-6 * 100
        periods = np.array_split(np.arange(e.size), RATE_PERIODS)
        rows["period_mean"] = (float(np.mean(e[periods[0]])), float(np.mean(e[periods[-1]])))
        rows["period_peak_um"] = tuple(
            1e6 * float(np.max(comp.displacement[i])) for i in (periods[0], periods[-1])
        )
        rate[f] = rows
    out["rate"] = rate
    return out


def _shaping_diagnosis(p: Mapping[str, Any], scen: Mapping[str, Any], fs: float) -> dict:
    """The shaped step at the driver's default slew limit (bimorph, ``fs`` Hz).

    Residual vibration (:func:`residual_vibration_figures`, % of the unshaped step's at the
    same slew limit) of ZV / ZVD with ``limits.slew_rate_v_per_s`` left at its default
    (1e5 V/s: 10 V per sample at 10 kHz), which spreads each impulse step of the shaped
    reference over several samples, so the impulses no longer cancel the mode.
    """
    limits = {"slew_rate_v_per_s": DEFAULT_SLEW_V_PER_S}
    unshaped = compensated_run(
        p, scen, seed=2300, sample_rate_hz=fs, stages=("creep", "hysteresis"),
        driver_limits=limits,
    )  # fmt: skip
    out = {}
    for name in ("zv", "zvd"):
        q = {**p, "shaper": {**p["shaper"], "type": name}}
        run = compensated_run(
            q, scen, seed=2300, sample_rate_hz=fs, stages=("shaper", "creep", "hysteresis"),
            driver_limits=limits,
        )  # fmt: skip
        out[name] = residual_vibration_figures(run, unshaped, q["shaper"], 0.01, fs, "bimorph")
    return {"default_slew": out}


def cantilever_results(quick: bool = False) -> dict[str, Any]:
    """Figures on the cantilever preset (docs/models.md s.2-4, cantilever paper)."""
    hold = 120.0 if quick else 600.0
    runs = identification_runs(
        preset="cantilever", creep_hold_s=hold, hysteresis_peaks_v=(40.0,),
        step_v=40.0, hysteresis_scenario="bipolar_sine",
    )  # fmt: skip
    model = identify_model(runs, options={"creep_elements": 6, "shaper": "zv"})
    p = model.params
    out: dict[str, Any] = {"report": model.report(), "hold_s": hold}
    amp = float(np.max(runs[0][1].displacement))
    # the paper's 40 V sine (about 20 um), two periods, scored on the second; baseline:
    # every stage bypassed, V = y_r / the identified static gain
    sc = bipolar_sine(amp, 0.1, 2)
    base = compensated_run(
        p, sc, preset="cantilever", seed=3100, stages=(), driver_limits=BIPOLAR_DRIVE
    )
    comp = compensated_run(
        p, sc, preset="cantilever", seed=3100, stages=("creep", "hysteresis"),
        driver_limits=BIPOLAR_DRIVE,
    )  # fmt: skip
    out["hysteresis_pct"] = (hysteresis_percent(base, 10.0), hysteresis_percent(comp, 10.0))
    d = 10e-6
    scen = step(d, hold, 1.0)
    base = compensated_run(p, scen, preset="cantilever", seed=3200, stages=())
    comp = compensated_run(p, scen, preset="cantilever", seed=3200, stages=("creep", "hysteresis"))
    out["creep_pct"] = (_creep_percent(base, 1.0), _creep_percent(comp, 1.0))
    fs = 10000.0
    st = step(d, 0.3, 0.01)
    shaping, peaks = {}, {}
    freqs = np.array([20.0, 100.0, 200.0, 300.0, 400.0, 440.0, 477.0, 520.0, 600.0, 800.0])
    for name, kind in (("none", None), ("2 impulses (zv)", "zv"), ("3 impulses (zvd)", "zvd")):
        stages = ("creep", "hysteresis") if kind is None else ("shaper", "creep", "hysteresis")
        q = {**p, "shaper": {**p["shaper"], "type": kind or "zv"}}
        run = compensated_run(
            q, st, preset="cantilever", seed=3300, sample_rate_hz=fs, stages=stages,
            driver_limits=STEP_DRIVE,
        )  # fmt: skip
        if kind is None:
            unshaped = run
            over, settle = _step_figures(run, 0.01)
            shaping[name] = {"overshoot_pct": over, "settling_ms": 1e3 * settle}
        else:
            shaping[name] = residual_vibration_figures(
                run, unshaped, q["shaper"], 0.01, fs, "cantilever"
            )
        gains = []
        for f in freqs:
            sc = {**sine(2e-6, f, max(20.0, 0.12 * f)), "offset_m": 5e-6}
            r = compensated_run(
                q, sc, preset="cantilever", seed=3301, sample_rate_hz=fs, stages=stages,
                driver_limits=STEP_DRIVE,
            )  # fmt: skip
            g, _ = metrics.harmonic_response(r.time, r.reference, r.displacement, [f])
            gains.append(float(g[0]))
        peaks[name] = metrics.resonance_peak_db(freqs, np.array(gains), gains[0])
    out["shaping"] = shaping
    out["resonance_db"] = peaks
    dyn = model.details.get("dynamics", {})
    out["dynamics"] = {
        "zeta": float(p["shaper"]["zeta"]),
        "zeta_sigma": float(dyn.get("sigma_zeta", float("nan"))),
        "f_hz": float(p["shaper"]["wn"]) / (2 * np.pi),
        "plant_zeta": nominal_mode("cantilever")[1],
        "plant_f_hz": nominal_mode("cantilever")[0] / (2 * np.pi),
    }
    return out
