"""Sample topics in either form, for every node: B = ``samples_per_message``.

- B = 1: one ``sensor_msgs/JointState`` per sample, exactly as before (rclpy messages).
- B > 1: B consecutive samples per ``trajectory_msgs/JointTrajectory``, published and
  taken as serialised bytes (:mod:`piezo_openloop.io.blocks`; docs/interfaces.md
  "Sample messages").

Either way a node sees a :class:`SampleBlock` (stamps, channel names, values per
JointState field, one row per sample) and publishes one; the last block of a run may be
shorter than B.  :func:`check_channels` is the one test of a message's channels against
the node's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from piezo_openloop.io.blocks import decode_block, encode_block
from piezo_openloop.nodes.common import set_stamp, stamp_ns

_FIELDS = ("position", "velocity", "effort")


@dataclass
class SampleBlock:
    """B samples: ``stamps`` int64 ns (B,), ``names`` the channels, ``values`` JointState
    field -> (B, len(names)) float64 (only the fields the message filled)."""

    stamps: np.ndarray
    names: list[str]
    values: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.stamps.size)

    def tail(self, start: int) -> SampleBlock:
        """The samples from ``start`` on."""
        return SampleBlock(
            self.stamps[start:], self.names, {f: v[start:] for f, v in self.values.items()}
        )


def message_type(samples_per_message: int) -> type:
    """The ROS message class of a sample topic for B = ``samples_per_message``."""
    if samples_per_message == 1:
        return JointState
    from trajectory_msgs.msg import JointTrajectory

    from piezo_openloop.io.runinfo import typestore  # rosbags: only where B > 1

    # Load the rosbags type store now (each block layout is checked against it once),
    # not on the first message: that would hold up the first samples by a second.
    typestore()
    return JointTrajectory


def _from_joint_state(msg: JointState) -> SampleBlock:
    values = {}
    for f in _FIELDS:
        column = getattr(msg, f)
        if len(column):
            values[f] = np.asarray(column, dtype=float).reshape(1, -1)
    return SampleBlock(np.array([stamp_ns(msg.header.stamp)], np.int64), list(msg.name), values)


def _from_bytes(raw: bytes) -> SampleBlock:
    stamps, names, values = decode_block(raw)
    return SampleBlock(stamps, names, values)


def subscribe_samples(
    node: Node,
    topic: str,
    samples_per_message: int,
    callback: Callable[[SampleBlock], None],
    qos: QoSProfile,
):
    """Subscribe ``topic`` in the form of B; ``callback`` gets each message as a block."""
    if samples_per_message == 1:
        return _subscribe(
            node, JointState, topic, lambda msg: callback(_from_joint_state(msg)), qos, False
        )
    return _subscribe(
        node,
        message_type(samples_per_message),
        topic,
        lambda raw: callback(_from_bytes(raw)),
        qos,
        True,
    )


def _subscribe(node: Node, msg_type: type, topic: str, callback: Callable, qos, raw: bool):
    # A node with its own ``subscribe(msg_type, topic, callback, raw=)`` (the QoS chosen
    # per topic, e.g. for inputs other people's nodes publish) subscribes through it.
    subscribe = getattr(node, "subscribe", None)
    if subscribe is not None:
        return subscribe(msg_type, topic, callback, raw=raw)
    return node.create_subscription(msg_type, topic, callback, qos, raw=raw)


class SamplePublisher:
    """Publish blocks on ``topic`` in the form of B (a block longer than B is split)."""

    def __init__(self, node: Node, topic: str, samples_per_message: int, qos: QoSProfile):
        self.samples_per_message = int(samples_per_message)
        self.pub = node.create_publisher(message_type(samples_per_message), topic, qos)
        self._msg = JointState()

    def publish(
        self,
        stamps: Sequence[int] | np.ndarray,
        names: Sequence[str],
        values: Mapping[str, np.ndarray | Sequence[Sequence[float]]],
    ) -> None:
        """``values``: JointState field -> (len(stamps), len(names)) array-like."""
        b = self.samples_per_message
        if b == 1:
            msg, pub = self._msg, self.pub
            msg.name = list(names)
            rows = {f: np.asarray(v, dtype=float).tolist() for f, v in values.items()}
            for k, ns in enumerate(np.asarray(stamps).tolist()):
                set_stamp(msg.header.stamp, ns)
                for f, column in rows.items():
                    setattr(msg, f, column[k])
                pub.publish(msg)
            return
        stamps = np.asarray(stamps, dtype=np.int64)
        for start in range(0, stamps.size, b):
            stop = start + b
            part = {f: np.asarray(v, dtype=float)[start:stop] for f, v in values.items()}
            self.pub.publish(encode_block(stamps[start:stop], names, part))

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()


def check_channels(node: Node, block: SampleBlock, field: str, channels: Sequence[str]) -> bool:
    """True when the message has one ``field`` value per node channel and its channel
    names (when given) are the node's; otherwise log an error naming both, False."""
    values = block.values.get(field)
    width = 0 if values is None else values.shape[1]
    if width == len(channels) and (not block.names or list(block.names) == list(channels)):
        return True
    node.get_logger().error(
        f"message channels {list(block.names)} ({width} {field} values) differ from the "
        f"node's channels {list(channels)}: dropped",
        throttle_duration_sec=5.0,
    )
    return False


def newer_than(block: SampleBlock, last_stamp: int) -> int:
    """Index of the block's first sample stamped after ``last_stamp`` (len: none is)."""
    return int(np.searchsorted(block.stamps, last_stamp, side="right"))


__all__ = [
    "SampleBlock",
    "SamplePublisher",
    "check_channels",
    "message_type",
    "newer_than",
    "subscribe_samples",
]
