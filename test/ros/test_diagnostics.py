"""Issue 25 items 7 and 9, over real DDS: every node of a graph run publishes its status on
/diagnostics (a plain rclpy subscriber reads them), a watchdog trip turns the driver's
status to WARN (and a mid-run trip to ERROR), and a foreign publisher on the driver's
input beside a running graph makes the driver refuse it, ramp to its safe state and say
so on /rosout, /diagnostics and ``driver_event``."""

from __future__ import annotations

import importlib
import json
import os
import sys
import time
from pathlib import Path

import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.nodes.common import EVENT_QOS, SAMPLE_QOS, set_stamp
from piezo_openloop.registry import NODES, graph_nodes

pytestmark = pytest.mark.ros

CLI = [sys.executable, "-m", "piezo_openloop.cli.main"]
NODE = [sys.executable, "-m", "piezo_openloop.nodes"]
HANG_GUARD_S = 600.0  # only against a hang; no assertion depends on timing
SLOW_RUN = ["--pacing", "realtime", "--set", "*:sample_rate_hz=100"]  # B = 1 at 100 Hz
SLOW_RUN += ["--set", "*:samples_per_message=1"]  # JointState per sample, as the probe reads


def role_of(name: str) -> str:
    """The role in a node's status name, from the node class the registry names."""
    module, cls = NODES[name].node_class.split(":")
    return getattr(importlib.import_module(module), cls).diagnostic_role


class Listener:
    """The probe's subscriptions: /diagnostics, /rosout, driver_event and drive_voltage,
    spun by :meth:`spin_until` (always removed by :meth:`close`)."""

    def __init__(self, node) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.msg import Log
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        self.node = node
        self.statuses: dict[str, list] = {}
        self.events: list[dict] = []
        self.logs: list = []
        self.drive: list[tuple[int, float]] = []
        self.subs = [
            node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100),
            node.create_subscription(Log, "/rosout", self.logs.append, 1000),
            node.create_subscription(
                String,
                "/piezo/driver_event",
                lambda m: self.events.append(json.loads(m.data)),
                EVENT_QOS,
            ),
            node.create_subscription(
                JointState, "/piezo/drive_voltage", self._on_drive, SAMPLE_QOS
            ),
        ]
        self.executor = rclpy.executors.SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            self.statuses.setdefault(status.name, []).append(status)

    def _on_drive(self, msg) -> None:
        if len(msg.effort):  # the end-of-stream holds no sample
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            self.drive.append((stamp, msg.effort[0]))

    def spin_until(self, predicate, timeout: float = HANG_GUARD_S) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def driver(self) -> list:
        return self.statuses.get(f"actuator_driver: {role_of('actuator_driver')}", [])

    def close(self) -> None:
        self.executor.remove_node(self.node)
        for sub in self.subs:
            self.node.destroy_subscription(sub)


def values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def level(status) -> int:
    from piezo_openloop.nodes.diagnostics import level_of

    return level_of(status)


def test_a_graph_run_publishes_every_nodes_status(probe_node, ros_env, tmp_path):
    from rosbags.rosbag2 import Reader

    from piezo_openloop.nodes.diagnostics import ERROR, OK

    bag = tmp_path / "bag"
    cmd = [*CLI, "run", "--bag", str(bag)]  # the defaults: no sample at the driver's limits
    # 6 s, not the default 2 s: with a fast start-up the generator published its two
    # statuses of a 2 s run before this listener had matched its /diagnostics publisher
    # (VOLATILE), 1 run in 6 here at low load
    cmd += ["--set", "reference_generator:scenario.duration_s=6"]
    log = tmp_path / "run.log"
    listen = Listener(probe_node)
    proc = start_process(cmd, ros_env, log)
    try:
        listen.spin_until(lambda: proc.poll() is not None)
    finally:
        listen.close()
        stop_process(proc)
    assert proc.returncode == 0, log.read_text()[-3000:]
    members = graph_nodes("open_loop")
    for name in members:
        statuses = listen.statuses.get(f"{name}: {role_of(name)}")
        assert statuses, (name, sorted(listen.statuses))
        assert {s.hardware_id for s in statuses} == {"/piezo"}
        # a clean run: nothing refused, nothing dropped, no trip (the generator may WARN
        # about the lag on a loaded machine, never ERROR)
        worst = max(level(s) for s in statuses)
        assert worst < ERROR if name == "reference_generator" else worst == OK, (
            name,
            [s.message for s in statuses],
        )
        assert values(statuses[-1])["foreign_publishers"] == "none"
    driver = values(listen.driver()[-1])
    assert int(driver["samples"]) > 0 and driver["watchdog_trips"] == "0", driver
    with Reader(bag) as reader:  # the recorder does not record /diagnostics
        assert "/piezo/drive_voltage" in reader.topics
        assert not [t for t in reader.topics if t.endswith("diagnostics")]


