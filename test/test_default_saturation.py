"""The default configuration drives within the preset amplifier's real range
(-30..150 V): the shipped slow scenarios beat their baseline, and the drive never sits
at a driver limit; `feedforward` reports the share of samples at each limit and warns."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.core import metrics
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.registry import STAGES

OFF = {s: {"enabled": False} for s in STAGES}


def _worst_error_pct(data) -> float:
    lo, hi = metrics.error_percent_of_stroke(data.displacement, data.reference)
    return max(abs(lo), abs(hi))


@pytest.mark.parametrize("scenario", ["triangle_60v", "sine_0p1hz"])
def test_shipped_slow_scenarios_beat_the_baseline_unsaturated(scenario):
    run = resolve_run("default", scenario)
    driver = run["actuator_driver"]
    assert driver["limits.v_min"] == -30.0 and driver["limits.v_max"] == 150.0
    compensated = simulate_run(run)
    baseline = simulate_run(resolve_run("default", scenario, OFF))
    assert _worst_error_pct(compensated) < 0.5 * _worst_error_pct(baseline)
    shares = metrics.saturation_shares(compensated.voltage, -30.0, 150.0)
    assert shares == {"v_min": 0.0, "v_max": 0.0}
    assert float(np.min(compensated.voltage)) < 0.0  # the negative drive is used


def test_saturation_shares_count_samples_at_each_limit():
    v = np.array([0.0, 0.0, 5.0, 10.0, 3.0])
    assert metrics.saturation_shares(v, 0.0, 10.0) == {"v_min": 0.4, "v_max": 0.2}
    assert metrics.saturation_warning({"v_min": 0.0, "v_max": 0.0}, 0.0, 10.0) is None
    assert "40 % of samples at v_min" in metrics.saturation_warning(
        {"v_min": 0.4, "v_max": 0.0}, 0.0, 10.0
    )


def test_feedforward_warns_when_the_drive_sits_at_a_limit(tmp_path, capsys):
    from piezo_openloop.params.resources import config_dir

    t = np.arange(0, 2.0, 1e-3)
    ref = 40e-6 * (1 - np.cos(2 * np.pi * 0.5 * t)) / 2
    csv = tmp_path / "ref.csv"
    np.savetxt(csv, np.column_stack([t, ref]), delimiter=",", header="time,reference", comments="")
    model = config_dir() / "models" / "bimorph.yaml"
    narrow = tmp_path / "narrow.yaml"
    narrow.write_text(
        "/piezo/actuator_driver:\n  ros__parameters:\n    limits:\n      v_min: 0.0\n"
        "      v_max: 10.0\n",
        encoding="utf-8",
    )
    args = ["feedforward", "--model", str(model), "--reference", str(csv)]
    assert main([*args, "--out", str(tmp_path / "a.csv"), "--config", str(narrow)]) == 0
    out = capsys.readouterr()
    assert "at driver limits:" in out.out
    assert "warning: drive saturated" in out.err and "v_max = 10 V" in out.err
    assert main([*args, "--out", str(tmp_path / "b.csv"), "--default-limits"]) == 0
    out = capsys.readouterr()
    assert "0 % at v_min -30 V, 0 % at v_max 150 V" in out.out
    assert "warning" not in out.err
