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


@pytest.mark.parametrize("fields", [("position",), ("effort",), ("position", "velocity")])
@pytest.mark.parametrize("n_points", [1, 2, 3, 10, 101])
@pytest.mark.parametrize(("names", "frame_id"), [(("tip",), ""), (("a", "bc", "def"), "end")])
def test_the_nodes_layout_check_takes_every_template_and_refuses_a_wrong_one(
    fields, n_points, names, frame_id
):
    """The nodes check a new block layout with rclpy's deserialiser (nodes/blocks.py,
    not rosbags' type store: 0.4 s of CPU per node at start-up): it takes each template
    rosbags serialises byte for byte, and refuses one of another shape."""
    from piezo_openloop.io.blocks import rosbags_reference
    from piezo_openloop.nodes.blocks import rclpy_check

    template = rosbags_reference(names, fields, n_points, frame_id)
    rclpy_check(template, names, fields, n_points, frame_id)
    other = ("velocity",) if fields != ("velocity",) else ("position",)
    for wrong in (
        (template, names, other, n_points, frame_id),
        (template, names, fields, n_points + 1, frame_id),
        (template, (*names[::-1], "x"), fields, n_points, frame_id),
        (template[:-8], names, fields, n_points, frame_id),
    ):
        with pytest.raises(RuntimeError, match="block layout"):
            rclpy_check(*wrong)


def test_the_nodes_block_topics_load_no_rosbags():
    """A node with B > 1 (message_type) checks its layouts without rosbags."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from piezo_openloop.nodes.blocks import message_type\n"
        "from piezo_openloop.io.blocks import decode_block, encode_block\n"
        "message_type(10)\n"
        "raw = encode_block(np.arange(10) + 5, ['tip'], {'position': np.ones((10, 1))})\n"
        "assert decode_block(raw)[2]['position'].sum() == 10\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rosbags'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
