"""Issue 26 item 6: what the run cannot do as written is refused before anything runs,
one line naming the value, exit status 2: a reference with content above half the
sample rate, a scenario event after the end of the run, a model with a non-finite
number (at load, in ``feedforward``, ``simulate``, ``run``'s pre-start check and the
stage blocks the nodes build)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.core.reference import check_rate_and_events
from piezo_openloop.errors import ParamsError
from piezo_openloop.graph.chain import BUILDERS
from piezo_openloop.graph.preflight import check_run
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.identify import read_model
from piezo_openloop.params.resources import resolve_config

MODEL = resolve_config("default").parent / "models" / "bimorph.yaml"


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(
    ("scenario", "words"),
    [
        ({"type": "sine", "frequency_hz": 40000.0}, ["40000 Hz", "fs/2 = 500 Hz"]),
        ({"type": "triangle", "frequency_hz": 600.0}, ["600 Hz", "fs/2 = 500 Hz"]),
        ({"type": "multisine", "frequencies_hz": [1.0, 501.0]}, ["501 Hz", "frequencies_hz"]),
        ({"type": "chirp", "f_end_hz": 2000.0}, ["2000 Hz", "f_end_hz"]),
        ({"type": "step", "start_time_s": 5.0}, ["5 s", "duration_s = 2 s"]),
        (
            {"type": "staircase", "levels_m": [1e-6, 2e-6, 3e-6], "dwell_s": 1.0},
            ["level 3 of 3", "2.1 s", "duration_s = 2 s"],
        ),
        (
            {"type": "piecewise_linear", "times_s": [0.0, 1.0, 3.0], "levels_m": [0.0, 1e-6, 0.0]},
            ["times_s", "3.1 s", "duration_s = 2 s"],
        ),
    ],
)
def test_simulate_refuses_what_the_run_cannot_play(tmp_path, capsys, scenario, words):
    args = ["simulate", "--out", str(tmp_path / "bag")]
    for key, value in scenario.items():
        args += ["--set", f"reference_generator:scenario.{key}={value}"]
    assert main(args) == 2
    line = _one_error_line(capsys)
    for word in words:
        assert word in line, line
    assert not (tmp_path / "bag").exists()


def test_what_the_run_can_play_is_accepted():
    # at fs/2 exactly, an excitation starting on the last sample, a staircase whose last
    # level starts within the run, a piecewise-linear end at the duration: all played
    for scenario in (
        {"type": "sine", "frequency_hz": 500.0},
        {"type": "step", "start_time_s": 1.999},
        {"type": "staircase", "levels_m": [1e-6, 2e-6], "dwell_s": 1.0},
        {"type": "piecewise_linear", "times_s": [0.0, 1.9], "levels_m": [0.0, 1e-6]},
        {"type": "hold", "start_time_s": 9.0},
    ):
        check_rate_and_events(scenario, 1000.0)
    with pytest.raises(ValueError, match="start_time_s"):
        check_rate_and_events({"type": "step", "start_time_s": 2.0}, 1000.0)


def test_every_shipped_scenario_passes_the_checks():
    folder = resolve_config("default").parent / "scenarios"
    for path in sorted(folder.glob("*.yaml")):
        check_run(resolve_run("default", str(path)))  # raises on a refusal


def _nan_model(tmp_path: Path, key: str, value: str = ".nan") -> Path:
    lines = MODEL.read_text(encoding="utf-8").splitlines()
    out = []
    for line in lines:
        if line.strip().startswith(f"{key}:"):
            line = line[: line.index(":") + 1] + f" {value}"
        out.append(line)
    path = tmp_path / "model.yaml"
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    assert value in path.read_text(encoding="utf-8")
    return path


def test_feedforward_refuses_a_model_with_a_nan_static_gain(tmp_path, capsys):
    model = _nan_model(tmp_path, "static_gain_m_per_v")
    ref = tmp_path / "ref.csv"
    t = np.arange(200) / 1000.0
    ref.write_text(
        "time,reference\n" + "".join(f"{a},{30e-6 * (a > 0.05)}\n" for a in t), encoding="utf-8"
    )
    out = tmp_path / "drive.csv"
    args = ["feedforward", "--model", str(model), "--reference", str(ref), "--out", str(out)]
    assert main([*args, "--default-limits"]) == 2
    line = _one_error_line(capsys)
    assert "static_gain_m_per_v" in line and "not finite" in line, line
    assert not out.exists()


def test_a_nonfinite_number_anywhere_in_a_model_is_refused_by_name(tmp_path, capsys):
    model = _nan_model(tmp_path, "b_per_v", ".inf")  # the hysteresis inverse's model
    with pytest.raises(ParamsError, match=r"hysteresis\.b_per_v' is not finite \(inf\)"):
        read_model(model)
    over = {s: {"model_file": str(model)} for s in BUILDERS}
    run = resolve_run("default", None, over)
    with pytest.raises(ParamsError, match=r"hysteresis\.b_per_v"):
        check_run(run)  # run's pre-start check
    for stage, build in BUILDERS.items():  # the blocks each stage node builds
        with pytest.raises(ParamsError, match=r"hysteresis\.b_per_v"):
            build(run[stage])
    assert main(["simulate", "--out", str(tmp_path / "b"), *_sets(over)]) == 2
    assert "hysteresis.b_per_v" in _one_error_line(capsys)


def test_an_inline_nonfinite_model_number_is_refused(tmp_path, capsys):
    args = ["simulate", "--out", str(tmp_path / "b")]
    args += ["--set", "creep_compensator:creep.static_gain=.nan"]
    assert main(args) == 2
    line = _one_error_line(capsys)
    assert "creep.static_gain" in line and "not finite" in line, line


def _sets(over: dict) -> list[str]:
    out = []
    for node, values in over.items():
        for key, value in values.items():
            out += ["--set", f"{node}:{key}={value}"]
    return out


@pytest.mark.ros
@pytest.mark.parametrize("node", list(BUILDERS))
def test_a_stage_node_refuses_a_nonfinite_model_by_name(ros_env, tmp_path, node):
    import subprocess
    import sys

    model = _nan_model(tmp_path, "static_gain_m_per_v")
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", node, "--ros-args"]
    cmd += ["-p", f"model_file:={model}"]
    out = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "static_gain_m_per_v" in out.stderr and "not finite" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
