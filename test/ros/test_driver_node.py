"""The actuator_driver node as a separate process over real DDS: whatever arrives on
voltage_command (NaN, inf, bursts, then silence), drive_voltage stays within the
hardware limits and the slew rate, and the watchdog ramps to the safe voltage.  A bad
parameter value is refused at start-up with a message naming it."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import time

import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp

pytestmark = pytest.mark.ros

V_MAX, SLEW, FS = 60.0, 2000.0, 500.0  # V, V/s, Hz: 4 V per sample


def node_cmd(*params: str) -> list[str]:
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", "actuator_driver", "--ros-args"]
    cmd += ["-p", "samples_per_message:=1"]  # this test speaks JointState per sample
    cmd += ["-p", "upstream_node:=/test/test_probe"]  # the probe feeds voltage_command
    for p in params:
        cmd += ["-p", p]
    return cmd


def test_bad_limit_is_refused_naming_the_parameter(ros_env):
    out = subprocess.run(
        node_cmd("limits.v_max:=5000.0"),
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "limits.v_max" in out.stderr and "Traceback" not in out.stderr


def test_garbage_in_safe_drive_out_then_watchdog(ros_env, probe_node, tmp_path):
    from sensor_msgs.msg import JointState

    proc = start_process(
        node_cmd(
            f"limits.v_max:={V_MAX}",
            f"limits.slew_rate_v_per_s:={SLEW}",
            f"sample_rate_hz:={FS}",
            "watchdog_timeout_s:=0.3",
            "soft_start_s:=0.0",  # the commands start away from rest: slew limit only
        ),
        ros_env,
        tmp_path / "driver.log",
    )
    received: list[tuple[int, float]] = []

    def on_drive(msg: JointState) -> None:
        received.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.effort[0]))

    pub = probe_node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)
    sub = probe_node.create_subscription(JointState, "/piezo/drive_voltage", on_drive, SAMPLE_QOS)
    try:
        import rclpy

        executor = rclpy.executors.SingleThreadedExecutor(context=probe_node.context)
        executor.add_node(probe_node)
        assert wait_until(lambda: pub.get_subscription_count() > 0, 120.0), "driver not matched"
        assert wait_until(lambda: sub.get_publisher_count() > 0, 120.0)
        commands = [10.0, 50.0, math.nan, 1e30, -1e30, math.inf, 30.0, -math.inf, 1e300, 59.0]
        commands += [120.0] * 20
        msg = JointState()
        msg.name = ["tip"]
        period = round(1e9 / FS)
        for k, v in enumerate(commands):
            set_stamp(msg.header.stamp, 10**9 + k * period)
            msg.effort = [v]
            pub.publish(msg)
        deadline = time.monotonic() + 120.0  # hang guard only
        # the commands, then silence: the watchdog ramps 60 V down at 4 V per sample
        while time.monotonic() < deadline and not (
            len(received) > len(commands) and received[-1][1] == 0.0
        ):
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(probe_node)
    finally:
        probe_node.destroy_publisher(pub)
        probe_node.destroy_subscription(sub)
        stop_process(proc)
    log = (tmp_path / "driver.log").read_text()
    assert len(received) > len(commands), log
    values = [v for _, v in received]
    assert all(0.0 <= v <= V_MAX for v in values)
    steps = [abs(b - a) for a, b in zip([0.0, *values], values, strict=False)]
    assert max(steps) <= SLEW / FS + 1e-9
    assert values[len(commands) - 1] == V_MAX  # held at the limit before the silence
    assert values[-1] == 0.0, "the watchdog did not reach the safe voltage"
    stamps = [s for s, _ in received]
    assert all(b - a == period for a, b in itertools.pairwise(stamps))


def _answer(executor, call, attempts: int = 8, wait_s: float = 15.0):
    """The result of a service ``call()``, asked again when no answer comes: a request
    sent before the reply path has matched is lost (a DDS discovery race, worse under
    load), and the parameter services are idempotent.  Hang guard: attempts * wait_s."""
    for _ in range(attempts):
        future = call()
        executor.spin_until_future_complete(future, timeout_sec=wait_s)
        if future.done():
            return future.result()
    raise AssertionError(f"no answer from the parameter service in {attempts} requests")


def test_hardware_limits_are_read_only_at_run_time(ros_env, probe_node, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    proc = start_process(node_cmd(f"limits.v_max:={V_MAX}"), ros_env, tmp_path / "driver.log")
    executor = SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    client = AsyncParameterClient(probe_node, "/piezo/actuator_driver")
    try:
        assert wait_until(lambda: client.services_are_ready(), 120.0), (
            tmp_path / "driver.log"
        ).read_text()
        result = _answer(
            executor, lambda: client.set_parameters([Parameter("limits.v_max", value=500.0)])
        )
        result = result.results[0]
        assert not result.successful
        assert result.reason == "parameter 'limits.v_max' is fixed for the run"
        values = _answer(executor, lambda: client.get_parameters(["limits.v_max"])).values
        assert values[0].double_value == V_MAX
        # what `ros2 param describe` shows: nothing of the run can change while it runs
        names = ["limits.v_max", "watchdog_timeout_s", "sample_rate_hz", "channels"]
        descriptors = _answer(executor, lambda: client.describe_parameters(names)).descriptors
        assert [d.name for d in descriptors] == names
        assert all(d.read_only for d in descriptors)
        result = _answer(
            executor, lambda: client.set_parameters([Parameter("watchdog_timeout_s", value=0.0)])
        ).results[0]
        assert not result.successful
        assert result.reason == "parameter 'watchdog_timeout_s' is fixed for the run"
    finally:
        executor.remove_node(probe_node)
        stop_process(proc)


def test_recorder_finalizes_its_bag_on_sigterm(ros_env, tmp_path):
    import os
    import signal

    from rosbags.rosbag2 import Reader

    bag = tmp_path / "bag"
    cmd = [
        sys.executable,
        "-m",
        "piezo_openloop.nodes",
        "recorder",
        "--ros-args",
        "-p",
        f"bag_path:={bag}",
        "-p",
        "storage:=sqlite3",
        "-p",
        "samples_per_message:=1",
    ]
    proc = start_process(cmd, ros_env, tmp_path / "recorder.log")
    assert wait_until(lambda: (bag / "metadata.yaml").exists() or bag.exists(), 20.0)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=20) == 0, (tmp_path / "recorder.log").read_text()
    with Reader(bag) as reader:  # sqlite3 commits only on close: a finalized bag
        assert "/piezo/displacement" in reader.topics
