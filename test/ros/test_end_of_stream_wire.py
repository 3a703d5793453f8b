"""The end-of-stream message (docs/interfaces.md "End of stream"): the signal's own type
with no sample and ``header.frame_id`` end_of_stream, told apart from samples by its
header alone, in both wire forms."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.io.blocks import encode_block
from piezo_openloop.signals import END_OF_STREAM

pytestmark = pytest.mark.ros


def test_the_end_is_told_from_samples_by_its_header():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from piezo_openloop.nodes.blocks import header_of, is_end_of_stream
    from piezo_openloop.nodes.common import set_stamp

    stamp = 1_798_000_000_123_456_789
    for cls in (JointState, JointTrajectory):
        msg = cls()
        set_stamp(msg.header.stamp, stamp)
        msg.header.frame_id = END_OF_STREAM
        raw = serialize_message(msg)
        assert is_end_of_stream(raw) and header_of(raw) == (stamp, END_OF_STREAM.encode())
        msg.header.frame_id = ""
        assert not is_end_of_stream(serialize_message(msg))
    block = encode_block(
        np.array([stamp, stamp + 1000], np.int64), ["tip"], {"position": np.zeros((2, 1))}
    )
    assert not is_end_of_stream(block) and header_of(block)[0] == stamp
    assert header_of(b"\x00\x01") == (-1, b"")
