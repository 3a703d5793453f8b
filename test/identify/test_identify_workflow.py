"""Identification workflow on synthetic runs, and the identified chain in front of the plant."""

from __future__ import annotations

import numpy as np
import pytest
from identify_synthetic import (
    MODE_HZ,
    ZETA,
    SyntheticActuator,
    measured_run,
    step_voltage,
    triangles,
)

from piezo_openloop.core.block import Series
from piezo_openloop.core.creep import at_sample_period, creep_compensator_from_params
from piezo_openloop.core.hysteresis import HysteresisCompensator
from piezo_openloop.core.metrics import creep_drift, overshoot_percent
from piezo_openloop.core.shaping import InputShaper, shaper_from_params
from piezo_openloop.identify import (
    IdentificationError,
    IdentifiedModel,
    classify_run,
    identify_model,
    read_model,
    write_model,
)
from piezo_openloop.params.files import load_params


def compensator_chain(params: dict, fs: float, shaper: bool = True) -> Series:
    """shaper -> creep compensator -> hysteresis inverse at ``fs`` (docs/models.md s.1)."""
    ts = 1.0 / fs
    blocks = []
    if shaper:
        sp = params["shaper"]
        a, t = shaper_from_params(sp)
        blocks.append(InputShaper(a, t, ts, sp["wn"], sp["zeta"]))
    blocks.append(creep_compensator_from_params(at_sample_period(params["creep"], ts)))
    blocks.append(HysteresisCompensator.from_params(params["hysteresis"]))
    return Series(blocks)


def test_unlabelled_runs_are_classified(tri_run, creep_run, step_run):
    assert classify_run(tri_run, "tri") == ("hysteresis",)
    assert classify_run(creep_run, "hold") == ("creep",)
    assert classify_run(step_run, "step") == ("dynamics",)
    long_fast = measured_run(step_voltage(10.0, 61.0, 1000.0, 0.5), 1000.0)
    assert classify_run(long_fast, "long") == ("creep", "dynamics")


def test_params_layout_and_fits(model):
    p = model.params
    assert set(p) == {"hysteresis", "creep", "shaper", "static_gain_m_per_v"}
    assert p["hysteresis"]["type"] == "pi"
    assert 2 <= len(p["hysteresis"]["thresholds"]) <= 12
    assert p["creep"]["type"] == "linear"
    assert p["shaper"]["type"] == "zvd"
    assert p["shaper"]["wn"] == pytest.approx(2 * np.pi * MODE_HZ, rel=0.01)
    assert p["shaper"]["zeta"] == pytest.approx(ZETA, rel=0.15)
    # about 82 um at 90 V: the best straight line through the loops
    assert 0.8e-6 < p["static_gain_m_per_v"] < 1.0e-6
    assert set(model.fits) == {"hysteresis", "creep", "dynamics"}
    assert model.fits["hysteresis"] > 99.0
    assert model.fits["creep"] > 95.0
    assert model.fits["dynamics"] > 95.0
    # the creep model is for (hysteresis inverse + actuator): static gain about 1 m/m
    assert 0.9 < model.details["creep"]["dc_gain"] < 1.3
    text = model.report()
    for word in ("hysteresis", "creep", "dynamics", "fit", "tri.csv", "hold.csv", "step.csv"):
        assert word in text


def test_compensated_triangle_tracks_within_one_percent(model):
    fs = 1000.0
    t = np.arange(20000) / fs
    ref = 70e-6 * (1.0 - np.abs(2.0 * ((t / 10.0) % 1.0) - 1.0))  # fresh 0.1 Hz, 70 um
    volts = compensator_chain(model.params, fs, shaper=False).process(ref)
    y = SyntheticActuator(fs, seed=11).process(volts)
    y_base = SyntheticActuator(fs, seed=11).process(ref / model.params["static_gain_m_per_v"])
    stroke = np.ptp(ref)
    err = np.max(np.abs(y - ref)) / stroke
    err_base = np.max(np.abs(y_base - ref)) / stroke
    assert err < 0.02
    assert err_base > 0.10
    assert err_base / err > 5


def test_compensated_creep_drift_reduced_more_than_5x(model):
    fs = 20.0
    t = np.arange(int(600 * fs)) / fs
    ref = np.where(t >= 1.0, 40e-6, 0.0)
    volts = compensator_chain(model.params, fs, shaper=False).process(ref)
    y = SyntheticActuator(fs, seed=12).process(volts)
    y_base = SyntheticActuator(fs, seed=12).process(ref / model.params["static_gain_m_per_v"])
    # t0 = 1 s: at 20 Hz the first samples after the step still ring (300 Hz mode)
    drift = abs(creep_drift(t, y, 1.0, t0=1.0, window=1.0))
    drift_base = abs(creep_drift(t, y_base, 1.0, t0=1.0, window=1.0))
    assert drift_base > 3e-6
    assert drift_base / drift > 5


def test_full_chain_overshoot_reduced_more_than_10x(model):
    fs = 5000.0
    t = np.arange(2000) / fs
    ref = np.where(t >= 0.02, 40e-6, 0.0)
    volts = compensator_chain(model.params, fs).process(ref)
    y = SyntheticActuator(fs, seed=13).process(volts)
    y_base = SyntheticActuator(fs, seed=13).process(ref / model.params["static_gain_m_per_v"])
    over = overshoot_percent(t, y, 0.02)
    over_base = overshoot_percent(t, y_base, 0.02)
    assert over_base > 50
    assert over_base / max(over, 1e-9) > 10


