"""Other people's nodes: a lab's sensor driver publishing displacement and an assembly
planner streaming references, with the default QoS and with the sensor-data QoS, each a
plain rclpy publisher in the test process; the package's nodes are real processes."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.io import load_run
from piezo_openloop.nodes.common import set_stamp

pytestmark = pytest.mark.ros

T0 = 1_700_000_000_000_000_000
PERIOD_NS = 1_000_000


def node_cmd(name: str, ns: str, *params: str, files: tuple[Path, ...] = ()) -> list[str]:
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", name, "--ros-args", "-r", f"__ns:={ns}"]
    for f in files:
        cmd += ["--params-file", str(f)]
    cmd += ["-p", "samples_per_message:=1"]  # the lab's publishers here send JointState
    for p in params:
        cmd += ["-p", p]
    return cmd


def qos_profile(kind: str):
    """The publisher QoS of a lab's node: rclpy's sensor-data profile, or the default
    policies (reliable, volatile, keep last).  The default's history is deepened from 10
    to 1000 so that on a loaded machine a slow subscriber loses nothing to the history
    (depth does not enter QoS compatibility, which is what is tested here)."""
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    return qos_profile_sensor_data if kind == "sensor_data" else QoSProfile(depth=1000)


def publish_samples(node, pub, field: str, values, channel: str = "tip") -> None:
    """One JointState per sample, stamped T0 + k ms, at a modest pace; a reliable
    publisher then waits until every subscriber acknowledged them."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = [channel]
    for k, v in enumerate(values):
        set_stamp(msg.header.stamp, T0 + k * PERIOD_NS)
        setattr(msg, field, [float(v)])
        pub.publish(msg)
        time.sleep(0.002)
    if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
        pub.wait_for_all_acked(Duration(seconds=60.0))


@pytest.mark.parametrize(
    ("publisher_qos", "input_qos"), [("default", "reliable"), ("sensor_data", "sensor_data")]
)
def test_recorder_records_a_lab_sensor_driver(
    probe_node, ros_env, tmp_path, publisher_qos, input_qos
):
    from sensor_msgs.msg import JointState

    ns = f"/qos_{input_qos}"
    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    proc = start_process(
        node_cmd("recorder", ns, f"bag_path:={bag}", f"input_qos:={input_qos}"), ros_env, log
    )
    pub = probe_node.create_publisher(JointState, f"{ns}/displacement", qos_profile(publisher_qos))
    try:
        assert wait_until(lambda: pub.get_subscription_count() >= 1, 60.0), log.read_text()
        time.sleep(0.5)
        values = np.linspace(0.0, 3e-5, 200)
        publish_samples(probe_node, pub, "position", values)
        time.sleep(1.0)
    finally:
        status = stop_process(proc)
        probe_node.destroy_publisher(pub)
    assert status in (0, -2), log.read_text()
    run = load_run(bag)
    received = np.isfinite(run.displacement).sum()
    if input_qos == "reliable":
        assert received == 200
        assert np.array_equal(run.displacement, values)
    else:  # best effort on loopback at 500 samples/s: a loss is possible, not likely
        assert received >= 180


def test_mismatched_qos_is_an_error_naming_the_fix(probe_node, ros_env, tmp_path):
    from sensor_msgs.msg import JointState

    ns = "/qos_mismatch"
    log = tmp_path / "recorder.log"
    proc = start_process(
        node_cmd("recorder", ns, f"bag_path:={tmp_path / 'bag'}"), ros_env, log
    )  # input_qos: lossless (default)
    pub = probe_node.create_publisher(JointState, f"{ns}/displacement", qos_profile("sensor_data"))
    try:
        seen = wait_until(lambda: "incompatible QoS" in log.read_text(errors="replace"), 60.0)
    finally:
        stop_process(proc)
        probe_node.destroy_publisher(pub)
    text = log.read_text(errors="replace")
    assert seen, text
    assert f"{ns}/displacement" in text and "input_qos" in text and "sensor_data" in text


def test_chain_follows_an_external_reference_stream(probe_node, ros_env, tmp_path):
    """No reference_generator: a planner streams references (default QoS); the chain
    compensates them and the recorder records the reference and the response."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from piezo_openloop.params.resources import config_dir
    from piezo_openloop.registry import OPEN_LOOP, start_order, stop_order

    ns = "/planner"
    bag = tmp_path / "bag"
    config = config_dir() / "default.yaml"
    names = [n for n in start_order(OPEN_LOOP) if n != "reference_generator"]
    procs = {}
    returned: set[int] = set()
    sub = probe_node.create_subscription(
        JointState,
        f"{ns}/displacement",
        lambda m: returned.add(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
        QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        ),
    )
    pub = probe_node.create_publisher(JointState, f"{ns}/reference", qos_profile("default"))
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    try:
        for name in names:
            params = {
                "recorder": [f"bag_path:={bag}", "input_qos:=reliable"],
                "input_shaper": ["input_qos:=reliable"],
                "actuator_driver": ["watchdog_timeout_s:=60.0"],
            }.get(name, [])
            procs[name] = start_process(
                node_cmd(name, ns, *params, files=(config,)), ros_env, tmp_path / f"{name}.log"
            )
        # the shaper and the recorder take the planner's stream
        assert wait_until(lambda: pub.get_subscription_count() >= 2, 90.0)
        assert wait_until(lambda: sub.get_publisher_count() >= 1, 90.0)
        time.sleep(1.0)
        n = 150
        values = np.concatenate([np.zeros(20), np.full(n - 20, 2e-5)])
        publish_samples(probe_node, pub, "position", values)
        stamps = {T0 + k * PERIOD_NS for k in range(n)}
        deadline = time.monotonic() + 90.0
        while not stamps <= returned and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert stamps <= returned, f"{len(stamps - returned)} samples never came back"
    finally:
        for name in stop_order(list(procs)):
            stop_process(procs[name])
        executor.remove_node(probe_node)
        probe_node.destroy_subscription(sub)
        probe_node.destroy_publisher(pub)
    run = load_run(bag)
    assert np.array_equal(run.reference[:n], values)
    assert np.isfinite(run.displacement[:n]).all()
    # compensated by the same blocks as the offline chain, sample for sample
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.graph.simulate import open_loop_chain

    offline = open_loop_chain(resolve_run(config, None), values)
    assert np.allclose(run.drive_voltage[:n], offline["drive_voltage"], rtol=0, atol=1e-12)
