"""calibrate on simulated presets of two structures (the bimorph; the cantilever:
another amplifier, range and mode) through the node graph, lockstep, with the short
plan (``--time-scale``); then the installed model against the open-loop baseline (all
three stages bypassed, V = y / k) on a trajectory no drive of the plan had: a run of
each through the graph.  And a second calibrate into the same folder plays no drive."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.identify import read_model
from piezo_openloop.io import load_run

pytestmark = pytest.mark.ros

FS = 5000.0
TIME_SCALE = 0.1
#: preset -> the lab's driver limits (V): within each preset's amplifier
PRESETS = {"bimorph": (-30.0, 150.0), "cantilever": (-100.0, 100.0)}


def lab_yaml(preset: str, v_min: float, v_max: float) -> str:
    return (
        f"/**/actuator_driver:\n  ros__parameters:\n    limits:\n      v_min: {v_min}\n"
        f"      v_max: {v_max}\n/**/plant_simulator:\n  ros__parameters:\n"
        f"    preset: {preset}\n/**:\n  ros__parameters:\n    channels: [tip]\n"
        f"    sample_rate_hz: {FS}\n    samples_per_message: 100\n"
    )


@pytest.fixture(scope="module", params=sorted(PRESETS))
def calibrated(request, ros_env, tmp_path_factory):
    preset = request.param
    root = tmp_path_factory.mktemp(f"calibrate_{preset}")
    lab = root / "lab.yaml"
    lab.write_text(lab_yaml(preset, *PRESETS[preset]), encoding="utf-8")
    out = root / "out"
    args = ["calibrate", "--config", str(lab), "--out", str(out), "--time-scale", str(TIME_SCALE)]
    err = io.StringIO()  # a module fixture has no capsys: the failure must say why
    with contextlib.redirect_stderr(err):
        status = main(args)
    assert status == 0, f"calibrate {preset}: exit {status}: " + " | ".join(
        err.getvalue().strip().splitlines()[-4:]
    )
    return preset, lab, out, args


def test_calibrate_writes_the_model_the_report_and_the_lines_that_use_it(calibrated, capsys):
    preset, _, out, _ = calibrated
    model = read_model(out / "model.yaml")
    assert {"hysteresis", "creep", "shaper"} <= set(model.params)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "(held out)" in report and "baseline" in report
    for png in ("loops_hysteresis.png", "creep.png", "step.png", "frequency_response.png",
                "residuals.png"):  # fmt: skip
        assert (out / png).stat().st_size > 1000, png
        assert f"({png})" in report
    calibrated_yaml = (out / "calibrated.yaml").read_text(encoding="utf-8")
    assert str((out / "model.yaml").resolve()) in calibrated_yaml
    assert f"preset: {preset}" in calibrated_yaml


def _worst_pct(bag: Path, skip_s: float) -> float:
    run = load_run(bag)
    keep = run.time >= skip_s
    err = run.displacement[keep] - run.reference[keep]
    return float(100 * np.max(np.abs(err)) / np.ptp(run.reference[keep]))


def test_the_installed_model_beats_the_baseline_out_of_sample(calibrated, tmp_path, capsys):
    preset, lab, out, _ = calibrated
    k = read_model(out / "model.yaml").params["static_gain_m_per_v"]
    v_max = PRESETS[preset][1]
    scenario = [  # a 0.4 Hz triangle over half the range: no planned drive has it
        "reference_generator:scenario.type=triangle",
        f"reference_generator:scenario.amplitude_m={0.5 * k * v_max:.6g}",
        "reference_generator:scenario.offset_m=0.0",
        "reference_generator:scenario.frequency_hz=0.4",
        "reference_generator:scenario.duration_s=3.75",
    ]
    sets = [a for s in scenario for a in ("--set", s)]
    comp, base = tmp_path / "compensated", tmp_path / "baseline"
    args = ["run", "--pacing", "lockstep", *sets]
    assert main([*args, "--config", str(out / "calibrated.yaml"), "--bag", str(comp)]) == 0
    bypass = ["--bypass", "input_shaper,creep_compensator,hysteresis_inverse"]
    bypass += ["--set", f"hysteresis_inverse:static_gain_m_per_v={k:.9g}"]
    assert main([*args, *bypass, "--config", str(lab), "--bag", str(base)]) == 0
    worst_c, worst_b = _worst_pct(comp, 0.25), _worst_pct(base, 0.25)
    with capsys.disabled():
        print(f"\n{preset}: out-of-sample triangle, worst error {worst_c:.2f} % of stroke "
              f"(baseline {worst_b:.2f} %)")  # fmt: skip
    assert worst_c < 0.5 * worst_b, (worst_c, worst_b)


def test_a_second_calibrate_plays_no_drive_again(calibrated, capsys):
    preset, _, _, args = calibrated
    if preset != "bimorph":
        pytest.skip("once is enough: the bimorph")
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert err.count("recorded already") == 5, err
    assert ": playing" not in err
