"""calibrate on "hardware topics": LAB.yaml names no plant preset, so the graph runs
without the simulator, in real time, and the actuator is a lab's: a stand-in amplifier
node (standin_amplifier.py) takes ``drive_voltage`` and a stand-in sensor node
(standin_sensor.py) publishes ``displacement`` with another QoS than the package's (the
default QoS, or the sensor-data QoS: best effort), each a separate plain rclpy process
that imports nothing of this package.  And the bad labs: a sensor topic nobody
publishes, a sensor of the wrong sign: one line, exit 2, the actuator driven no further
than the check drive (the sensor best effort there)."""

from __future__ import annotations

import re
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.errors import RunDataError
from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.identify import read_model
from piezo_openloop.io import load_run

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent
V_MIN, V_MAX = -10.0, 60.0


def lab_text(input_qos: str) -> str:
    """LAB.yaml: the driver's limits, 200 Hz, the sensor's QoS for the two nodes that
    subscribe displacement, a lag bound a loaded CI machine does not reach."""
    return (
        f"/**/actuator_driver:\n  ros__parameters:\n    limits:\n      v_min: {V_MIN}\n"
        f"      v_max: {V_MAX}\n"
        f"/**/reference_generator:\n  ros__parameters:\n    input_qos: {input_qos}\n"
        # real time on a loaded machine: the lag bound (its own tests are in
        # test/faults) at 30 s, within what the chain buffers at 200 Hz (50 s)
        "    max_lag_s: 30.0\n"
        f"/**/recorder:\n  ros__parameters:\n    input_qos: {input_qos}\n"
        "/**:\n  ros__parameters:\n    channels: [tip]\n    sample_rate_hz: 200.0\n"
        "    samples_per_message: 1\n"  # the stand-ins speak JointState per sample
    )


@contextmanager
def standins(
    env: dict[str, str], logs: Path, *sensor_args: str, sensor: bool = True
) -> Iterator[None]:
    """The stand-in amplifier and (unless not ``sensor``) sensor, running meanwhile; the
    amplifier keeps its last output voltage in ``logs/amplifier_last.txt``."""
    amp = [sys.executable, str(HERE / "standin_amplifier.py")]
    amp += ["--last-file", str(logs / "amplifier_last.txt")]
    procs = [start_process(amp, env, logs / "amplifier.log")]
    if sensor:
        cmd = [sys.executable, str(HERE / "standin_sensor.py"), *sensor_args]
        procs.append(start_process(cmd, env, logs / "sensor.log"))
    names = ["amplifier.log", "sensor.log"][: len(procs)]
    try:
        up = wait_until(lambda: all("ready" in _text(logs / n) for n in names), timeout=60)
        assert up, [_text(logs / n) for n in names]
        yield
    finally:
        for proc in procs:
            stop_process(proc)


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8") if path.is_file() else ""


def _lab(root: Path, input_qos: str = "sensor_data") -> Path:
    lab = root / "lab.yaml"
    lab.write_text(lab_text(input_qos), encoding="utf-8")
    return lab


