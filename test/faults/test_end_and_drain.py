"""Issue 25 items 1-2, issue 26 items 1 and 4: the generator starts only once the whole
graph is up; a stop (a signal to every node at once, as ``ros2 launch`` sends on Ctrl-C)
drains every sample in flight into the bag; a realtime run that falls behind stops with
one line naming the slowest node, and the driver ends in its safe state by design."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path

import pytest
from fault_procs import (
    NODE,
    assert_every_published_sample_recorded,
    pids_with,
    published_before_stop,
    start_cli,
)
from rosbags.rosbag2 import Reader

from piezo_openloop.graph.procs import wait_until

pytestmark = pytest.mark.ros

N_NODES = 7


def driver_events(bag: Path) -> list[str]:
    with Reader(bag) as reader:
        return [
            json.loads(raw[8 : 7 + int.from_bytes(raw[4:8], "little")].decode())["event"]
            for conn, _, raw in reader.messages()
            if conn.topic == "/piezo/driver_event"
        ]


def assert_ended_by_design(events: list[str]) -> None:
    """The driver's events of a `run` stopped early: activated by `run`'s lifecycle
    manager, the end of the run by design (no watchdog trip), and then, if the driver
    was still up when the manager was stopped, its deactivate and shutdown
    (docs/interfaces.md "Actuator driver: lifecycle")."""
    assert events[:2] == ["activate", "end_of_run"], events
    assert events[2:] in ([], ["deactivate"], ["deactivate", "shutdown"]), events


def start_run(tmp_path: Path, env: dict[str, str], *sets: str) -> tuple[subprocess.Popen, Path]:
    """``run`` of a long realtime scenario at 1 kHz, once the generator publishes."""
    bag = tmp_path / "bag"
    args = ["run", "--bag", str(bag), "--pacing", "realtime"]
    args += ["--set", "reference_generator:scenario.duration_s=300"]
    for item in sets:
        args += ["--set", item]
    proc = start_cli(args, env, tmp_path / "cli.log")
    log = tmp_path / "bag_logs" / "reference_generator.log"
    started = wait_until(
        lambda: (log.is_file() and "publishing from" in log.read_text()) or proc.poll() is not None,
        180,
    )
    assert started and proc.poll() is None, (tmp_path / "cli.log").read_text()
    return proc, bag


def node_pid(marker: str, name: str) -> int:
    for pid in pids_with(marker):
        if f" {name} " in Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode():
            return pid
    raise AssertionError(f"no process of {name}")


def test_sigint_to_every_node_at_once_records_every_sample_in_flight(tmp_path, ros_env):
    proc, bag = start_run(tmp_path, ros_env)
    marker = str(tmp_path / "bag_logs")
    wait_until(lambda: False, 1.0)  # let some samples through
    pids = pids_with(marker)
    assert len(pids) == N_NODES
    for pid in pids:  # as launch does on Ctrl-C: every node at once
        os.killpg(pid, signal.SIGINT)
    try:
        proc.wait(timeout=180)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    log = (tmp_path / "bag_logs" / "reference_generator.log").read_text()
    assert "stopped before the end" in log
    assert_every_published_sample_recorded(bag, published_before_stop(log))
    assert_ended_by_design(driver_events(bag))
    assert (
        "safe state reached: end of run"
        in (tmp_path / "bag_logs" / "actuator_driver.log").read_text()
    )


def test_a_run_that_falls_behind_stops_naming_the_slowest_node(tmp_path, ros_env):
    # the watchdog out of the way: the stalled stage must be found by the lag bound; at
    # 100 Hz the rest of the chain keeps up on a loaded machine
    proc, bag = start_run(
        tmp_path,
        ros_env,
        "*:sample_rate_hz=100",
        "reference_generator:max_lag_s=5.0",
        "actuator_driver:watchdog_timeout_s=600.0",
    )
    marker = str(tmp_path / "bag_logs")
    log_path = tmp_path / "bag_logs" / "reference_generator.log"
    stalled = node_pid(marker, "hysteresis_inverse")
    wait_until(lambda: False, 2.0)  # past the start, where a loaded machine lags too
    os.kill(stalled, signal.SIGSTOP)  # a starved stage: it takes nothing while stopped
    try:
        assert wait_until(lambda: "stopping the run" in log_path.read_text(), 120)
    finally:
        os.kill(stalled, signal.SIGCONT)
    status = proc.wait(timeout=180)
    log = log_path.read_text()
    line = next(ln for ln in log.splitlines() if "stopping the run" in ln)
    assert "behind real time (max_lag_s 5 s" in line
    assert "slowest node: hysteresis_inverse" in line
    assert status == 2  # run: the generator's status 1 is a failed run
    assert "reference_generator exited with status 1" in (tmp_path / "cli.log").read_text()
    assert_every_published_sample_recorded(bag, published_before_stop(line))
    assert_ended_by_design(driver_events(bag))


def test_the_generator_waits_for_every_node_of_the_graph(piezo_graph):
    """The plant starts last, long after the rest: nothing goes out before it is up,
    and then the whole run is recorded (issue 25: voltage_command 348, displacement 0).
    The graph less the plant, then the plant: the piezo_graph fixture (its teardown
    stops every node also when an assertion here fails)."""
    overrides = {"reference_generator": {"pacing": "realtime", "scenario": {"duration_s": 0.3}}}
    graph = piezo_graph.start("default", None, overrides, without=["plant_simulator"])
    assert wait_until(lambda: "scenario:" in graph.log("reference_generator"), 120)
    wait_until(lambda: False, 3.0)  # the rest of the graph has time to match
    assert "publishing from" not in graph.log("reference_generator")
    graph.start_node("plant_simulator")
    graph.wait()  # GraphError unless the generator finished with 0
    assert graph.result.statuses["reference_generator"] == 0
    assert_every_published_sample_recorded(graph.bag, 300)


def test_without_its_graph_the_generator_names_what_is_missing(ros_env):
    out = subprocess.run(
        [*NODE, "reference_generator", "--ros-args", "-p", "start_timeout_s:=1.0"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=300,  # hang guard
    )
    assert out.returncode == 1, out.stderr
    line = next(ln for ln in out.stderr.splitlines() if "not started" in ln)
    assert "open_loop graph is incomplete" in line
    for name in ("input_shaper", "plant_simulator", "recorder"):
        assert f"node /piezo/{name} is not up" in line
    assert "/piezo/reference has 0 of 1 subscriber(s) matched" in line