def test_a_watchdog_trip_turns_the_driver_status_to_warn_then_error(probe_node, ros_env, tmp_path):
    from sensor_msgs.msg import JointState

    from piezo_openloop.nodes.diagnostics import ERROR, WARN

    fs = 200.0
    cmd = [*NODE, "actuator_driver", "--ros-args", "-p", f"sample_rate_hz:={fs}"]
    cmd += ["-p", "samples_per_message:=1", "-p", "watchdog_timeout_s:=0.3"]
    cmd += ["-p", "upstream_node:=/test/test_probe"]  # the probe feeds voltage_command
    log = tmp_path / "driver.log"
    proc = start_process(cmd, dict(os.environ), log)
    listen = Listener(probe_node)
    pub = probe_node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)
    msg = JointState()
    msg.name = ["tip"]

    def publish(ks) -> None:
        for k in ks:
            set_stamp(msg.header.stamp, 10**9 + k * round(1e9 / fs))
            msg.effort = [30.0]
            pub.publish(msg)

    def driver_level_at_least(lvl: int) -> bool:
        return any(level(s) >= lvl for s in listen.driver())

    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 120.0), log.read_text()
        assert listen.spin_until(lambda: bool(listen.driver())), log.read_text()
        assert max(level(s) for s in listen.driver()) < WARN  # up, nothing happened yet
        publish(range(10))  # then silence: the watchdog trips
        assert listen.spin_until(lambda: driver_level_at_least(WARN)), log.read_text()
        tripped = next(s for s in listen.driver() if level(s) >= WARN)
        assert level(tripped) == WARN and values(tripped)["watchdog_trips"] == "1"
        assert "watchdog" in tripped.message
        publish(range(10, 20))  # the stalled source comes back: a trip mid-run
        assert listen.spin_until(lambda: driver_level_at_least(ERROR)), log.read_text()
        mid = next(s for s in listen.driver() if level(s) >= ERROR)
        assert values(mid)["mid_run_watchdog_trips"] == "1", values(mid)
    finally:
        probe_node.destroy_publisher(pub)
        listen.close()
        stop_process(proc)


def test_a_foreign_publisher_beside_a_running_graph_is_refused(probe_node, ros_env, tmp_path):
    from sensor_msgs.msg import JointState

    from piezo_openloop.nodes.diagnostics import ERROR

    bag = tmp_path / "bag"
    cmd = [*CLI, "run", "--bag", str(bag), *SLOW_RUN]
    cmd += ["--set", "reference_generator:scenario.duration_s=120"]  # outlasts discovery
    log = tmp_path / "run.log"
    listen = Listener(probe_node)
    proc = start_process(cmd, ros_env, log)
    stray = None
    try:
        # the chain drives the actuator: 50 drive samples (0.5 s of the run) have come
        assert listen.spin_until(lambda: len(listen.drive) >= 50 or proc.poll() is not None)
        assert proc.poll() is None, log.read_text()[-3000:]
        stray = probe_node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)

        def refused() -> bool:
            return any(e["event"] == "foreign_publisher" for e in listen.events)

        assert listen.spin_until(lambda: refused() or proc.poll() is not None)
        assert refused(), log.read_text()[-3000:]
        msg = JointState()
        msg.name = ["tip"]
        msg.effort = [80.0]
        for k in range(20):  # refused: never on the drive
            set_stamp(msg.header.stamp, 10**9 * 10**9 + k)
            stray.publish(msg)
        listen.spin_until(lambda: proc.poll() is not None)
    finally:
        if stray is not None:
            probe_node.destroy_publisher(stray)
        listen.close()
        stop_process(proc)
    text = Path(log).read_text()
    assert proc.returncode != 0, text[-3000:]  # the run was stopped, its samples are mixed
    event = next(e for e in listen.events if e["event"] == "foreign_publisher")
    assert event["topic"] == "/piezo/voltage_command"
    assert event["publishers"] == ["/test/test_probe"]
    errors = [
        m.msg
        for m in listen.logs
        if m.name == "piezo.actuator_driver" and m.level == 40 and "refusing" in m.msg
    ]
    assert len(errors) == 1 and "/test/test_probe" in errors[0], errors  # once, naming it
    refusing = [s for s in listen.driver() if level(s) == ERROR]
    assert refusing and "/test/test_probe" in values(refusing[-1])["foreign_publishers"]
    # the safe state: from the refusal on the drive only ramps down to 0 V (safe_voltage)
    # (when the generator's own check stopped the run first, the end-of-run ramp had
    # already brought it there)
    at_refusal = next(v for stamp, v in listen.drive if stamp == event["stamp_ns"])
    after = [v for stamp, v in listen.drive if stamp > event["stamp_ns"]]
    assert listen.drive[-1][1] == 0.0, listen.drive[-5:]
    assert all(v <= at_refusal for v in after) and 80.0 not in after


def test_every_node_has_a_role_and_the_guard_reads_the_registry():
    from piezo_openloop.nodes.input_guard import parse_upstream, registry_publishers

    roles = {name: role_of(name) for name in NODES}
    assert "node" not in roles.values(), roles  # each class names its role
    assert roles["actuator_driver"] == "driver" and roles["input_shaper"] == "stage"
    assert registry_publishers("voltage_command") == ("hysteresis_inverse", "pi_controller")
    assert registry_publishers("displacement") == ("plant_simulator",)
    assert registry_publishers("driver_event") == ("actuator_driver",)
    assert parse_upstream("sensor, /lab/planner", "/piezo") == {"/piezo/sensor", "/lab/planner"}
    assert parse_upstream("", "/") == set()
    assert parse_upstream("*", "/piezo") is None
