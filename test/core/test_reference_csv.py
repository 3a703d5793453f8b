"""The csv scenario: a reference (m) or a drive (V) played from a CSV through the chain."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.core.reference import reference_signal, sample_count, sample_times
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.registry import STAGES


def _csv(path, t, **cols):
    names = ["time", *cols]
    rows = np.column_stack([t, *cols.values()])
    np.savetxt(path, rows, delimiter=",", header=",".join(names), comments="")
    return str(path)


def test_csv_reference_is_interpolated_and_lasts_the_file(tmp_path):
    t = np.arange(0, 1.0, 0.01)
    f = _csv(tmp_path / "ref.csv", t, reference=2e-6 * t)
    scenario = {"type": "csv", "file": f}
    assert sample_count(scenario, 1000.0) == 1000
    y = reference_signal(scenario, sample_times(1000, 1000.0))
    np.testing.assert_allclose(y[::10], 2e-6 * t, rtol=0, atol=1e-18)
    assert y[5] == pytest.approx(2e-6 * 0.005)


def test_csv_errors_name_the_file(tmp_path):
    f = _csv(tmp_path / "bad.csv", np.arange(3.0), voltage=np.ones(3))
    with pytest.raises(ValueError, match="bad.csv: no column 'reference'"):
        sample_count({"type": "csv", "file": f}, 100.0)


def test_a_drive_csv_reaches_the_driver_with_the_stages_bypassed(tmp_path):
    run0 = resolve_run("default", None, {s: {"enabled": False} for s in STAGES})
    k = run0["hysteresis_inverse"]["static_gain_m_per_v"]
    t = np.arange(0, 0.5, 1e-3)
    v = 10.0 * (1.0 - np.cos(2 * np.pi * 2.0 * t))  # from rest: the soft start leaves it
    f = _csv(tmp_path / "drive.csv", t, voltage=v)
    scenario = {"type": "csv", "file": f, "column": "voltage", "scale": k}
    over = {s: {"enabled": False} for s in STAGES}
    over["reference_generator"] = {"scenario": scenario}
    data = simulate_run(resolve_run("default", None, over))
    np.testing.assert_allclose(data.voltage, v, rtol=1e-9, atol=1e-9)
