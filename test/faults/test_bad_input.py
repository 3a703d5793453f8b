"""Issue 15 item 6: every bad input is one line on stderr and exit status 2, never a
traceback, and leaves no output that looks valid; JSON output is valid JSON."""

from __future__ import annotations

import json
import subprocess
import warnings

import numpy as np
import pytest
from fault_procs import CLI

from piezo_openloop.cli.main import main
from piezo_openloop.io import write_lab_csv
from piezo_openloop.io.json_out import dumps_finite

S = "reference_generator:scenario."


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "malformed.yaml").write_text("/**:\n  ros__parameters:\n    a: [1, 2\n")
    (d / "latin1.yaml").write_bytes(b"\xff\xfe/**:\n  ros__parameters: {}\n")
    (d / "unknown_key.yaml").write_text(
        "/**:\n  ros__parameters:\n    static_gain_m_per_v: 1.3e-6\n    hysteresys: {}\n"
    )
    (d / "gain.yaml").write_text("/**:\n  ros__parameters:\n    static_gain_m_per_v: 1.3e-6\n")
    corrupt = d / "corrupt"
    corrupt.mkdir()
    (corrupt / "corrupt.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 200)
    t = np.arange(400) / 200.0
    huge = main_run_data(t, 1e305)
    write_lab_csv(d / "huge.csv", huge)
    write_lab_csv(d / "fine.csv", main_run_data(t, 1.0))
    return d


def main_run_data(t, scale):
    from piezo_openloop.io import RunData

    v = 45.0 + 40.0 * np.sin(2 * np.pi * 0.5 * t)
    return RunData(time=t, drive_voltage=v, displacement=scale * 1.3e-6 * v, sample_rate_hz=200.0)


CASES = [
    (["simulate", "--config", "{d}/malformed.yaml"], "malformed.yaml"),
    (["simulate", "--config", "{d}/latin1.yaml"], "latin1.yaml"),
    (["simulate", "--set", "plant_simulator:seed=[1"], "--set"),
    (["simulate", "--set", "plant_simulator:seed=!!python/object:os.system {}"], "--set"),
    (["simulate", "--set", "actuator_driver:limits.safe_voltage=500"], "safe_voltage"),
    (["simulate", "--set", S + "type=staircase", "--set", S + "levels_m=[]"], "levels_m"),
    (["simulate", "--set", S + "type=multisine", "--set", S + "frequencies_hz=[]"], "frequencies"),
    (
        [
            "simulate",
            "--set",
            S + "type=piecewise_linear",
            "--set",
            S + "levels_m=[1e-6,2e-6]",
            "--set",
            S + "times_s=[1.0,0.5]",
        ],
        "times_s",
    ),
    (["compare", "{d}/corrupt", "--baseline", "{d}/corrupt"], "corrupt"),
    (["identify", "--data", "{d}/fine.csv", "--parts", "bogus", "--out", "{d}/m.yaml"], "--parts"),
    (
        [
            "identify",
            "--data",
            "{d}/fine.csv",
            "--parts",
            "hysteresis,vibration",
            "--out",
            "{d}/m.yaml",
        ],
        "--parts",
    ),
    (["diagnose", "--measured", "{d}/fine.csv", "--model", "{d}/unknown_key.yaml"], "hysteresys"),
    (
        [
            "diagnose",
            "--measured",
            "{d}/huge.csv",
            "--model",
            "{d}/gain.yaml",
            "--json",
            "{d}/d.json",
        ],
        "not finite",
    ),
]


@pytest.mark.parametrize("args, fragment", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_is_one_line_exit_2(files, args, fragment, capsys, monkeypatch):
    monkeypatch.chdir(files)
    status = main([a.replace("{d}", str(files)) for a in args])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and fragment in err
    assert not (files / "m.yaml").exists() and not (files / "d.json").exists()
    assert not (files / "bags").exists(), "an output that looks valid"


def test_diagnose_of_values_near_float_range_prints_no_numpy_warnings(files, monkeypatch):
    """Only the one-line refusal: numpy's overflow warnings would print before it."""
    monkeypatch.chdir(files)
    args = ["diagnose", "--measured", "huge.csv", "--model", "gain.yaml"]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert main(args) == 2
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)], seen[:3]


def test_bad_limit_in_run_leaves_no_bag(tmp_path, ros_env):
    bag = tmp_path / "bag"
    args = ["run", "--bag", str(bag), "--set", "actuator_driver:limits.safe_voltage=500"]
    out = subprocess.run([*CLI, *args], env=ros_env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "safe_voltage" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not bag.exists()


def test_json_has_no_nan_or_infinity_tokens():
    text = dumps_finite({"a": float("nan"), "b": [float("inf"), np.float64(-np.inf)], "c": 1.5})
    assert json.loads(text) == {"a": None, "b": [None, None], "c": 1.5}
    assert "NaN" not in text and "Infinity" not in text
