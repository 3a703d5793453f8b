"""Bytes serialised by rclpy decode identically with rosbags (the recorder's raw path).

Serialisation only: no node, no DDS participant.
"""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import numpy as np
import pytest

serialization = pytest.importorskip("rclpy.serialization")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")

from piezo_openloop.io import BagRecorder, load_run  # noqa: E402
from piezo_openloop.io.cdr import deserialize_cdr, joint_state_cdr  # noqa: E402

STAMP_NS = 1_700_000_000_123_456_789


def rclpy_joint_state(names, position=(), effort=(), stamp_ns=STAMP_NS):
    msg = sensor_msgs.JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = "base"
    msg.name = list(names)
    msg.position = list(position)
    msg.effort = list(effort)
    return msg


@pytest.mark.parametrize(
    ("names", "position", "effort"),
    [(["x"], [1.5e-6], []), (["left", "right"], [], [12.5, -3.0]), (["a", "b"], [1, 2], [3, 4])],
)
def test_rclpy_bytes_decode_identically_with_rosbags(names, position, effort):
    raw = serialization.serialize_message(rclpy_joint_state(names, position, effort))
    msg = deserialize_cdr(raw, "sensor_msgs/msg/JointState")
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == STAMP_NS
    assert msg.header.frame_id == "base"
    assert list(msg.name) == names
    assert msg.position.tolist() == list(map(float, position))
    assert msg.effort.tolist() == list(map(float, effort))
    assert msg.velocity.size == 0
    # and rclpy reads what rosbags writes
    ours = joint_state_cdr(STAMP_NS, names, position, (), effort, frame_id="base")
    back = serialization.deserialize_message(ours, sensor_msgs.JointState)
    assert list(back.name) == names and list(back.effort) == list(map(float, effort))


def test_rclpy_bytes_through_recorder_to_run(tmp_path):
    k = np.arange(20)
    stamps = STAMP_NS + k * 1_000_000
    with BagRecorder(tmp_path / "bag") as rec:
        for s, v in zip(stamps.tolist(), (k * 1e-7).tolist(), strict=True):
            disp = serialization.serialize_message(rclpy_joint_state(["x"], [v], stamp_ns=s))
            volt = serialization.serialize_message(rclpy_joint_state(["x"], [], [v * 1e7], s))
            rec.write_raw("/piezo/displacement", disp, s)
            rec.write_raw("/piezo/drive_voltage", volt, s)
    run = load_run(tmp_path / "bag")
    assert run.t0_ns == STAMP_NS and run.channel == "x"
    assert np.array_equal(run.displacement, k * 1e-7)
    assert np.array_equal(run.drive_voltage, k * 1e-7 * 1e7)
    assert np.array_equal(run.stamp_ns, stamps)
