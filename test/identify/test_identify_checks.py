"""Every data check gives an IdentificationError naming the run and what is missing."""

from __future__ import annotations

import numpy as np
import pytest
from identify_synthetic import measured_run, step_voltage, triangles

from piezo_openloop.identify import (
    IdentificationError,
    count_reversals,
    find_step,
    identify_model,
)
from piezo_openloop.io.run_data import RunData


def _run(v, y, fs, source="bad.csv"):
    return RunData(
        time=np.arange(v.size) / fs,
        drive_voltage=v,
        displacement=y,
        sample_rate_hz=fs,
        source=source,
    )


def _tri(fs=100.0, peaks=(90.0,)):
    _, v = triangles(peaks, 10.0, fs)
    return v


def test_error_is_a_value_error():
    assert issubclass(IdentificationError, ValueError)


def test_too_short():
    v = np.linspace(0, 10, 50)
    with pytest.raises(IdentificationError, match=r"short\.csv: too short, 50 samples"):
        identify_model([("hysteresis", _run(v, 1e-7 * v, 100.0, "short.csv"))])


@pytest.mark.parametrize("signal", ["voltage", "displacement"])
def test_nan_in_record(signal):
    v = _tri()
    y = 1e-6 * v
    (v if signal == "voltage" else y)[123] = np.nan
    with pytest.raises(IdentificationError, match=rf"bad\.csv: {signal} has 1 NaN/inf"):
        identify_model([("hysteresis", _run(v, y, 100.0))], parts=["hysteresis"])


def test_inf_in_record():
    v = _tri()
    y = 1e-6 * v
    y[-1] = np.inf
    with pytest.raises(IdentificationError, match="displacement has 1 NaN/inf"):
        identify_model([("hysteresis", _run(v, y, 100.0))], parts=["hysteresis"])


def test_missing_displacement_names_the_run_in_memory():
    v = _tri()
    run = RunData(time=np.arange(v.size) / 100.0, drive_voltage=v, sample_rate_hz=100.0)
    with pytest.raises(IdentificationError, match="run 1: no displacement recorded"):
        identify_model([("hysteresis", run)], parts=["hysteresis"])


def test_no_reversal_for_hysteresis():
    v = np.linspace(0.0, 90.0, 1000)
    with pytest.raises(IdentificationError, match=r"bad\.csv: no reversal of the voltage"):
        identify_model([("hysteresis", _run(v, 1e-6 * v, 100.0))], parts=["hysteresis"])


def test_saturated_displacement():
    v = _tri()
    y = np.minimum(1e-6 * v, 50e-6)  # sensor clips at 50 um
    with pytest.raises(IdentificationError, match=r"bad\.csv: displacement is saturated"):
        identify_model([("hysteresis", _run(v, y, 100.0))], parts=["hysteresis"])


def test_saturated_voltage():
    v = np.minimum(_tri(), 60.0)  # amplifier rail
    with pytest.raises(IdentificationError, match=r"bad\.csv: voltage is saturated"):
        identify_model([("hysteresis", _run(v, 1e-6 * v, 100.0))], parts=["hysteresis"])


def test_saturated_displacement_in_a_step():
    v = step_voltage(30.0, 100.0, 20.0, 1.0)
    y = np.where(v > 0, 40e-6, 0.0)  # flat at the rail: no creep at all
    with pytest.raises(IdentificationError, match=r"hold\.csv: displacement is exactly constant"):
        identify_model([("creep", _run(v, y, 20.0, "hold.csv"))], parts=["creep"])
    on = np.flatnonzero(v > 0)  # creeps up to the sensor's rail, then flat for 70 %
    y = np.zeros_like(v)
    y[on] = np.minimum(38e-6 + 2e-6 * np.arange(on.size) / (0.3 * on.size), 40e-6)
    with pytest.raises(IdentificationError, match=r"hold\.csv: displacement is saturated"):
        identify_model([("creep", _run(v, y, 20.0, "hold.csv"))], parts=["creep"])


@pytest.mark.parametrize("part", ["creep", "dynamics"])
def test_no_step(part):
    v = _tri(fs=2000.0)
    with pytest.raises(IdentificationError, match=rf"tri\.csv: no voltage step for {part}"):
        identify_model([(part, _run(v, 1e-6 * v, 2000.0, "tri.csv"))], parts=[part])


