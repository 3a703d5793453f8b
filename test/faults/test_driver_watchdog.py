"""Issue 15 item 3: the actuator_driver node's watchdog runs on the steady clock, so a
ROS clock that never moves without /clock could not keep 80 V on the actuator; and
(issue 25) ``use_sim_time`` is fixed for the run: ``ros2 param set`` is refused."""

from __future__ import annotations

import time

import pytest
from fault_procs import NODE

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp

pytestmark = pytest.mark.ros

FS = 200.0  # Hz
SLEW = 4000.0  # V/s: 20 V per sample


def test_use_sim_time_is_refused_at_run_time_and_the_watchdog_fires(probe, tmp_path):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState

    node, executor = probe
    cmd = [*NODE, "actuator_driver", "--ros-args", "-p", f"sample_rate_hz:={FS}"]
    cmd += ["-p", "samples_per_message:=1"]  # JointState per sample
    cmd += ["-p", "upstream_node:=/test/fault_probe"]  # the probe feeds voltage_command
    cmd += ["-p", "watchdog_timeout_s:=0.3", "-p", f"limits.slew_rate_v_per_s:={SLEW}"]
    cmd += ["-p", "soft_start_s:=0.0"]  # 80 V from the first command, at the slew limit
    log = tmp_path / "driver.log"
    proc = start_process(cmd, dict(__import__("os").environ), log)
    received: list[float] = []
    pub = node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)
    sub = node.create_subscription(
        JointState, "/piezo/drive_voltage", lambda m: received.append(m.effort[0]), SAMPLE_QOS
    )
    client = AsyncParameterClient(node, "/piezo/actuator_driver")
    try:
        assert wait_until(client.services_are_ready, 120.0), log.read_text()
        future = client.set_parameters([Parameter("use_sim_time", value=True)])
        executor.spin_until_future_complete(future, timeout_sec=120.0)
        result = future.result().results[0]
        assert not result.successful
        assert result.reason == "parameter 'use_sim_time' is fixed for the run"
        assert wait_until(lambda: pub.get_subscription_count() > 0, 120.0)
        assert wait_until(lambda: sub.get_publisher_count() > 0, 120.0)
        msg = JointState()
        msg.name = ["tip"]
        for k in range(10):  # 80 V, then silence
            set_stamp(msg.header.stamp, 10**9 + k * round(1e9 / FS))
            msg.effort = [80.0]
            pub.publish(msg)
        deadline = time.monotonic() + 120.0  # hang guard only
        while time.monotonic() < deadline and not (len(received) > 10 and received[-1] == 0.0):
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_publisher(pub)
        node.destroy_subscription(sub)
        stop_process(proc)
    assert 80.0 in received, log.read_text()
    assert received[-1] == 0.0, f"watchdog did not ramp to 0 V: {received[-5:]}"
    assert "watchdog" in log.read_text()


def test_a_mid_run_trip_is_an_event_and_fails_the_node(probe, tmp_path):
    """Issue 15 item 8: a watchdog trip with commands after it (a stall in the middle
    of a run) is published as an event and ends the driver with status 4, never mixed
    silently into the samples."""
    import json
    import os
    import signal

    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from piezo_openloop.nodes.common import EVENT_QOS

    node, executor = probe
    cmd = [*NODE, "actuator_driver", "--ros-args", "-p", f"sample_rate_hz:={FS}"]
    cmd += ["-p", "samples_per_message:=1"]  # JointState per sample
    cmd += ["-p", "upstream_node:=/test/fault_probe"]  # the probe feeds voltage_command
    cmd += ["-p", "watchdog_timeout_s:=0.2"]
    log = tmp_path / "driver.log"
    proc = start_process(cmd, dict(os.environ), log)
    events: list[dict] = []
    pub = node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)
    sub = node.create_subscription(
        String, "/piezo/driver_event", lambda m: events.append(json.loads(m.data)), EVENT_QOS
    )
    msg = JointState()
    msg.name = ["tip"]

    def publish(ks):
        for k in ks:
            set_stamp(msg.header.stamp, 10**9 + k * round(1e9 / FS))
            msg.effort = [30.0]
            pub.publish(msg)

    def spin_until(predicate):
        deadline = time.monotonic() + 120.0  # hang guard only
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.05)
        return predicate()

    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 120.0), log.read_text()
        assert wait_until(lambda: sub.get_publisher_count() > 0, 120.0)
        publish(range(10))
        assert spin_until(lambda: any(e["event"] == "watchdog" for e in events))
        publish(range(10, 20))  # the stalled source comes back
        assert spin_until(lambda: any(e["event"] == "watchdog_mid_run" for e in events))
        os.killpg(proc.pid, signal.SIGINT)
        status = proc.wait(timeout=120)
    finally:
        node.destroy_publisher(pub)
        node.destroy_subscription(sub)
        stop_process(proc)
    assert status == 4, log.read_text()
    assert "the watchdog tripped during the run" in log.read_text()
    trip = next(e for e in events if e["event"] == "watchdog")
    assert trip["stamp_ns"] == 10**9 + 9 * round(1e9 / FS)  # after the 10th command


def test_only_lockstep_runs_on_the_simulated_plant_wait_longer_before_the_ramp():
    """`run` raises the driver's watchdog to the generator's completion_timeout_s only in
    lockstep pacing with the simulated plant (the graph sets the pace there); realtime
    pacing, a run without the simulator (a lab's plant), a watchdog already longer, and a
    watchdog switched off (0, warned about) keep the configured value."""
    from piezo_openloop.graph.launcher import relax_lockstep_watchdog
    from piezo_openloop.graph.runconfig import resolve_run

    def watchdog(pacing, drop_plant=False, **driver):
        over = {"reference_generator": {"pacing": pacing}, "actuator_driver": driver}
        run = resolve_run("default", "default", over)
        if drop_plant:
            del run["plant_simulator"]
        relax_lockstep_watchdog(run)
        return run["actuator_driver"]["watchdog_timeout_s"]

    configured = resolve_run()["actuator_driver"]["watchdog_timeout_s"]
    completion = resolve_run()["reference_generator"]["completion_timeout_s"]
    assert 0 < configured < completion
    assert watchdog("lockstep") == completion
    assert watchdog("realtime") == configured
    assert watchdog("lockstep", drop_plant=True) == configured
    assert watchdog("lockstep", watchdog_timeout_s=60.0) == 60.0
    assert watchdog("lockstep", watchdog_timeout_s=0.0) == 0.0
