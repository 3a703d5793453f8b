"""The sequential path's reference frame (docs/models.md s.1 "Reference frame",
identify/hysteresis_part.py: rest_frame): the fitted offset is split into the records'
sensor offset (reported, written to the model file, used by validate) and H's level,
as the joint path does; a zero reference asks for the rest voltage."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.core.hysteresis import (
    PrandtlIshlinskii,
    hysteresis_from_params,
    uniform_thresholds,
)
from piezo_openloop.identify import identify_model, read_model, write_model
from piezo_openloop.io.run_data import RunData

FS = 100.0  # Hz
OFFSET = 3e-6  # m: the sensor reads 3 um at rest


def _actuator() -> PrandtlIshlinskii:
    r = uniform_thresholds(100.0, 5)
    return PrandtlIshlinskii(r, [0.5e-6, 0.2e-6, 0.1e-6, 0.1e-6, 0.05e-6])


def _record(start_at_rest: bool) -> RunData:
    t = np.arange(round(30 * FS)) / FS
    tri = 50.0 - 50.0 * np.cos(2 * np.pi * 0.1 * t)  # 0 .. 100 V, 0.1 Hz
    if start_at_rest:
        v = np.concatenate([np.zeros(round(0.5 * FS)), tri])  # 0.5 s at rest first
    else:
        v = tri[round(2.5 * FS) :]  # starts half way up (50 V)
    plant = _actuator()
    plant.reset()
    y = plant.process(v) + OFFSET
    return RunData(time=np.arange(v.size) / FS, drive_voltage=v, displacement=y, sample_rate_hz=FS)


def _identify(run: RunData, **options):
    opts = {"hysteresis_model": "pi", "n_operators": 5, "threshold_method": "uniform", **options}
    return identify_model([("hysteresis", run)], ["hysteresis"], opts)


def test_records_from_rest_are_tared_and_a_zero_reference_asks_for_0_v():
    model = _identify(_record(True))
    d = model.details["hysteresis"]
    assert d["frame"] == "rest-anchored"
    assert next(iter(d["sensor_offsets_m"].values())) == pytest.approx(OFFSET, abs=1e-12)
    h = hysteresis_from_params(model.params["hysteresis"])
    h.reset()
    # H keeps its fitted level at rest (small here), not the 3 um of the sensor
    assert abs(float(h.process(np.zeros(1))[0])) < 0.2e-6
    inv = h.inverse()
    inv.reset()
    # V: the rest, not the -6 V that would cancel the sensor's 3 um
    assert abs(float(inv.process(np.zeros(1))[0])) < 0.5


def test_records_away_from_rest_get_a_free_offset_carried_to_validate(tmp_path, capsys):
    run = _record(False)
    model = _identify(run, record_start="rest")  # at rest at 0 V before it, as yan9a
    d = model.details["hysteresis"]
    assert d["frame"] == "free offset"
    h = hysteresis_from_params(model.params["hysteresis"])
    h.reset()
    assert float(h.process(np.zeros(1))[0]) == pytest.approx(0.0, abs=1e-15)  # H(rest) = 0
    offset = next(iter(d["sensor_offsets_m"].values()))
    assert offset == pytest.approx(OFFSET, abs=0.2e-6)
    path = tmp_path / "m.yaml"
    write_model(model, path)
    assert read_model(path).details["sensor"]["offset_m"] == pytest.approx(offset, rel=1e-12)
    csv = tmp_path / "run.csv"
    rows = np.column_stack([run.time, run.drive_voltage, run.displacement])
    body = "\n".join(",".join(f"{v!r}" for v in r) for r in rows.tolist())
    csv.write_text(f"# sample_rate_hz: {FS:g}\ntime,voltage,displacement\n{body}\n")
    assert main(["validate", "--model", str(path), "--data", str(csv), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["records"][0]
    # nothing taken from the record: the identification's offset puts the model on it
    assert row["fit_pct"] > 99.5 and row["sensor_offset_m"] == pytest.approx(offset)