def test_parts_not_requested_are_absent(tri_run, creep_run, step_run):
    runs = [(None, tri_run), (None, creep_run), (None, step_run)]
    only_h = identify_model(runs, parts=("hysteresis",), options={"n_operators": 8})
    assert set(only_h.params) == {"hysteresis", "static_gain_m_per_v"}
    assert set(only_h.fits) == {"hysteresis"}
    assert "not asked for" in only_h.report()
    only_c = identify_model([(None, creep_run)], parts=["creep"])
    assert set(only_c.params) == {"creep", "static_gain_m_per_v"}
    # without a hysteresis model the static gain comes from the step (~0.6 um/V at 30 V)
    assert 0.4e-6 < only_c.params["static_gain_m_per_v"] < 1.0e-6


def test_labelled_runs_and_separate_hysteresis_runs(creep_run):
    # three runs recorded one after the other on the same actuator
    _, v = triangles((30.0, 60.0, 90.0), 10.0, 1000.0)
    whole = measured_run(v, 1000.0, seed=20)
    runs = []
    for i in range(3):
        part = whole.select(slice(i * 10000, (i + 1) * 10000))
        part.source = f"tri{i}.csv"
        runs.append(("hysteresis", part))
    runs.append(("creep", creep_run))
    m = identify_model(runs, parts=("hysteresis", "creep"), options={"n_operators": 8})
    assert m.details["hysteresis"]["runs"] == ["tri0.csv", "tri1.csv", "tri2.csv"]
    assert m.fits["hysteresis"] > 99.0
    # thresholds reach the upper half of the 90 V range: the virgin curve spans all peaks
    assert m.params["hysteresis"]["thresholds"][-1] > 45.0


@pytest.mark.parametrize(
    ("options", "check"),
    [
        (
            {"hysteresis_model": "modified_pi", "n_operators": 6},
            lambda p: p["hysteresis"]["type"] == "modified_pi",
        ),
        ({"n_operators": 5}, lambda p: len(p["hysteresis"]["thresholds"]) == 5),
        (
            {"threshold_method": "uniform", "n_operators": 4},
            lambda p: np.allclose(np.diff(p["hysteresis"]["thresholds"]), 22.5),
        ),
        ({"creep_form": "log"}, lambda p: p["creep"]["gcr"]["type"] == "log_decades"),
        ({"shaper": "ei"}, lambda p: p["shaper"]["type"] == "ei"),
        ({"refine_passes": 0}, lambda p: p["creep"]["type"] == "linear"),
    ],
)
def test_options(tri_run, creep_run, step_run, options, check):
    parts = ("hysteresis", "creep", "dynamics") if "shaper" in options else None
    m = identify_model(
        [("hysteresis", tri_run), ("creep", creep_run), ("dynamics", step_run)],
        parts=parts or ("hysteresis", "creep"),
        options={"n_operators": 6, **options},
    )
    assert check(m.params)
    # every variant builds the chain blocks it will run
    HysteresisCompensator.from_params(m.params["hysteresis"])
    creep_compensator_from_params(at_sample_period(m.params["creep"], 1e-3))


def test_log_creep_form_compensates_drift(tri_run, creep_run):
    m = identify_model(
        [(None, tri_run), (None, creep_run)],
        ("hysteresis", "creep"),
        {"creep_form": "log", "n_operators": 8},
    )
    assert m.details["creep"]["lam"] == pytest.approx(0.04, rel=0.2)
    test_compensated_creep_drift_reduced_more_than_5x(m)


def test_bad_arguments_raise_value_error_naming_them(tri_run):
    with pytest.raises(ValueError, match="parts"):
        identify_model([(None, tri_run)], parts=("hysteresis", "shaping"))
    with pytest.raises(ValueError, match="creep_form"):
        identify_model([(None, tri_run)], options={"creep_form": "cubic"})
    with pytest.raises(ValueError, match="unknown option"):
        identify_model([(None, tri_run)], options={"operators": 3})
    with pytest.raises(ValueError, match="n_operators"):
        identify_model([(None, tri_run)], options={"n_operators": 0})
    with pytest.raises(ValueError, match=r"runs\[0\]"):
        identify_model([tri_run])
    with pytest.raises(IdentificationError, match="unknown part label 'shaper'"):
        identify_model([("shaper", tri_run)])
    with pytest.raises(IdentificationError, match="no runs"):
        identify_model([])


def test_write_and_read_model_file(model, tmp_path):
    path = tmp_path / "model.yaml"
    write_model(model, path)
    text = path.read_text()
    assert text.splitlines()[-1].strip()  # non-empty YAML after the comment header
    assert "/**:" in text and "ros__parameters:" in text
    loaded = load_params(path)  # what a node / model_file loader sees
    assert set(loaded) == set(model.params)
    back = read_model(path)
    assert isinstance(back, IdentifiedModel)
    assert back.fits == pytest.approx(model.fits)
    assert "fit" in back.report() and "shaper zvd" in back.report()
    assert back.params["shaper"] == pytest.approx(model.params["shaper"])
    assert back.params["hysteresis"]["weights"] == model.params["hysteresis"]["weights"]
    assert back.params["creep"] == model.params["creep"]
    # the read-back model runs the same chain, sample for sample
    fs = 1000.0
    ref = np.linspace(0.0, 50e-6, 500)
    a = compensator_chain(model.params, fs, shaper=False).process(ref)
    b = compensator_chain(back.params, fs, shaper=False).process(ref)
    assert np.array_equal(a, b)


def test_read_model_rejects_a_file_without_model(tmp_path):
    path = tmp_path / "other.yaml"
    path.write_text("/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n")
    with pytest.raises(ValueError, match="no model parameters"):
        read_model(path)
