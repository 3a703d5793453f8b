"""The pi_controller node over real DDS, in this process: a reference publisher and a
plant node close the loop through it, in lockstep pairing, and its voltage_command
equals the offline sampled loop sample for sample (same thesis PHS plant and seed).

The lead's launcher only knows the open-loop node set, so the graph here is built by
hand: reference publisher -> pi_controller -> plant (voltage_command -> displacement)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from piezo_openloop import registry
from piezo_openloop.core.feedback import simulate_closed_loop
from piezo_openloop.core.pi_design import THESIS_DESIGN1_GAINS
from piezo_openloop.graph.closed_loop import build_pi_controller, pi_params

pytestmark = pytest.mark.ros

FS = 10000.0
N = 300


def _plant():
    from piezo_openloop.graph.chain import build_plant

    return build_plant(
        registry.validate(
            "plant_simulator", {"preset": "thesis_phs", "sample_rate_hz": FS, "seed": 3}
        )
    )


def test_node_closes_the_loop_like_the_offline_loop(ros_env):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp, stamp_ns
    from piezo_openloop.nodes.pi_controller import PiControllerNode

    kp, ki = THESIS_DESIGN1_GAINS
    args = ["--ros-args", "-p", f"sample_rate_hz:={FS}", "-p", f"kp:={kp}", "-p", f"ki:={ki}"]
    args += ["-p", "u_min:=-150.0", "-p", "samples_per_message:=1"]  # JointState per sample
    reference = np.where(np.arange(N) >= 20, 50e-6, 0.0)
    commands: dict[int, float] = {}
    rclpy.init(args=args)  # PiezoNode uses the default context; -p applies to it
    try:
        node = PiControllerNode()
        helper = rclpy.create_node("loop_helper", namespace="/piezo")
        plant = _plant()
        ref_pub = helper.create_publisher(JointState, "reference", SAMPLE_QOS)
        disp_pub = helper.create_publisher(JointState, "displacement", SAMPLE_QOS)
        out = JointState()

        def on_command(msg: JointState) -> None:
            commands[stamp_ns(msg.header.stamp)] = msg.effort[0]
            out.header = msg.header
            out.name = msg.name
            out.position = [plant.step(msg.effort[0])]
            disp_pub.publish(out)

        helper.create_subscription(JointState, "voltage_command", on_command, SAMPLE_QOS)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(helper)
        period = round(1e9 / FS)
        msg = JointState()
        msg.name = ["tip"]
        for k, r in enumerate(reference):  # all at once: lockstep pairing queues them
            set_stamp(msg.header.stamp, 10**9 + k * period)
            msg.position = [float(r)]
            ref_pub.publish(msg)
        deadline = time.monotonic() + 30.0
        while len(commands) < N and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        node.destroy_node()
        helper.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert len(commands) == N
    got = np.array([commands[10**9 + k * period] for k in range(N)])
    p = pi_params({"sample_rate_hz": FS, "kp": kp, "ki": ki, "u_min": -150.0})
    u, _ = simulate_closed_loop(build_pi_controller(p), _plant().step, reference)
    np.testing.assert_allclose(got, u, rtol=0.0, atol=1e-12)
    assert np.ptp(got) > 10.0  # the loop did act
