"""The pytest plugin users get (piezo_openloop.testing, entry point pytest11): a graph
without the simulator with a stand-in sensor in the test process, readers of the
signals, and the teardown of every process when a test fails or is interrupted (a
pytest of its own on a test file written here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.graph.launcher import MANAGER
from piezo_openloop.graph.procs import wait_until
from piezo_openloop.registry import start_order

pytestmark = pytest.mark.ros

#: every node in lockstep, JointState per sample (what a stand-in in the test speaks)
SHORT = {
    "*": {"samples_per_message": 1},
    "reference_generator": {"pacing": "lockstep", "scenario": {"duration_s": 0.2}},
}


def test_the_plugin_is_registered_by_the_install():
    from importlib.metadata import entry_points

    found = {e.name: e.value for e in entry_points(group="pytest11")}
    assert found.get("piezo_openloop") == "piezo_openloop.testing.plugin"


def test_a_stand_in_sensor_in_the_test_in_place_of_the_simulator(piezo_graph, ros_probe):
    """The graph less plant_simulator; a 2 um/V sensor in the test process answers every
    drive sample with its stamp; a reader sees every voltage command."""
    sensor = ros_probe.publisher("displacement")
    ros_probe.subscribe(
        "drive_voltage",
        lambda stamps, names, volts: sensor.publish(stamps, names, 2e-6 * volts),
        on_end=sensor.publish_end,
    )
    commands = ros_probe.reader("voltage_command")
    run = piezo_graph.run("default", None, SHORT, without=["plant_simulator"])
    assert "plant_simulator" not in run.processes.procs
    # the managed driver's lifecycle manager is a process of the run too
    expected = set(start_order("open_loop")) - {"plant_simulator"} | {MANAGER}
    assert set(run.result.statuses) == expected
    data = run.data()
    assert data.time.size == 200
    np.testing.assert_allclose(data.displacement, 2e-6 * data.drive_voltage, rtol=1e-15)
    assert commands.wait_for_end(60.0)  # the end-of-stream came through
    assert len(commands) == 200
    assert commands.stamps[0] == data.t0_ns and np.all(np.diff(commands.stamps) == 1_000_000)
    np.testing.assert_allclose(commands.values[:, 0], data.voltage_command, rtol=1e-15)
    # the chain up to the driver is the offline chain's; the stand-in is not the simulator
    run.assert_matches_offline(("reference", "voltage_command", "drive_voltage"))
    with pytest.raises(AssertionError, match="displacement"):
        run.assert_matches_offline(("displacement",))


INNER = """
import os, signal
from piezo_openloop.graph.procs import wait_until

def test_inner(piezo_graph):
    graph = piezo_graph.start("default", None, {{}}, nodes=["actuator_driver", "plant_simulator"])
    assert wait_until(lambda: "plant_simulator" in graph.processes.procs, 10)
    with open({pids!r}, "w") as f:
        f.write(" ".join(str(graph.pid(n)) for n in graph.processes.procs))
    {ending}
"""


@pytest.mark.parametrize(
    "ending, status",
    [("assert False, 'a failing test'", 1), ("raise KeyboardInterrupt", 2)],
    ids=["failed_assertion", "keyboard_interrupt"],
)
def test_every_process_is_stopped_when_a_test_fails(ros_env, tmp_path, ending, status):
    """A test that started two nodes (and the driver's lifecycle manager) ends with a
    failing assertion or Ctrl-C (pytest's exit status 1 or 2): no process of it is left."""
    pids = tmp_path / "pids.txt"
    test_file = tmp_path / "test_inner.py"
    test_file.write_text(INNER.format(pids=str(pids), ending=ending), encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test_file)],
        cwd=tmp_path,
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=600,  # hang guard
    )
    assert out.returncode == status, out.stdout + out.stderr
    started = [int(p) for p in pids.read_text().split()]
    assert len(started) == 3
    assert wait_until(lambda: not any(_alive(p) for p in started), 30.0), started


def _alive(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_importing_the_plugin_imports_neither_ros_nor_numpy():
    code = (
        "import sys, piezo_openloop.testing, piezo_openloop.testing.plugin; "
        "print(sorted(m for m in ('rclpy', 'numpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "[]", out.stderr
