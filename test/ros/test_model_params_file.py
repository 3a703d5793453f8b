"""A model YAML written by `identify` is usable directly as a node's --params-file."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from piezo_openloop.core.hysteresis import HysteresisCompensator, PrandtlIshlinskii
from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.identify import IdentifiedModel, write_model
from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp

pytestmark = pytest.mark.ros


def test_hysteresis_inverse_takes_the_model_file_as_params_file(ros_env, probe_node, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    pi = PrandtlIshlinskii([0.0, 20.0, 40.0], [1.0e-6, 0.3e-6, 0.1e-6])
    params = {"hysteresis": HysteresisCompensator(pi).to_params(), "static_gain_m_per_v": 1.2e-6}
    model = tmp_path / "model.yaml"
    write_model(IdentifiedModel(params=params), model)
    cmd = [
        sys.executable,
        "-m",
        "piezo_openloop.nodes",
        "hysteresis_inverse",
        "--ros-args",
        "--params-file",
        str(model),
        "-p",
        "samples_per_message:=1",
        "-p",
        "upstream_node:=/test/test_probe",  # the probe feeds creep_compensated_reference
    ]
    proc = start_process(cmd, ros_env, tmp_path / "node.log")
    received: dict[int, float] = {}

    def on_command(msg: JointState) -> None:
        received[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg.effort[0]

    pub = probe_node.create_publisher(JointState, "/piezo/creep_compensated_reference", SAMPLE_QOS)
    sub = probe_node.create_subscription(
        JointState, "/piezo/voltage_command", on_command, SAMPLE_QOS
    )
    executor = SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 20.0), (
            tmp_path / "node.log"
        ).read_text()
        reference = 60e-6 * np.abs(np.sin(np.linspace(0, 3 * np.pi, 200)))
        msg = JointState()
        msg.name = ["tip"]
        for k, r in enumerate(reference):
            set_stamp(msg.header.stamp, 10**9 + k * 10**6)
            msg.position = [float(r)]
            pub.publish(msg)
        deadline = time.monotonic() + 15.0
        while len(received) < reference.size and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(probe_node)
        probe_node.destroy_publisher(pub)
        probe_node.destroy_subscription(sub)
        stop_process(proc)
    expected = HysteresisCompensator(pi).process(reference)
    got = np.array([received[k] for k in sorted(received)])
    np.testing.assert_allclose(got, expected, rtol=1e-12)
