"""validate and its core (identify/validation.py), the check drive's verdict
(calibrate/safety.py), LAB.yaml's required limits and the short plan: no ROS."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.calibrate.drives import calibration_drives, check_drive, held_out_from
from piezo_openloop.calibrate.safety import check_response
from piezo_openloop.cli.main import main
from piezo_openloop.errors import CommandError
from piezo_openloop.identify.validation import part_windows, score_run
from piezo_openloop.io.run_data import RunData

FS = 1000.0


def _run(v: np.ndarray, y: np.ndarray) -> RunData:
    return RunData(time=np.arange(v.size) / FS, drive_voltage=v, displacement=y, sample_rate_hz=FS)


def test_a_model_that_is_the_record_scores_100_and_the_tare_takes_the_offset():
    t = np.arange(3000) / FS
    v = 50 + 40 * np.sin(2 * np.pi * t)
    k = 1.2e-6
    run = _run(v, k * v + 3e-6)  # a sensor offset of 3 um
    raw = score_run({"static_gain_m_per_v": k}, run, tare=False)
    tared = score_run({"static_gain_m_per_v": k}, run, tare=True)
    assert tared.fit_pct == pytest.approx(100.0)
    assert tared.max_error_pct == pytest.approx(0.0, abs=1e-9)
    assert tared.sensor_offset_m == pytest.approx(3e-6)
    assert raw.fit_pct < 95 and raw.fit_raw_pct == pytest.approx(tared.fit_raw_pct)
    assert raw.max_error_pct == pytest.approx(100 * 3e-6 / np.ptp(k * v), rel=1e-6)


def test_score_from_scores_the_tail_only():
    v = np.concatenate([np.linspace(0, 10, 1000), np.linspace(10, 0, 1000)])
    y = 1e-6 * v
    y[:1000] += 1e-6  # wrong in the first half only
    assert score_run({"static_gain_m_per_v": 1e-6}, _run(v, y), score_from=1.0).fit_pct > 99.99
    assert score_run({"static_gain_m_per_v": 1e-6}, _run(v, y)).fit_pct < 90


def test_the_windows_split_every_sample_once():
    v = np.concatenate([np.zeros(100), np.full(200, 5.0), np.linspace(5, 0, 300)])
    w = part_windows(v, FS)
    total = w["hysteresis"].astype(int) + w["creep"] + w["dynamics"]
    assert np.all(total == 1)
    assert w["dynamics"][100] and w["creep"][250] and w["hysteresis"][450]


def test_validate_reproduces_the_readme_fit_on_the_yan9a_records(yan9a_dir: Path, tmp_path, capsys):
    model = tmp_path / "model.yaml"
    args = ["identify", "--data", f"hysteresis={yan9a_dir / 'model.csv'}", "--parts"]
    assert main([*args, "hysteresis", "--out", str(model)]) == 0
    capsys.readouterr()
    test_csv = str(yan9a_dir / "test.csv")
    assert main(["validate", "--model", str(model), "--data", test_csv, "--tare", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["records"][0]
    print(f"yan9a test.csv: fit {row['fit_pct']:.2f} % tared, {row['fit_raw_pct']:.2f} % not")
    assert row["fit_pct"] == pytest.approx(97.73, abs=0.005)  # README
    assert row["fit_raw_pct"] == pytest.approx(95.03, abs=0.005)
    assert set(row["parts"]) == {"hysteresis", "creep", "dynamics"}
    assert row["baseline"]["fit_pct"] < row["fit_pct"]
    assert main(["validate", "--model", str(model), "--data", test_csv]) == 0
    assert "95.03" in capsys.readouterr().out


def test_validate_of_a_missing_model_is_one_line(tmp_path, capsys):
    assert main(["validate", "--model", str(tmp_path / "no.yaml"), "--data", "x.csv"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def _check(y_of_v):
    v, rest, hold = check_drive(-30.0, 150.0, FS)
    return v, y_of_v(v), rest, hold


def test_the_check_passes_a_sensor_that_follows():
    rng = np.random.default_rng(1)
    v, y, rest, hold = _check(lambda v: 1e-6 * v + 1e-9 * rng.standard_normal(v.size))
    assert check_response(v, y, rest, hold, "displacement") == pytest.approx(1e-6, rel=0.01)


@pytest.mark.parametrize(
    ("y_of_v", "says"),
    [
        (None, "nobody publishes"),
        (lambda v: np.full(v.size, np.nan), "nobody publishes"),
        (lambda v: 1e-9 * np.random.default_rng(2).standard_normal(v.size), "does not respond"),
        (lambda v: -1e-6 * v, "wrong sign"),
        (lambda v: np.minimum(1e-6 * v, 4e-6) + 1e-10 * np.sin(v * 7), "saturates"),
    ],
)
def test_the_check_names_what_is_wrong(y_of_v, says):
    v, rest, hold = check_drive(-30.0, 150.0, FS)
    y = None if y_of_v is None else y_of_v(v)
    with pytest.raises(CommandError, match=says):
        check_response(v, y, rest, hold, "displacement")


def test_the_check_drive_stays_within_its_share_of_the_range():
    v, _, _ = check_drive(-30.0, 150.0, FS)
    assert v[0] == v[-1] == 0.0
    assert np.max(np.abs(v)) == pytest.approx(0.05 * 180.0)


def test_calibrate_refuses_a_lab_without_explicit_limits(tmp_path, capsys):
    lab = tmp_path / "lab.yaml"
    lab.write_text(
        "/**/plant_simulator:\n  ros__parameters:\n    preset: bimorph\n"
        "/**/actuator_driver:\n  ros__parameters:\n    limits:\n      v_max: 100.0\n",
        encoding="utf-8",
    )
    assert main(["calibrate", "--config", str(lab), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "limits.v_min" in err[0]
    assert not (tmp_path / "out").exists()  # nothing planned, nothing played


def test_the_short_plan_compresses_the_slow_drives_only():
    full = calibration_drives(-30.0, 150.0, 5000.0)
    short = calibration_drives(-30.0, 150.0, 5000.0, time_scale=0.1)
    assert set(full) == set(short)
    for name in ("rates", "step_train", "small_signal"):
        assert np.array_equal(full[name][1], short[name][1])
    assert short["creep"][1].size < 0.15 * full["creep"][1].size
    assert np.max(short["hysteresis"][1]) == np.max(full["hysteresis"][1]) == 150.0
    cut = held_out_from("hysteresis", full["hysteresis"][1])
    assert full["hysteresis"][1][cut - 1] == 150.0 and np.max(full["hysteresis"][1][cut:]) < 150


def test_a_hardware_record_fills_short_gaps_and_refuses_long_ones():
    from piezo_openloop.calibrate.session import _trimmed

    v = np.concatenate([np.zeros(100), np.linspace(0, 50, 800), np.zeros(100)])
    y = 1e-6 * v
    y[:30] = np.nan  # the resting start: dropped
    y[400:405] = np.nan  # 5 ms: filled
    said: list[str] = []
    run = _trimmed(_run(v, y), v.size, False, "hysteresis", said.append)
    assert len(run) == v.size - 30 and np.all(np.isfinite(run.displacement))
    assert run.displacement[400 - 30] == pytest.approx(1e-6 * v[400], rel=1e-6)
    assert said and "5 lost" in said[0]
    long = 1e-6 * v
    long[300:400] = np.nan  # 0.1 s in the middle of the ramp: 10 % of the record
    with pytest.raises(CommandError, match="gaps longer than"):
        _trimmed(_run(v, long), v.size, False, "hysteresis", said.append)
    with pytest.raises(CommandError, match="missing"):  # the simulator loses nothing
        _trimmed(_run(v, y), v.size, True, "hysteresis", said.append)
