"""The thesis PI baseline study and its run configuration, offline (short records)."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from piezo_openloop.core.feedback import simulate_closed_loop
from piezo_openloop.core.pi_design import THESIS_DESIGN1_GAINS, THESIS_DESIGN2_GAINS
from piezo_openloop.graph.closed_loop import (
    THESIS_FEEDFORWARD_GAIN,
    build_pi_controller,
    load_pi_params,
    pi_params,
    simulate_pi_run,
)
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.params.files import ParamsError
from piezo_openloop.params.schema import PI_CONTROLLER
from piezo_openloop.workflows.studies import thesis_pi
from piezo_openloop.workflows.studies.thesis_pi import Case, case_metrics, run_case, thesis_cases

STEP_70 = Case(
    "step 70 um",
    "step",
    {"type": "step", "amplitude_m": 70e-6, "start_time_s": 0.01, "duration_s": 0.06},
    0.01,
    70e-6,
)
SINE_100 = Case(
    "sine 100 Hz 110 um",
    "sine",
    {
        "type": "sine",
        "amplitude_m": 110e-6,
        "frequency_hz": 100.0,
        "start_time_s": 0.0,
        "duration_s": 0.02,
    },
    0.01,
    110e-6,
)


@pytest.fixture(scope="module")
def phs_steps():
    return {s: case_metrics(run_case("thesis_phs", s, STEP_70), STEP_70) for s in ("pi1", "pi2")}


def test_design2_overshoots_less_than_design1_on_the_phs_plant(phs_steps):
    # thesis s.4.2.1: design 1 overshoots and rings, design 2 shows no overshoot
    assert phs_steps["pi1"]["overshoot_pct"] > 8.0
    assert phs_steps["pi2"]["overshoot_pct"] < 2.0
    for figures in phs_steps.values():
        assert abs(figures["final_error_um"]) < 0.5  # the integral removes the offset


def test_design1_settles_faster_despite_the_overshoot(phs_steps):
    assert phs_steps["pi1"]["settling_ms"] < phs_steps["pi2"]["settling_ms"]


def test_anti_windup_limits_the_overshoot_after_saturation_and_drive_stays_in_range():
    # 200 um needs ~106 V; design 1 asks 8.6e5 V/m * 200 um = 172 V at the step: saturates
    case = Case(
        "stair",
        "step",
        {
            "type": "staircase",
            "levels_m": [200e-6, 60e-6],
            "dwell_s": 0.03,
            "start_time_s": 0.01,
            "duration_s": 0.07,
        },
        0.01,
        200e-6,
    )
    peaks = {}
    for aw in (True, False):
        run = run_case("thesis_phs", "pi1", case, pi_overrides={"anti_windup": aw})
        assert np.max(run.voltage_command) == pytest.approx(150.0)  # it did saturate
        assert -150.0 <= np.min(run.drive_voltage) and np.max(run.drive_voltage) <= 150.0
        first = (run.time >= 0.01) & (run.time < 0.04)
        peaks[aw] = float(np.max(run.displacement[first]))
    assert peaks[False] - peaks[True] > 5e-6


def test_feedforward_only_on_sines_for_design2():
    step, sine = thesis_cases()[0], thesis_cases()[-1]
    assert thesis_pi.pi_gains("pi2", step)["feedforward_gain"] == 0.0
    assert thesis_pi.pi_gains("pi2", sine)["feedforward_gain"] == pytest.approx(530737.0, rel=1e-4)
    assert thesis_pi.pi_gains("pi2_noff", sine)["feedforward_gain"] == 0.0
    assert "feedforward_gain" not in thesis_pi.pi_gains("pi1", sine)
    with pytest.raises(ValueError, match="system"):
        thesis_pi.pi_gains("chain", sine)


def test_feedforward_improves_design2_at_100_hz():
    fit = {
        s: case_metrics(run_case("thesis_phs", s, SINE_100), SINE_100)["fit_pct"]
        for s in ("pi2", "pi2_noff")
    }
    assert fit["pi2"] > fit["pi2_noff"] + 2.0


def test_thesis_cases_are_the_thesis_signals():
    cases = thesis_cases()
    steps = [c.scenario["amplitude_m"] for c in cases if c.kind == "step"]
    sines = [
        (c.scenario["frequency_hz"], c.scenario["amplitude_m"]) for c in cases if c.kind == "sine"
    ]
    assert steps == pytest.approx([30e-6, 70e-6, 110e-6])
    assert sines == [(1.0, 110e-6), (50.0, 110e-6), (100.0, 110e-6), (150.0, 15e-6)]
    with pytest.raises(ValueError, match="sine_periods"):
        thesis_cases(sine_periods=1)
    with pytest.raises(ValueError, match="step_hold_s"):
        thesis_cases(step_hold_s=0.0)


def test_model_systems_need_a_model_and_unknown_systems_are_refused():
    with pytest.raises(ValueError, match="identified model"):
        run_case("thesis_phs", "chain", STEP_70, model=None)
    with pytest.raises(ValueError, match="systems"):
        thesis_pi.run_study(systems=("pid",))


def test_open_loop_uses_the_given_static_gain():
    model = {"static_gain_m_per_v": 1.884e-6}
    run = run_case("thesis_phs", "open_loop", STEP_70, model)
    assert run.drive_voltage[-1] == pytest.approx(70e-6 / 1.884e-6, rel=1e-3)


def test_study_rows_table_markdown_and_plots(tmp_path):
    result = thesis_pi.run_study(("thesis_bw",), ("pi1", "pi2"), cases=[STEP_70, SINE_100])
    assert len(result.rows) == 4
    row = thesis_pi.find_row(result.rows, "thesis_bw", "pi1", "sine 100 Hz 110 um")
    assert math.isnan(row["overshoot_pct"]) and 0.0 < row["fit_pct"] < 100.0
    step = thesis_pi.find_row(result.rows, "thesis_bw", "pi2", "step 70 um")
    assert np.isfinite(step["settling_ms"]) and step["error_max_um"] >= 69.0  # the jump
    text = thesis_pi.format_table(result.rows)
    assert "thesis_bw" in text and "overshoot_pct" in text
    plots = thesis_pi.write_plots(result, tmp_path)
    assert sorted(p.name for p in plots) == ["thesis_bw_sines.png", "thesis_bw_steps.png"]
    assert all(p.stat().st_size > 1000 for p in plots)
    md = thesis_pi.markdown_section(result.rows, [p.name for p in plots])
    assert md.startswith("## Closed-loop PI baseline")
    assert "| pi2 | step 70 um |" in md and "![thesis_bw_steps](thesis_bw_steps.png)" in md
    assert any("least overshoot **pi2**" in w for w in thesis_pi.winners(result.rows))


def test_cli_rejects_unknown_systems():
    from piezo_openloop.errors import CommandError

    parser = argparse.ArgumentParser()
    thesis_pi.register(parser)
    args = parser.parse_args(["--systems", "pi1,pid", "--out", "x"])
    assert args.out == "x" and args.presets == "thesis_phs,thesis_bw"
    with pytest.raises(CommandError, match="pid"):
        thesis_pi.handler(args)


# --- closed_loop.py: schema, factory, offline loop -------------------------------------


def test_run_configuration_holds_design2_and_the_150_v_limits():
    p = load_pi_params()
    assert (p["kp"], p["ki"]) == THESIS_DESIGN2_GAINS
    assert (p["u_min"], p["u_max"], p["sample_rate_hz"]) == (-150.0, 150.0, 10000.0)
    run = resolve_run("closed_loop_pi", None)
    assert run["actuator_driver"]["limits.v_max"] == 150.0
    assert run["plant_simulator"]["preset"] == "thesis_phs"
    assert {s.name for s in PI_CONTROLLER} >= {"kp", "ki", "feedforward_gain", "pairing"}


def test_pi_params_refuse_bad_values_by_name():
    with pytest.raises(ParamsError, match="'kq'"):
        pi_params({"kq": 1.0})
    with pytest.raises(ParamsError, match="'kp'"):
        pi_params({"kp": -1.0})
    with pytest.raises(ParamsError, match="u_min"):
        pi_params({"u_min": 10.0, "u_max": 5.0})
    with pytest.raises(ParamsError, match="pairing"):
        pi_params({"pairing": "sometimes"})


def test_build_pi_controller_uses_the_run_rate_and_gains():
    p = pi_params({"kp": 1.0, "ki": 2.0, "sample_rate_hz": 500.0, "feedforward_gain": 3.0})
    c = build_pi_controller(p)
    assert (c.kp, c.ki, c.sample_period, c.feedforward_gain) == (1.0, 2.0, 1 / 500.0, 3.0)
    assert THESIS_FEEDFORWARD_GAIN == pytest.approx(24579.0 / 0.046311)


def test_simulate_pi_run_is_the_sampled_loop_through_driver_and_plant():
    from piezo_openloop.graph.chain import build_driver, build_plant

    run = resolve_run(
        "closed_loop_pi", None, {"reference_generator": {"scenario": STEP_70.scenario}}
    )
    pi = load_pi_params(overrides={"kp": THESIS_DESIGN1_GAINS[0], "ki": THESIS_DESIGN1_GAINS[1]})
    data = simulate_pi_run(run, pi)
    driver, plant = build_driver(run["actuator_driver"]), build_plant(run["plant_simulator"])
    u, y = simulate_closed_loop(
        build_pi_controller(pi), lambda v: plant.step(driver.step(v)), data.reference
    )
    np.testing.assert_array_equal(data.voltage_command, u)
    np.testing.assert_array_equal(data.displacement, y)
    with pytest.raises(ParamsError, match="sample_rate_hz"):
        simulate_pi_run(run, {**pi, "sample_rate_hz": 1000.0})