def test_staircase_is_not_one_step_but_its_long_hold_is_used():
    """Issue 14: creep from any hold long enough in any record (this staircase was
    refused as "no voltage step for creep" before)."""
    t = np.arange(4000) / 20.0
    v = np.where(t >= 10, 30.0, 0.0) + np.where(t >= 100, 10.0, 0.0)
    y = 1e-6 * v * (1 + 0.02 * np.log10(1 + np.maximum(t - 10, 0)))
    model = identify_model([("creep", _run(v, y, 20.0, "stairs.csv"))], parts=["creep"])
    assert model.details["creep"]["runs"] == ["stairs.csv (hold from t = 100 s)"]  # the longest
    assert model.details["creep"]["hold_s"] >= 60.0


def test_hold_too_short_for_creep():
    run = measured_run(step_voltage(30.0, 31.0, 20.0, 1.0), 20.0, source="short_hold.csv")
    msg = r"short_hold\.csv: hold too short .*29.95 s .*need at least 60 s"
    with pytest.raises(IdentificationError, match=msg):
        identify_model([("creep", run)], parts=["creep"])


def test_min_hold_is_an_option():
    run = measured_run(step_voltage(30.0, 31.0, 20.0, 1.0), 20.0, source="short_hold.csv")
    model = identify_model([("creep", run)], parts=["creep"], options={"min_hold_s": 20.0})
    assert model.params["creep"]["type"] == "linear"


@pytest.mark.parametrize(
    ("part", "fs", "need"),
    [("hysteresis", 5.0, "10 Hz"), ("creep", 10.0, "20 Hz"), ("dynamics", 500.0, "1000 Hz")],
)
def test_sample_rate_too_low_for_the_part(part, fs, need):
    if part == "hysteresis":
        v = _tri(fs=fs, peaks=(90.0, 90.0, 90.0, 90.0))
    else:
        v = step_voltage(30.0, 200.0 if part == "creep" else 1.0, fs, 0.5)
    run = _run(v, 1e-6 * v + 1e-9 * np.arange(v.size), fs, "slow.csv")
    with pytest.raises(IdentificationError, match=rf"slow\.csv: sample rate .* too low .*{need}"):
        identify_model([(part, run)], parts=[part])


def test_sample_rate_too_low_for_the_identified_mode():
    # a 300 Hz mode sampled at 1 kHz: fewer than 8 samples per period
    run = measured_run(step_voltage(30.0, 0.5, 1000.0, 0.05), 1000.0, source="step1k.csv")
    with pytest.raises(IdentificationError, match=r"step1k\.csv: .* too low for the 3\d\d"):
        identify_model([("dynamics", run)], parts=["dynamics"])


def test_no_run_for_a_requested_part(tri_run):
    with pytest.raises(IdentificationError, match="no run for creep"):
        identify_model([(None, tri_run)], parts=("hysteresis", "creep"))


def test_unlabelled_run_that_informs_nothing():
    t = np.arange(5000) / 1000.0
    v = 45.0 + 45.0 * np.sin(2 * np.pi * 20.0 * t)  # 20 Hz: not slow, not a step
    with pytest.raises(IdentificationError, match=r"fast\.csv: cannot tell .* label it"):
        identify_model([(None, _run(v, 1e-6 * v, 1000.0, "fast.csv"))])


def test_count_reversals_ignores_noise():
    rng = np.random.default_rng(0)
    v = _tri(peaks=(30.0, 60.0)) + 0.2 * rng.standard_normal(2000)
    assert count_reversals(v).size == 3  # peak, trough, peak
    assert count_reversals(np.linspace(0, 1, 100)).size == 0


def test_find_step_levels_and_time():
    v = step_voltage(30.0, 2.0, 1000.0, 0.5)
    step = find_step(np.arange(v.size) / 1000.0, v)
    assert step.t_step == pytest.approx(0.5)
    assert step.size == pytest.approx(30.0)
    assert step.hold_s == pytest.approx(1.499)
    assert isinstance(find_step(np.arange(10) * 1.0, np.arange(10.0)), str)
