"""Identify-then-compensate on the simulated bimorph preset (issue 6 targets, short holds)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piezo_openloop.core import metrics
from piezo_openloop.identify import identify_model
from piezo_openloop.identify.hysteresis_fit import fit_pi_records
from piezo_openloop.identify.workflow import hysteresis_records
from piezo_openloop.workflows.experiments import (
    IDENTIFY_OPTIONS,
    NEGATIVE_DRIVE,
    compensated_run,
    identification_runs,
    open_loop_run,
    step,
    triangle,
)
from piezo_openloop.workflows.results.figures import (
    ZVD_TESTED_BAR_PCT,
    residual_vibration_figures,
)


@pytest.fixture(scope="module")
def runs():
    return identification_runs(preset="bimorph", creep_hold_s=120.0)


#: the hysteresis triangles keep every DECIMATE-th sample for the fit (250 Hz of 1 kHz)
DECIMATE = 4


def _decimated(run):
    fs = run.sample_rate_hz / DECIMATE
    return dataclasses.replace(run.select(slice(None, None, DECIMATE)), sample_rate_hz=fs)


@pytest.fixture(scope="module")
def model(runs):
    """The preset's options (shaped PI), with fewer creep elements for the 120 s hold.

    The hysteresis triangles (0.1 Hz) enter at 250 Hz, every 4th sample of the same runs:
    the PI fit is rate independent and its cost grows with the samples (about 7x faster
    here); on these runs it is the same model as at 1 kHz (11 operators, fit 99.80 %,
    model error -0.25 .. +0.26 um against -0.25 .. +0.27 um, hysteresis scale 1.0057
    both).  Creep (120 s hold) and dynamics (10 kHz step) runs are used as they are."""
    fit_runs = [(part, _decimated(run) if part == "hysteresis" else run) for part, run in runs]
    return identify_model(fit_runs, options={**IDENTIFY_OPTIONS["bimorph"], "creep_elements": 5})


def test_separate_recordings_are_separate_records(runs):
    recs = hysteresis_records([(f"r{i}", r) for i, (_, r) in enumerate(runs[:3])])
    assert [names for names, *_ in recs] == [["r0"], ["r1"], ["r2"]]


def test_records_from_rest_fit_better_than_one_joined_record(runs):
    recs = [(r.drive_voltage, r.displacement) for _, r in runs[:3]]
    thresholds = np.arange(8) * 10.0
    _, fit_sep = fit_pi_records(recs, thresholds)
    joined = (np.concatenate([a for a, _ in recs]), np.concatenate([b for _, b in recs]))
    _, fit_joined = fit_pi_records([joined], thresholds)
    assert fit_sep > fit_joined + 3.0


def test_model_fit_and_normalised_creep(model):
    assert model.fits["hysteresis"] > 98.0
    lo, hi = model.details["hysteresis"]["error_range_m"]
    assert max(-lo, hi) < 1.5e-6  # paper: -1.33 .. 1.98 um
    # unit gain of (hysteresis inverse + actuator) at t0 = 0.05 s after a step
    assert model.details["creep"]["hysteresis_scale"] == pytest.approx(1.0, abs=0.02)


def test_runs_include_the_triangles_continued_below_zero_volts(runs):
    hyst = [r for part, r in runs if part == "hysteresis"]
    assert len(hyst) == 6
    assert [float(np.min(r.drive_voltage)) for r in hyst[:3]] == [0.0, 0.0, 0.0]
    assert all(np.min(r.drive_voltage) == pytest.approx(-15.0, abs=0.1) for r in hyst[3:])


@pytest.mark.parametrize("index", [0, 1, 2])
def test_compensated_triangles_within_1_percent_per_branch(model, runs, index):
    """Issue 6 target on the 30/60/90 V triangles (paper: about -1.0 .. +1.5 %), *in
    sample*: the identification's own triangles with a new noise seed, scored with the
    shaped PI (a structure the Bouc-Wen plant does not have).  Out of sample:
    test/studies/test_out_of_sample.py."""
    peak = float(np.max(runs[index][1].displacement))
    run = compensated_run(
        model.params,
        triangle(peak),
        seed=77 + index,
        stages=("creep", "hysteresis"),
        driver_limits=NEGATIVE_DRIVE,
    )
    base = open_loop_run(triangle(peak), seed=77 + index)
    err = metrics.branch_error_ranges(run.reference, run.displacement - run.reference)
    err_base = metrics.branch_error_ranges(base.reference, base.displacement - base.reference)
    assert max(abs(v) for v in err["rising"]) < 0.01 * peak
    assert max(abs(v) for v in err["falling"]) < 0.01 * peak
    assert max(abs(v) for v in err_base["falling"]) > 0.1 * peak


def test_linear_creep_compensation_drift_below_0_3_um(model):
    scen = step(30e-6, 120.0, 1.0)
    run = compensated_run(model.params, scen, seed=78, stages=("creep", "hysteresis"))
    base = open_loop_run(scen, seed=78)
    drift = metrics.creep_drift(run.time, run.displacement, 1.0, 0.05, window=0.02)
    drift_base = metrics.creep_drift(base.time, base.displacement, 1.0, 0.05, window=0.02)
    assert drift_base > 2.5e-6
    assert abs(drift) < 0.3e-6


def test_compensated_run_takes_plant_overrides(model):
    scen = step(10e-6, 5.0, 0.5)
    off = compensated_run(
        model.params, scen, seed=79, stages=(), plant={"creep": {"enabled": False}}
    )
    on = compensated_run(model.params, scen, seed=79, stages=())
    # same drive, the creep switched off in the plant only
    np.testing.assert_allclose(off.drive_voltage, on.drive_voltage)
    # the plant's creep adds a few % of the step within 5 s
    assert np.mean(on.displacement[-200:]) > np.mean(off.displacement[-200:]) + 0.2e-6


def _residual_vibration(params, shaper, slew_v_per_s):
    """Residual vibration V (%) of a 30 um step at 10 kHz: the report's Vibration figure
    (:func:`piezo_openloop.workflows.results.figures.residual_vibration_figures`: the
    oscillation at the plant's mode after the shaper's span, over the unshaped step's in
    the same window), and the unshaped step's overshoot (%)."""
    scen = step(30e-6, 0.2, 0.01)
    limits = {"slew_rate_v_per_s": slew_v_per_s}
    common = dict(seed=80, sample_rate_hz=10000.0, driver_limits=limits)
    unshaped = compensated_run(params, scen, stages=("creep", "hysteresis"), **common)
    q = {**params, "shaper": {**params["shaper"], **shaper}}
    shaped = compensated_run(q, scen, stages=("shaper", "creep", "hysteresis"), **common)
    f = residual_vibration_figures(shaped, unshaped, q["shaper"], 0.01, 10000.0, "bimorph")
    return f["v_pct"], metrics.overshoot_percent(unshaped.time, unshaped.displacement, 0.01)


