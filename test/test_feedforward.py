"""`feedforward` a lab can trust (issue 24 item 5): the stages the model has, the lab's
limits or a refusal, the driver's soft start (as in `simulate`, sample for sample), and
one-line warnings for a reference away from rest and a drive beyond the limits."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.core.hysteresis import DiscreteTransferFunction, PrandtlIshlinskii
from piezo_openloop.core.hysteresis.rate_dependent import RateDependentPI
from piezo_openloop.io import load_run, read_drive_csv, write_reference_csv
from piezo_openloop.params.files import dump_params
from piezo_openloop.params.resources import config_dir

FS = 200.0  # Hz, as the yan9a records
V_MAX = 3.6  # V, a 0..3.6 V DAQ
POLE = 0.779  # the yan9a rate-dependent model's lag pole: a jump is amplified 4.5 times
GAIN = 1e-6  # m/V


def _lab(path, soft_start_s=0.1, model=None):
    """A lab configuration: 200 Hz, 0..3.6 V, slew 1e4 V/s, no guard."""
    text = "/**/actuator_driver:\n  ros__parameters:\n    limits:\n"
    text += f"      v_min: 0.0\n      v_max: {V_MAX}\n      slew_rate_v_per_s: 10000.0\n"
    text += "      max_frequency_hz: 0.0\n      max_amplitude_v: 0.0\n"
    text += f"    soft_start_s: {float(soft_start_s)!r}\n"
    if model is not None:  # for simulate: the stages feedforward runs on this model
        for stage in ("input_shaper", "creep_compensator"):
            text += f"/**/{stage}:\n  ros__parameters:\n    enabled: false\n"
        text += f"/**/hysteresis_inverse:\n  ros__parameters:\n    model_file: {model}\n"
    text += f"/**:\n  ros__parameters:\n    channels: [tip]\n    sample_rate_hz: {FS}\n"
    path.write_text(text, encoding="utf-8")
    return str(path)


def _rate_dependent_model(path):
    """A hysteresis-only model: a 4-operator PI (1 um/V) behind a first-order lag of pole
    0.779 at 200 Hz (the structure identify chose on the yan9a records)."""
    pi = PrandtlIshlinskii(np.array([0.0, 0.9, 1.8, 2.7]), GAIN * np.array([0.7, 0.1, 0.1, 0.1]))
    lag = DiscreteTransferFunction(np.array([1.0 - POLE]), np.array([1.0, -POLE]), 1.0 / FS)
    model = {"hysteresis": RateDependentPI(pi, lag).to_params(), "static_gain_m_per_v": GAIN}
    dump_params(model, path)
    return str(path)


def _reference(path, y):
    write_reference_csv(path, np.arange(y.size) / FS, y, sample_rate_hz=FS)
    return str(path)


def _away_from_rest():
    """2 s at 80 % of the stroke, a small sine on it: its first sample is not at rest."""
    t = np.arange(400) / FS
    return 0.8 * V_MAX * GAIN + 0.2e-6 * np.sin(2 * np.pi * 0.5 * t)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_hysteresis_only_model_runs_its_stage_alone(tmp_path, capsys):
    model = _rate_dependent_model(tmp_path / "m.yaml")
    ref = _reference(tmp_path / "r.csv", np.zeros(100))
    args = [
        "feedforward",
        "--model",
        model,
        "--reference",
        ref,
        "--config",
        _lab(tmp_path / "l.yaml"),
    ]
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 0
    assert "stages: hysteresis_inverse;" in capsys.readouterr().out
    asked = ["--stages", "input_shaper,creep_compensator,hysteresis_inverse"]
    assert main([*args, *asked, "--out", str(tmp_path / "b.csv")]) == 2
    line = _one_error_line(capsys)
    assert "input_shaper (no 'shaper')" in line and "creep_compensator (no 'creep')" in line
    assert line.endswith("use --stages hysteresis_inverse"), line
    assert not (tmp_path / "b.csv").exists()


def test_without_a_config_it_refuses_unless_told_default_limits(tmp_path, capsys):
    model = str(config_dir() / "models" / "bimorph.yaml")
    ref = _reference(tmp_path / "r.csv", np.zeros(50))
    args = ["feedforward", "--model", model, "--reference", ref]
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 2
    line = _one_error_line(capsys)
    assert "--config" in line and "-30..150 V" in line and "--default-limits" in line
    assert not (tmp_path / "a.csv").exists()
    assert main([*args, "--out", str(tmp_path / "b.csv"), "--default-limits"]) == 0
    out = capsys.readouterr().out
    assert "input_shaper, creep_compensator, hysteresis_inverse" in out  # the model has all
    assert "driver of default" in out


def test_soft_start_removes_the_start_up_kick_of_a_rate_dependent_inverse(tmp_path, capsys):
    """A reference that starts away from rest: through G^+ its first sample asks for 4.5
    times its voltage; the soft start ramps from 0 V at the full range per 0.1 s."""
    model = _rate_dependent_model(tmp_path / "m.yaml")
    y = _away_from_rest()
    ref = _reference(tmp_path / "r.csv", y)
    args = ["feedforward", "--model", model, "--reference", ref]
    assert (
        main(
            [*args, "--out", str(tmp_path / "kick.csv"), "--config", _lab(tmp_path / "k.yaml", 0.0)]
        )
        == 0
    )
    capsys.readouterr()
    kick = read_drive_csv(tmp_path / "kick.csv").voltage
    assert kick[0] == V_MAX  # without the soft start: a full-range jump in one sample
    assert (
        main([*args, "--out", str(tmp_path / "soft.csv"), "--config", _lab(tmp_path / "s.yaml")])
        == 0
    )
    err = capsys.readouterr().err
    v = read_drive_csv(tmp_path / "soft.csv").voltage
    step = V_MAX / FS / 0.1  # 0.18 V: the full range per soft_start_s, one sample
    assert 0.0 < v[0] <= step * (1 + 1e-12)
    assert np.max(np.abs(np.diff(v[:40]))) <= step * (1 + 1e-12)
    np.testing.assert_array_equal(v[40:], kick[40:])  # joined: the chain's own drive
    assert "warning: the reference starts at 2.88 um, not at rest" in err
    assert (
        "warning: the chain asks for more than the driver's limits on 0.25 % of the samples" in err
    )
    assert "(1 of 400), at most" in err and "beyond v_max = 3.6 V (at t = 0 s)" in err


def test_feedforward_drive_equals_simulate_for_the_same_lab_config(tmp_path, capsys):
    """The soft start is in the driver block: `simulate` plays the same reference through
    the same configuration and gives the same drive, soft start included."""
    model = _rate_dependent_model(tmp_path / "m.yaml")
    ref = _reference(tmp_path / "r.csv", _away_from_rest())
    lab = _lab(tmp_path / "lab.yaml", model=model)
    args = ["feedforward", "--model", model, "--reference", ref, "--config", lab]
    assert main([*args, "--out", str(tmp_path / "drive.csv")]) == 0
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(
        "/**/reference_generator:\n  ros__parameters:\n    scenario:\n      type: csv\n"
        f"      file: {ref}\n      column: reference\n",
        encoding="utf-8",
    )
    sim = ["simulate", "--config", lab, "--scenario", str(scenario)]
    assert main([*sim, "--out", str(tmp_path / "sim.csv")]) == 0
    ff, simulated = read_drive_csv(tmp_path / "drive.csv"), load_run(tmp_path / "sim.csv")
    assert ff.voltage.size == simulated.voltage.size == 400
    np.testing.assert_allclose(ff.voltage, simulated.voltage, rtol=1e-12, atol=1e-15)
    assert ff.voltage[0] <= V_MAX / FS / 0.1 * (1 + 1e-12)  # the soft start acted in both


@pytest.mark.parametrize("first, warned", [(0.0, False), (0.005e-6, False), (1e-6, True)])
def test_a_reference_near_rest_is_not_warned_about(tmp_path, capsys, first, warned):
    model = _rate_dependent_model(tmp_path / "m.yaml")
    y = np.linspace(first, 1e-6, 100)
    ref = _reference(tmp_path / "r.csv", y)
    args = [
        "feedforward",
        "--model",
        model,
        "--reference",
        ref,
        "--config",
        _lab(tmp_path / "l.yaml"),
    ]
    assert main([*args, "--out", str(tmp_path / "d.csv")]) == 0
    assert ("not at rest" in capsys.readouterr().err) is warned
