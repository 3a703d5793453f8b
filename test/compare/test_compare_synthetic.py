"""compare on small hand-made runs: the figures equal values worked out by hand."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.compare import cli
from piezo_openloop.compare.scenario import (
    chain_description,
    kind_from_shape,
    reversal_indices,
    scenario_from_run_info,
    step_indices,
    sweep_segments,
)
from piezo_openloop.errors import CommandError
from piezo_openloop.io import RunData, RunDataError, write_lab_csv, write_run_bag

UM = 1e-6
FS = 100.0


def compare(tmp_path: Path, *argv: str) -> dict:
    parser = argparse.ArgumentParser()
    cli.register(parser)
    out = tmp_path / "out.json"
    args = parser.parse_args([*argv, "--json", str(out)])
    assert cli.handler(args) == 0
    return json.loads(out.read_text())


def staircase_runs() -> tuple[RunData, RunData]:
    """Reference 0 -> 10 um at k = 10, -> 4 um at k = 110; 200 samples at 100 Hz.

    Run: 6, 12 (peak), then 10 um until k = 59 and 10.5 um (creep) until k = 109; then
    2, 3, then 4 um.  Baseline: displacement equal to the reference.
    """
    k = np.arange(200)
    t = k / FS
    r = np.where(k < 10, 0.0, np.where(k < 110, 10.0, 4.0)) * UM
    y = np.zeros(200)
    y[10], y[11], y[12:60], y[60:110] = 6.0, 12.0, 10.0, 10.5
    y[110], y[111], y[112:] = 2.0, 3.0, 4.0
    y *= UM
    run = RunData(time=t, reference=r, drive_voltage=r / UM, displacement=y)
    base = RunData(time=t, reference=r, drive_voltage=r / UM, displacement=r.copy())
    return run, base


def test_step_figures_match_hand_values(tmp_path: Path) -> None:
    run, base = staircase_runs()
    write_run_bag(tmp_path / "run_bag", run)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(
        tmp_path,
        str(tmp_path / "run_bag"),
        "--baseline",
        str(tmp_path / "base.csv"),
        "--creep-t0",
        "0.033",
    )
    assert doc["scenario"] == {"kind": "step", "type": "", "source": "reference shape"}
    s1, s2 = doc["runs"][0]["steps"]
    # step 1: initial 0 (k = 9), final 10.5 um (last 5 of the 100 samples of the 1 s window)
    assert s1["from_m"] == 0.0 and s1["to_m"] == pytest.approx(10 * UM)
    assert s1["overshoot_pct"] == pytest.approx(100 * (12 - 10.5) / 10.5)
    # 2 % band of 10.5 um: the last sample outside is k = 59 (10 um), settled at k = 60
    assert s1["settling_time_s"] == pytest.approx(0.60 - 0.10)
    # creep: y(1.09 s) - mean of y over 0.133 +- 0.00825 s (k = 13, 14)
    assert s1["creep_drift_m"] == pytest.approx(0.5 * UM)
    assert s1["creep_drift_pct_step"] == pytest.approx(5.0)
    assert s1["final_error_m"] == pytest.approx(0.5 * UM)
    # step 2 (falling): initial = mean of y over k = 105..109 = 10.5, final 4, peak 2
    assert s2["overshoot_pct"] == pytest.approx(100 * (2 - 4) / (4 - 10.5))
    assert s2["settling_time_s"] == pytest.approx(1.12 - 1.10)
    assert s2["creep_drift_m"] == pytest.approx(0.0, abs=1e-15)
    summary = doc["runs"][0]["summary"]
    assert summary["steps"] == 2
    assert summary["overshoot_max_pct"] == pytest.approx(100 * 2 / 6.5)
    assert summary["settling_time_max_s"] == pytest.approx(0.5)
    assert summary["creep_drift_max_abs_m"] == pytest.approx(0.5 * UM)
    # holds from t0 after each step: error 0 or 0.5 um; stroke 10 um
    assert summary["hold_error_min_m"] == pytest.approx(0.0, abs=1e-15)
    assert summary["hold_error_max_m"] == pytest.approx(0.5 * UM)
    assert summary["hold_error_max_abs_pct_stroke"] == pytest.approx(5.0)
    r, y = run.reference, run.displacement
    fit = 100 * (1 - np.sqrt(np.sum((r - y) ** 2)) / np.sqrt(np.sum((r - r.mean()) ** 2)))
    assert summary["fit_pct"] == pytest.approx(fit)
    # the baseline follows the reference exactly; differences are run - baseline
    b = doc["baseline"]["summary"]
    assert b["overshoot_max_pct"] == pytest.approx(0.0, abs=1e-12)
    assert b["settling_time_max_s"] == 0.0
    assert b["fit_pct"] == pytest.approx(100.0)
    diff = doc["runs"][0]["difference"]
    assert diff["summary"]["fit_pct"] == pytest.approx(fit - 100.0)
    assert diff["steps"][0]["overshoot_pct"] == pytest.approx(100 * 1.5 / 10.5)


def triangle_runs() -> tuple[RunData, RunData]:
    """1 Hz triangle 0 -> 50 -> 0 um, 101 samples; run error +1..+1.5 um rising
    (k = 0..50), -2 um falling with one -3 um sample (k = 75); baseline 10 % gain error."""
    k = np.arange(101)
    t = k / FS
    r = 50 * UM * (1 - np.abs(2 * np.mod(t, 1.0) - 1))
    e = np.where(k <= 50, 1.0 + 0.5 * k / 50, -2.0) * UM
    e[75] = -3 * UM
    run = RunData(time=t, reference=r, voltage_command=r / UM, displacement=r + e)
    base = RunData(time=t, reference=r, voltage_command=r / UM, displacement=1.1 * r)
    return run, base


def test_periodic_figures_per_branch(tmp_path: Path) -> None:
    run, base = triangle_runs()
    write_lab_csv(tmp_path / "run.csv", run)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(tmp_path, str(tmp_path / "run.csv"), "--baseline", str(tmp_path / "base.csv"))
    assert doc["scenario"]["kind"] == "periodic"
    s = doc["runs"][0]["summary"]
    assert s["stroke_m"] == pytest.approx(50 * UM)
    assert s["error_min_m"] == pytest.approx(-3 * UM)
    assert s["error_max_m"] == pytest.approx(1.5 * UM)
    assert s["error_min_pct_stroke"] == pytest.approx(-6.0)
    assert s["error_max_pct_stroke"] == pytest.approx(3.0)
    assert s["rising_error_min_m"] == pytest.approx(1.0 * UM)
    assert s["rising_error_max_m"] == pytest.approx(1.5 * UM)
    assert s["rising_error_max_abs_pct_stroke"] == pytest.approx(3.0)
    assert s["falling_error_min_m"] == pytest.approx(-3 * UM)
    assert s["falling_error_max_m"] == pytest.approx(-2 * UM)
    assert s["falling_error_max_abs_pct_stroke"] == pytest.approx(6.0)
    b = doc["baseline"]["summary"]
    assert b["error_max_m"] == pytest.approx(5 * UM)  # 10 % of the 50 um peak
    assert b["error_max_abs_pct_stroke"] == pytest.approx(10.0)
    assert doc["runs"][0]["difference"]["summary"]["error_max_m"] == pytest.approx(-3.5 * UM)


def test_stroke_and_skip_options(tmp_path: Path) -> None:
    run, base = triangle_runs()
    write_lab_csv(tmp_path / "run.csv", run)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(
        tmp_path,
        str(tmp_path / "run.csv"),
        "--baseline",
        str(tmp_path / "base.csv"),
        "--stroke",
        "100e-6",
        "--skip",
        "0.8",  # keeps k >= 80: falling branch only, without the -3 um sample
    )
    s = doc["runs"][0]["summary"]
    assert s["error_min_m"] == pytest.approx(-2 * UM)
    assert s["error_min_pct_stroke"] == pytest.approx(-2.0)
    assert s["rising_error_min_m"] is None  # no rising sample left


def test_lab_csv_without_reference_says_what_needs_it(tmp_path: Path) -> None:
    run, base = triangle_runs()
    bare = RunData(time=run.time, drive_voltage=run.voltage, displacement=run.displacement)
    write_lab_csv(tmp_path / "bare.csv", bare)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(tmp_path, str(tmp_path / "bare.csv"), "--baseline", str(tmp_path / "base.csv"))
    entry = doc["runs"][0]
    assert "error per branch (rising/falling)" in entry["unavailable"]
    assert all("bare.csv has none" in why for why in entry["unavailable"].values())
    assert entry["summary"]["displacement_max_m"] == pytest.approx(np.max(run.displacement))
    assert doc["scenario"]["kind"] == "periodic"  # from the baseline's reference


def test_errors_name_the_file(tmp_path: Path) -> None:
    run, _ = staircase_runs()
    tri, _ = triangle_runs()
    write_lab_csv(tmp_path / "stairs.csv", run)
    write_lab_csv(tmp_path / "tri.csv", tri)
    parser = argparse.ArgumentParser()
    cli.register(parser)

    def call(*argv: str) -> int:
        return cli.handler(parser.parse_args(list(argv)))

    with pytest.raises(RunDataError, match="missing.csv"):
        call(str(tmp_path / "missing.csv"), "--baseline", str(tmp_path / "stairs.csv"))
    with pytest.raises(CommandError, match=r"tri\.csv.*periodic.*stairs\.csv.*step"):
        call(str(tmp_path / "tri.csv"), "--baseline", str(tmp_path / "stairs.csv"))
    short = run.select(slice(0, 150))
    write_lab_csv(tmp_path / "short.csv", short)
    with pytest.raises(CommandError, match=r"short\.csv: lasts 1\.49 s.*1\.99 s"):
        call(str(tmp_path / "short.csv"), "--baseline", str(tmp_path / "stairs.csv"))
    no_y = RunData(time=run.time, reference=run.reference)
    write_run_bag(tmp_path / "no_y", no_y)
    with pytest.raises(RunDataError, match="no_y: no displacement"):
        call(str(tmp_path / "no_y"), "--baseline", str(tmp_path / "stairs.csv"))
    with pytest.raises(CommandError, match="--band"):
        call(
            str(tmp_path / "stairs.csv"), "--baseline", str(tmp_path / "stairs.csv"), "--band", "2"
        )


def test_one_step_fewer_is_refused(tmp_path: Path) -> None:
    run, _ = staircase_runs()
    r = np.where(np.arange(200) < 10, 0.0, 10 * UM)  # no second step
    single = RunData(time=run.time, reference=r, drive_voltage=r / UM, displacement=r)
    write_lab_csv(tmp_path / "stairs.csv", run)
    write_lab_csv(tmp_path / "single.csv", single)
    parser = argparse.ArgumentParser()
    cli.register(parser)
    args = parser.parse_args(
        [str(tmp_path / "single.csv"), "--baseline", str(tmp_path / "stairs.csv")]
    )
    with pytest.raises(CommandError, match=r"single\.csv: 1 steps.*has 2"):
        cli.handler(args)


def test_graph_watchdog_ramp_is_dropped(tmp_path: Path) -> None:
    """Samples after the last reference stamp (reference NaN) are not compared."""
    run, base = staircase_runs()
    n = len(run) + 5
    t = np.arange(n) / FS
    r = np.append(run.reference, np.full(5, np.nan))
    y = np.append(run.displacement, np.linspace(4, 0, 5) * UM)  # driver ramps to 0 V
    ramped = RunData(time=t, reference=r, drive_voltage=np.nan_to_num(r) / UM, displacement=y)
    write_run_bag(tmp_path / "ramped", ramped)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(tmp_path, str(tmp_path / "ramped"), "--baseline", str(tmp_path / "base.csv"))
    assert doc["runs"][0]["samples"] == 200
    assert doc["runs"][0]["steps"][1]["final_error_m"] == pytest.approx(0.0, abs=1e-15)


def test_shape_detection() -> None:
    t = np.arange(2000) / 1000.0
    assert kind_from_shape(t, np.full(t.size, 3e-6), 1000.0) == "hold"
    stairs = np.where(t < 0.5, 0.0, np.where(t < 1.2, 2e-5, 1e-5))
    assert kind_from_shape(t, stairs, 1000.0) == "step"
    assert step_indices(stairs).tolist() == [500, 1200]
    sine = 0.5e-5 * (1 - np.cos(2 * np.pi * 5 * t))
    assert kind_from_shape(t, sine, 1000.0) == "periodic"
    assert reversal_indices(sine).size == 19  # 10 periods: maxima and minima between
    chirp = 0.5e-5 * (1 - np.cos(2 * np.pi * (2 * t + 10 * t**2)))  # 2 -> 42 Hz
    assert kind_from_shape(t, chirp, 1000.0) == "sweep"
    freqs, segments = sweep_segments(t, chirp)
    assert np.all(np.diff(freqs) > 0) and len(segments) == freqs.size
    # a window's frequency is the instantaneous one at its middle, within the chirp's rate
    mid = np.array([(a + b) / 2 for a, b in segments])
    assert freqs == pytest.approx(2 + 20 * mid, rel=0.05)


def test_scenario_and_chain_from_run_info() -> None:
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml

    run = resolve_run(
        "default",
        "staircase",
        {
            "input_shaper": {"shaper": {"type": "zv", "wn": 3000.0, "zeta": 0.03}},
            "creep_compensator": {"enabled": False},
        },
    )
    info = {"config_yaml": run_params_yaml(run), "scenario": "whatever"}
    sc = scenario_from_run_info(info)
    assert (sc.kind, sc.type, sc.source) == ("step", "staircase", "config")
    assert sc.params["levels_m"] == [20e-6, 60e-6, 100e-6, 40e-6]
    chain = chain_description(info)
    assert chain == {
        "input_shaper": "zv",
        "creep_compensator": "off",
        "hysteresis_inverse": "on",
    }
    assert scenario_from_run_info({"scenario": "config/scenarios/triangle_90v.yaml"}).kind == (
        "periodic"
    )
    assert scenario_from_run_info({"scenario": ""}) is None


@pytest.mark.parametrize(
    ("scenario", "kind"),
    [
        ("triangle_90v_to_minus15v", "periodic"),  # piecewise_linear ramps with reversals
        ("sweep", "sweep"),
    ],
)
def test_scenario_kind_of_the_shipped_files(scenario: str, kind: str) -> None:
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml

    info = {"config_yaml": run_params_yaml(resolve_run("default", scenario)), "scenario": ""}
    assert scenario_from_run_info(info).kind == kind
    named = scenario_from_run_info({"scenario": "piecewise_linear_ramps.yaml"})
    assert (named.kind, named.type) == ("periodic", "piecewise_linear")


def test_a_single_frequency_multisine_is_a_periodic_run() -> None:
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml
    from piezo_openloop.workflows.experiments import bipolar_sine

    run = resolve_run(
        "default", None, {"reference_generator": {"scenario": bipolar_sine(1e-5, 0.1)}}
    )
    sc = scenario_from_run_info({"config_yaml": run_params_yaml(run)})
    assert (sc.kind, sc.type) == ("periodic", "multisine")


def test_hold_creep_drift_and_table(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    t = np.arange(101) / FS
    r = np.full(t.size, 10 * UM)
    run = RunData(
        time=t, reference=r, drive_voltage=r / UM, displacement=r + np.minimum(t, 0.9) * UM
    )
    base = RunData(
        time=t, reference=r, drive_voltage=r / UM, displacement=r + 3 * np.minimum(t, 0.9) * UM
    )
    write_lab_csv(tmp_path / "run.csv", run)
    write_lab_csv(tmp_path / "base.csv", base)
    doc = compare(
        tmp_path,
        str(tmp_path / "run.csv"),
        "--baseline",
        str(tmp_path / "base.csv"),
        "--creep-t0",
        "0.255",
    )
    assert doc["scenario"]["kind"] == "hold"
    # y(end) = 0.9 um (flat from 0.9 s) - mean of y over 0.255 +- 0.01 s (k = 25, 26) = 0.255
    assert doc["runs"][0]["summary"]["creep_drift_m"] == pytest.approx(0.645 * UM)
    assert doc["baseline"]["summary"]["creep_drift_m"] == pytest.approx(1.935 * UM)
    assert doc["runs"][0]["summary"]["creep_drift_pct_stroke"] == pytest.approx(6.45)
    assert doc["runs"][0]["difference"]["summary"]["creep_drift_m"] == pytest.approx(-1.29 * UM)
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("creep drift (um)"))
    assert row.split()[-3:] == ["1.935", "0.645", "-1.29"]