def test_zvd_residual_vibration_within_target_and_robust_to_10_percent(model):
    """The report's targets on residual vibration (docs/results.md, Vibration): ZVD
    <= 5 % with the shaper's frequency off by 10 %; ZV off by 10 % is above 5 % (the
    figure moves with the detuning: it can fail), and the default slew limit spoils the
    cancellation.  With the identified mode the paper's ZVD 0.6 % is not met by this
    model (120 s holds; about 1.1 % measured), so the bar checked is the one the report
    states beside it, ZVD_TESTED_BAR_PCT (figures.py)."""
    p = model.params
    v_zvd, unshaped_overshoot = _residual_vibration(p, {"type": "zvd"}, 1e6)
    assert unshaped_overshoot > 50.0
    assert v_zvd <= ZVD_TESTED_BAR_PCT
    for factor in (0.9, 1.1):
        detuned = {"wn": factor * p["shaper"]["wn"]}
        v_detuned, _ = _residual_vibration(p, {"type": "zvd", **detuned}, 1e6)
        assert v_detuned <= 5.0
        v_zv, _ = _residual_vibration(p, {"type": "zv", **detuned}, 1e6)
        assert v_zv > 5.0
        assert v_zv > 2 * v_detuned  # ZVD is the robust one
    # a slew limit that spreads the impulse steps over samples spoils the cancellation
    v_slow, _ = _residual_vibration(p, {"type": "zvd"}, 1e5)
    assert v_slow > 2 * v_zvd


def test_sine_error_grows_with_periods_more_than_with_frequency(model):
    """Bimorph paper Table 2 frequencies: in the first period the 20 Hz error exceeds the
    0.1 Hz one by about 1 % (fast dynamics the static model lacks); at both it grows over
    the periods (the Bouc-Wen loops do not close, a closed-loop model repeats its first
    cycle)."""
    from piezo_openloop.workflows.experiments import sine

    per_period = {}
    for f in (0.1, 20.0):
        run = compensated_run(
            model.params,
            sine(40e-6, f, 3),
            seed=81,
            stages=("creep", "hysteresis"),
            driver_limits=NEGATIVE_DRIVE,
        )
        e = np.abs(run.displacement - run.reference) / 40e-6
        per_period[f] = [float(np.mean(p)) for p in np.array_split(e, 3)]
    assert per_period[0.1][0] < per_period[20.0][0] < per_period[0.1][0] + 0.015
    for errors in per_period.values():
        assert errors[0] < 0.02 < errors[2]
        assert errors[2] > 1.5 * errors[0]


def test_log_creep_controller_from_closed_loop_holds_drift_below_0_3_um(model):
    """The bimorph form: the law fitted from slowing-integral holds (5 targets, 120 s)."""
    from piezo_openloop.identify.workflow import identify_log_creep_controller
    from piezo_openloop.workflows.experiments import closed_loop_hold_runs

    holds = closed_loop_hold_runs((12e-6, 30e-6, 60e-6, 90e-6, 120e-6), hold_s=120.0)
    params, fit, details = identify_log_creep_controller(holds, model.params)
    assert params["type"] == "log" and fit > 80.0
    assert len(details["targets_m"]) == 5
    scen = step(30e-6, 120.0, 1.0)
    run = compensated_run(
        {**model.params, "creep": params}, scen, seed=82, stages=("creep", "hysteresis")
    )
    drift = metrics.creep_drift(run.time, run.displacement, 1.0, 0.05, window=0.02)
    assert abs(drift) < 0.3e-6
