"""Issue 28: disagreement never hidden, local events from the event itself (the ringing
record), a rerun with the augmented model, an action for every name."""

from __future__ import annotations

import argparse
import json
import re

import numpy as np
import pytest

from piezo_openloop.diagnose import diagnose
from piezo_openloop.diagnose.cli import handler, register
from piezo_openloop.diagnose.disagreement import action
from piezo_openloop.diagnose.effects import CATALOGUE
from piezo_openloop.diagnose.local import find_events, local_events
from piezo_openloop.diagnose.report import report_dict
from piezo_openloop.diagnose.workflow import compensation
from piezo_openloop.identify import identify_model
from piezo_openloop.identify.checks import PARTS
from piezo_openloop.identify.model_io import sensor_offset, write_model
from piezo_openloop.identify.options import CREEP_FORMS, HYSTERESIS_MODELS
from piezo_openloop.identify.result import IdentifiedModel
from piezo_openloop.io import write_lab_csv
from piezo_openloop.io.run_data import RunData
from piezo_openloop.params.files import dump_params
from piezo_openloop.workflows.studies.foreign_plants import (
    RINGING_MULTIPLE,
    first_order,
    make_ringing_case,
    mode_output,
    smeared_jump,
)

FS = 5000.0


def _cli(tmp_path, run: RunData, model, capsys) -> tuple[dict, str]:
    """``diagnose`` as a user runs it; ``model`` a model tree or an identified model
    (written as identify writes it: its sensor offset line too)."""
    write_lab_csv(tmp_path / "run.csv", run)
    if isinstance(model, IdentifiedModel):
        write_model(model, tmp_path / "model.yaml")
    else:
        dump_params(model, tmp_path / "model.yaml")
    parser = argparse.ArgumentParser()
    register(parser)
    args = parser.parse_args(
        ["--measured", str(tmp_path / "run.csv"), "--model", str(tmp_path / "model.yaml"),
         "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path / "plots")]
    )  # fmt: skip
    capsys.readouterr()
    assert handler(args) == 0
    return json.loads((tmp_path / "r.json").read_text()), capsys.readouterr().out


def test_every_effect_has_an_action_that_names_what_exists():
    """Each catalogue effect says why no stage compensates it and what to do then; the
    identify options, model classes and parts it names exist in identify."""
    for name, eff in CATALOGUE.items():
        assert eff.not_compensable and eff.action, name
        for model in re.findall(r"hysteresis_model=(\w+)", eff.action):
            assert model in HYSTERESIS_MODELS, (name, model)
        for form in re.findall(r"creep_form=(\w+)", eff.action):
            assert form in CREEP_FORMS, (name, form)
        for part in re.findall(r"--parts (\w+)", eff.action):
            assert part in PARTS, (name, part)
        # written under diagnosed.<name>: not compensable, the effect's own action
        reason = compensation(name, f"diagnosed.{name}")
        assert reason == f"not compensable: {eff.not_compensable}"
        assert action(name, reason) == eff.action
    assert "hysteresis_model=modified_pi" in CATALOGUE["hysteresis_asymmetry"].action
    assert "hysteresis_model=shaped_pi" in CATALOGUE["hysteresis"].action
    assert "input_shaper" in action("vibration", compensation("vibration", "shaper"))


def test_a_disagreement_no_effect_explains_is_reported_not_hidden(tmp_path, capsys):
    """A bump of the residual in one window (11 x the others' RMS) that no catalogue
    effect draws: reported as unexplained disagreement (text, JSON, plot), and the CLI
    does not say that the model explains the record."""
    t = np.arange(int(6.0 * 200.0)) / 200.0
    v = 50.0 + 40.0 * np.sin(2 * np.pi * t)
    bump = np.where((t >= 2.0) & (t < 2.3), 0.5e-6 * np.sin(np.pi * (t - 2.0) / 0.3) ** 2, 0.0)
    y = 1e-6 * v + bump + 0.02e-6 * np.random.default_rng(5).standard_normal(t.size)
    run = RunData(time=t, drive_voltage=v, displacement=y, sample_rate_hz=200.0)
    model = {"static_gain_m_per_v": 1e-6}
    d = diagnose(run, model, {"effects": ("creep",)})  # creep: no steps, not a candidate
    assert d.names == []
    (text,) = d.unexplained
    m = re.fullmatch(
        r"unexplained disagreement at ([\d.]+)-([\d.]+) s, ([\d.]+) times the rest", text
    )
    assert m, text
    t0, t1, times = map(float, m.groups())
    assert t0 <= 2.0 and t1 >= 2.3 and times >= 3.0
    rep = report_dict(d)
    assert rep["unexplained"] == [text]
    assert rep["disagreement_windows"][0]["explained_by"] is None
    # the whole catalogue: whatever it names, the statement stays true
    rep, out = _cli(tmp_path, run, model, capsys)
    open_windows = [w for w in rep["disagreement_windows"] if w["explained_by"] is None]
    assert open_windows, rep["disagreement_windows"]
    assert "the model explains the record" not in out
    assert "unexplained disagreement at" in out
    assert (tmp_path / "plots" / "disagreement.png").stat().st_size > 0


def test_the_issue_record_rings_after_a_smeared_jump_and_vibration_is_named(tmp_path, capsys):
    """The issue's record: 5 kHz, a 50 V jump along a 1 ms raised cosine (not a clean
    step) rings a 970 Hz mode (about 14 um peak to peak, down to 5 % in 10 ms), then a
    1 Hz sine; the model identified on the sine only.  The event is found from the
    record, its local spectrum peaks at the mode and decays; ``vibration`` is named,
    the rerun with the augmented model halves the held-out residual on the event."""
    t = np.arange(int(4.7 * FS)) / FS
    v = smeared_jump(t, 0.1, 10.0, 60.0, 0.001)
    v = np.where(t >= 0.7, 50.0 + 40.0 * np.sin(2 * np.pi * (t - 0.7) + np.arcsin(0.25)), v)
    k = 28e-6 / 50.0
    zeta = np.log(20.0) / (2 * np.pi * 970.0 * 0.01)
    clean = first_order(k * v, 2400.0, 1 / FS)
    y = first_order(k * mode_output(v, 970.0, zeta, 1 / FS), 2400.0, 1 / FS)
    after = (t >= 0.101) & (t < 0.111)
    assert 12e-6 < np.ptp((y - clean)[after]) < 16e-6
    y = y + 0.1e-6 * np.random.default_rng(3).standard_normal(t.size)
    run = RunData(time=t, drive_voltage=v, displacement=y, sample_rate_hz=FS)
    model = identify_model([("hysteresis", run.select(t >= 0.7))], ["hysteresis"])
    (event,) = find_events(v, y, FS)
    assert abs(t[event] - 0.1) < 0.002
    d = diagnose(run, model)
    (local,) = local_events(t, v, d.measured, d.predicted_before, FS)  # the model's frame
    assert local["rings"] and abs(local["peak_hz"] - 970.0) < 0.05 * 970.0
    assert 0.001 < local["decay_s"] < 0.01  # 1/e time; 5 % after 3 of them
    assert d.names == ["vibration"], d.names
    eff = d.effects[0]
    assert abs(eff["parameters"]["wn"] / (2 * np.pi) - 970.0) < 0.05 * 970.0
    assert eff["evidence"]["present"] and eff["compensated_by"] == "input_shaper"
    assert d.rerun["scope"] == "events" and d.rerun["halved"], d.rerun
    rep, out = _cli(tmp_path, run, model, capsys)
    # the model file's '# sensor_offset_m' line is what the CLI takes off the record
    assert rep["sensor_offset_m"] == pytest.approx(sensor_offset(model), abs=1e-12)
    assert rep["sensor_offset_m"] == pytest.approx(d.sensor_offset_m, abs=1e-12)
    assert rep["effects"][0]["name"] == "vibration" and rep["effects"][0]["action"]
    assert "missing effects: vibration" in out and "halved" in out
    assert all(w["explained_by"] for w in rep["disagreement_windows"])


@pytest.mark.parametrize("index", range(3))
def test_the_foreign_ringing_case_is_named_vibration(index):
    """The foreign family's ringing row (seed 28, not the report's 17): the ring after
    the jump is >= 10 x the noise, ``vibration`` is named first at the mode's frequency
    and the model as written halves the held-out residual on the event."""
    case = make_ringing_case(np.random.default_rng([28, 9, index]))
    assert case.ring_peak_m >= RINGING_MULTIPLE[0] * case.plant.noise_m * 0.999
    model = identify_model([("hysteresis", case.steady)], ["hysteresis"])
    d = diagnose(case.measured, model)
    assert d.names[:1] == ["vibration"], d.names
    f = d.effects[0]["parameters"]["wn"] / (2 * np.pi)
    assert abs(f - case.mode_hz) < 0.1 * case.mode_hz, (f, case.mode_hz)
    assert d.rerun["halved"], d.rerun


def test_diagnose_compares_in_the_model_frame():
    """A sensor offset shifts the record, not the diagnosis: the same ringing case read
    5 um higher, with the sensor offset 5 um higher, gives the same names and residuals;
    ignoring the offset does not (the offset alone then looks like a missing effect)."""
    import dataclasses

    case = make_ringing_case(np.random.default_rng([28, 9, 1]))
    model = identify_model([("hysteresis", case.steady)], ["hysteresis"])
    d = diagnose(case.measured, model)
    m = case.measured
    shifted = dataclasses.replace(m, displacement=m.displacement + 5e-6)
    again = diagnose(shifted, model.params, {"sensor_offset_m": sensor_offset(model) + 5e-6})
    assert again.names == d.names
    assert again.holdout_rms_before == pytest.approx(d.holdout_rms_before, rel=1e-6)
    ignored = diagnose(shifted, model.params)
    assert ignored.holdout_rms_before > 2 * d.holdout_rms_before
    for bad in ("5e-6", float("nan"), True):
        with pytest.raises(ValueError, match="sensor_offset_m"):
            diagnose(m, model.params, {"sensor_offset_m": bad})
