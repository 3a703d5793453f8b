"""identify from ordinary lab records: a voltage staircase starting anywhere for the
dynamics (fitted on the whole record, wn and zeta with an uncertainty), creep from the
long last level of a staircase, and a clear message when a record is not informative."""

from __future__ import annotations

import numpy as np
import pytest
from identify_synthetic import MODE_HZ, measured_run, triangles

from piezo_openloop.identify import IdentificationError, identify_model


def staircase(levels_v, hold_s, fs, last_hold_s=None) -> np.ndarray:
    holds = [hold_s] * len(levels_v)
    if last_hold_s is not None:
        holds[-1] = last_hold_s
    return np.concatenate([np.full(round(h * fs), v) for v, h in zip(levels_v, holds, strict=True)])


@pytest.fixture(scope="module")
def model():
    _, v_h = triangles(fs=200.0)
    hyst = measured_run(v_h, 200.0, seed=1, source="triangles.csv")
    v_c = staircase([10, 25, 40, 55, 70], 0.5, 100.0, last_hold_s=70.0)
    creep = measured_run(v_c, 100.0, seed=2, source="creep_staircase.csv")
    v_d = staircase([20, 35, 50, 65, 80, 65, 50], 0.5, 5000.0)  # starts at 20 V, not rest
    dyn = measured_run(v_d, 5000.0, seed=3, source="steps.csv")
    runs = [("hysteresis", hyst), ("creep", creep), ("dynamics", dyn)]
    return identify_model(runs, options={"n_operators": 6, "creep_form": "log"})


def test_staircase_gives_the_mode_with_an_uncertainty(model):
    d = model.details["dynamics"]
    f = model.params["shaper"]["wn"] / (2 * np.pi)
    assert abs(f - MODE_HZ) < 0.03 * MODE_HZ
    assert d["excitation"] == "whole record"
    assert 0 < d["sigma_wn"] / model.params["shaper"]["wn"] < 0.1
    assert d["sigma_zeta"] > 0
    assert "1-sigma" in model.report()


def test_creep_from_the_long_last_level(model):
    d = model.details["creep"]
    assert d["runs"][0].startswith("creep_staircase.csv (hold from t = 2")
    assert d["hold_s"] >= 60.0
    assert d["lam"] > 0


def test_a_slow_sine_is_not_informative_for_dynamics():
    fs = 2000.0
    t = np.arange(round(2.0 * fs)) / fs
    v = 40 + 30 * np.sin(2 * np.pi * 0.5 * t)
    run = measured_run(v, fs, seed=4, source="slow.csv")
    with pytest.raises(
        IdentificationError, match="slow.csv: no voltage step .* not informative for dynamics"
    ):
        identify_model([("dynamics", run)], ["dynamics"])


@pytest.mark.parametrize("kind", ["prbs", "chirp"])
def test_prbs_and_chirp_give_the_mode(kind):
    fs = 5000.0
    t = np.arange(round(1.5 * fs)) / fs
    if kind == "prbs":
        bits = np.random.default_rng(5).integers(0, 2, size=t.size // 10 + 1)
        v = 50.0 + 5.0 * (2.0 * np.repeat(bits, 10)[: t.size] - 1.0)
    else:  # linear sweep 20 .. 600 Hz through the 300 Hz mode
        v = 50.0 + 5.0 * np.sin(2 * np.pi * (20.0 * t + 0.5 * (580.0 / t[-1]) * t**2))
    run = measured_run(v, fs, seed=6, source=f"{kind}.csv")
    m = identify_model([("dynamics", run)], ["dynamics"])
    f = m.params["shaper"]["wn"] / (2 * np.pi)
    assert abs(f - MODE_HZ) < 0.03 * MODE_HZ, f
    assert m.details["dynamics"]["sigma_wn"] / m.params["shaper"]["wn"] < 0.1


def test_creep_form_is_chosen_on_the_held_out_end_of_the_hold():
    from identify_synthetic import step_voltage

    _, v_h = triangles(fs=200.0)
    hyst = measured_run(v_h, 200.0, seed=1, source="tri.csv")
    creep = measured_run(step_voltage(50.0, 100.0, 50.0, 1.0), 50.0, seed=2, source="hold.csv")
    runs = [("hysteresis", hyst), ("creep", creep)]
    m = identify_model(runs, ["hysteresis", "creep"], {"n_operators": 6, "creep_form": "auto"})
    table = {r["form"]: r for r in m.details["creep"]["held_out"]}
    assert table["log"]["chosen"]  # the synthetic actuator creeps logarithmically
    assert table["log"]["fit_held_out_pct"] > table["linear"]["fit_held_out_pct"]
    assert "lam" in m.details["creep"]