def test_calibrate_on_a_lab_amplifier_and_sensor(ros_env, tmp_path, capsys):
    """The sensor with the default QoS (reliable, volatile): with the sensor-data QoS
    this stand-in lost 35 % of the creep drive's samples at load 10 beside another
    graph test (more than calibrate accepts); a best-effort sensor is in the tests
    below."""
    lab, out = _lab(tmp_path, "reliable"), tmp_path / "out"
    with standins(ros_env, tmp_path, "--qos", "reliable"):
        rc = main(["calibrate", "--config", str(lab), "--out", str(out), "--time-scale", "0.1"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "the lab's hardware, real time" in captured.err
    model = read_model(out / "model.yaml")
    assert {"hysteresis", "creep"} <= set(model.params)
    assert 0.8e-6 < model.params["static_gain_m_per_v"] < 1.6e-6  # the stand-in's 0.8 + 0.4
    held_out = [ln for ln in captured.out.splitlines() if "(held out)" in ln]
    assert held_out, captured.out
    fit, err, base_fit, base_err = (
        float(x) for x in re.findall(r"(-?[\d.]+) %", held_out[0].split(":", 1)[1])
    )
    print(f"hardware topics, held-out minor loops: fit {fit:.2f} %, max error {err:.2f} % "
          f"of stroke (baseline V = y/k: {base_fit:.2f} %, {base_err:.2f} %)")  # fmt: skip
    assert fit > base_fit and err < base_err
    hyst = load_run(out / "bags" / "hysteresis")
    assert hyst.run_info.get("plant_preset", "") == ""  # no simulator in the graph


def _refused(env, tmp_path, capsys, *sensor_args: str, sensor: bool = True) -> tuple[str, Path]:
    lab, out = _lab(tmp_path), tmp_path / "out"
    with standins(env, tmp_path, *sensor_args, sensor=sensor):
        rc = main(["calibrate", "--config", str(lab), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    line = err[-1]
    assert line.startswith("piezo-openloop calibrate: error: check drive:")
    assert not (out / "bags" / "hysteresis").exists()  # no planned drive was played
    try:
        drive = load_run(out / "bags" / "check").voltage
    except RunDataError:  # nothing was recorded: the graph waited for the sensor, no drive
        drive = np.zeros(1)
    assert np.max(np.abs(drive)) <= 0.05 * (V_MAX - V_MIN) + 1e-9  # the check step, no more
    return line, out


def test_a_sensor_topic_nobody_publishes_is_one_line(ros_env, tmp_path, capsys):
    line, _ = _refused(ros_env, tmp_path, capsys, sensor=False)
    assert "nobody publishes" in line


def test_a_sensor_of_the_wrong_sign_is_one_line(ros_env, tmp_path, capsys):
    line, _ = _refused(ros_env, tmp_path, capsys, "--sign", "-1")
    assert "wrong sign" in line


def test_ctrl_c_leaves_the_actuator_at_rest_and_the_bag_readable(ros_env, tmp_path):
    """SIGINT to calibrate while the amplifier outputs the creep hold (far from rest): the
    drive's bag is finalized and readable, not marked complete, the actuator ramped back
    to rest (what the amplifier last output), status 130; the drives before it stay
    complete."""
    lab, out = _lab(tmp_path, "reliable"), tmp_path / "out"
    cmd = [sys.executable, "-m", "piezo_openloop.cli.main", "calibrate", "--config", str(lab)]
    cmd += ["--out", str(out), "--time-scale", "0.1"]
    log = tmp_path / "calibrate.log"
    with standins(ros_env, tmp_path, "--qos", "reliable"):
        proc = start_process(cmd, ros_env, log)

        def in_creep() -> bool:
            text = log.read_text(encoding="utf-8")
            return proc.poll() is not None or "playing" in text.partition("creep (creep")[2]

        ok = wait_until(in_creep, timeout=300) and proc.poll() is None
        assert ok, log.read_text(encoding="utf-8")
        away = tmp_path / "amplifier_last.txt"

        def holding() -> bool:  # the amplifier outputs the creep hold, far from rest
            text = _text(away).strip()
            return proc.poll() is not None or (bool(text) and float(text) > 1.0)

        assert wait_until(holding, timeout=120) and proc.poll() is None
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=240) == 130, log.read_text(encoding="utf-8")
    text = log.read_text(encoding="utf-8")
    assert "interrupted (SIGINT)" in text
    assert (out / "bags" / "hysteresis.done").is_file()
    assert not (out / "bags" / "creep.done").exists()
    creep = load_run(out / "bags" / "creep")  # readable as it is
    assert creep.voltage is not None and len(creep) > 0
    # at rest: the driver's watchdog ramped to its safe state (0 V) as the graph stopped,
    # or calibrate played the ramp to rest after it
    to_rest = out / "bags" / "creep_to_rest"
    final = load_run(to_rest).voltage if to_rest.exists() else creep.voltage
    assert final[np.isfinite(final)][-1] == pytest.approx(0.0, abs=1e-9)
    last = float((tmp_path / "amplifier_last.txt").read_text(encoding="utf-8"))
    assert last == pytest.approx(0.0, abs=1e-9)  # what the amplifier goes on holding
