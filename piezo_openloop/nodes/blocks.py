"""Sample topics in either form, for every node: B = ``samples_per_message``.

- B = 1: one ``sensor_msgs/JointState`` per sample, exactly as before (rclpy messages).
- B > 1: B consecutive samples per ``trajectory_msgs/JointTrajectory``, published and
  taken as serialised bytes (:mod:`piezo_openloop.io.blocks`; docs/interfaces.md
  "Sample messages").

Either way a node sees a :class:`SampleBlock` (stamps, channel names, values per
JointState field, one row per sample) and publishes one; the last block of a run may be
shorter than B.  :func:`check_channels` is the one test of a message's channels against
the node's.  The end of a run is one end-of-stream message (no sample, ``header.frame_id``
:data:`~piezo_openloop.signals.END_OF_STREAM`; docs/interfaces.md "End of stream"):
:meth:`SamplePublisher.publish_end` sends it, :func:`subscribe_samples` hands it to its
``on_end`` callback (and to no sample callback).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from piezo_openloop.io.blocks import (
    POINT_FIELDS,
    decode_block,
    encode_block,
    use_layout_check,
)
from piezo_openloop.nodes.common import set_stamp, stamp_ns
from piezo_openloop.signals import END_OF_STREAM

_END_BYTES = END_OF_STREAM.encode()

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

    # each block layout is checked once with rclpy's deserialiser (loaded already), not
    # against rosbags: its type store cost every node ~0.4 s of CPU at start-up
    use_layout_check(rclpy_check)
    return JointTrajectory


def rclpy_check(
    template: bytes, names: tuple[str, ...], fields: tuple[str, ...], n_points: int, frame_id: str
) -> None:
    """The nodes' check of a new block layout (:func:`piezo_openloop.io.blocks.use_layout_check`):
    rclpy reads ``template`` as the zero JointTrajectory of the layout (rclpy's own
    serialisation is no byte-for-byte reference: it leaves alignment padding unset)."""
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    try:
        msg = deserialize_message(template, JointTrajectory)
    except Exception as exc:  # rclpy raises several types on malformed input
        raise RuntimeError(f"JointTrajectory block layout unreadable by rclpy ({exc})") from None
    n = len(names)
    want = {POINT_FIELDS[f]: n if f in fields else 0 for f in POINT_FIELDS}
    ok = (
        msg.header.frame_id == frame_id
        and list(msg.joint_names) == list(names)
        and len(msg.points) == n_points
        and all(
            all(len(getattr(p, attr)) == size for attr, size in want.items())
            and not any(v for attr in want for v in getattr(p, attr))
            and p.time_from_start.sec == 0
            and p.time_from_start.nanosec == 0
            for p in msg.points
        )
    )
    if not ok:
        raise RuntimeError("JointTrajectory block layout differs from what rclpy reads")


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


def header_of(raw: bytes | memoryview) -> tuple[int, bytes]:
    """(``header.stamp`` in ns, ``header.frame_id`` bytes) of a serialised message that
    starts with a std_msgs/Header (JointState, JointTrajectory, Temperature), read
    without decoding the rest; (-1, b"") for bytes too short to hold one."""
    import struct

    raw = bytes(raw[:64])
    if len(raw) < 16:
        return -1, b""
    order = "<" if raw[1] == 1 else ">"
    sec, nanosec, size = struct.unpack_from(order + "iII", raw, 4)
    return sec * 1_000_000_000 + nanosec, raw[16 : 16 + max(size - 1, 0)]


def is_end_of_stream(raw: bytes | memoryview) -> bool:
    """Whether serialised sample bytes are the end-of-stream message."""
    return header_of(raw)[1] == _END_BYTES


def subscribe_samples(
    node: Node,
    topic: str,
    samples_per_message: int,
    callback: Callable[[SampleBlock], None],
    qos: QoSProfile,
    on_end: Callable[[int], None] | None = None,
):
    """Subscribe ``topic`` in the form of B; ``callback`` gets each message as a block,
    ``on_end`` the stamp of the end-of-stream message (without ``on_end`` it is
    ignored; with it, the node's ``end_seen`` is set first: the input that ends the
    node's run has ended, :meth:`piezo_openloop.nodes.common.PiezoNode.awaiting_end`)."""
    if on_end is not None:
        forward = on_end

        def on_end(stamp: int) -> None:
            node.end_seen = True
            forward(stamp)

    if samples_per_message == 1:

        def on_msg(msg: JointState) -> None:
            if msg.header.frame_id == END_OF_STREAM:
                if on_end is not None:
                    on_end(stamp_ns(msg.header.stamp))
                return
            callback(_from_joint_state(msg))

        return _subscribe(node, JointState, topic, on_msg, qos, False)

    def on_raw(raw: bytes) -> None:
        if is_end_of_stream(raw):
            if on_end is not None:
                on_end(header_of(raw)[0])
            return
        callback(_from_bytes(raw))

    return _subscribe(node, message_type(samples_per_message), topic, on_raw, qos, True)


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

    def publish_end(self, stamp: int, names: Sequence[str]) -> None:
        """The end-of-stream message: no sample, ``header.frame_id`` END_OF_STREAM,
        ``stamp`` the last sample's stamp (ns)."""
        msg = self.pub.msg_type()
        set_stamp(msg.header.stamp, max(int(stamp), 0))
        msg.header.frame_id = END_OF_STREAM
        if self.samples_per_message == 1:
            msg.name = list(names)
        else:
            msg.joint_names = list(names)
        self.pub.publish(msg)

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
    "header_of",
    "is_end_of_stream",
    "message_type",
    "newer_than",
    "rclpy_check",
    "subscribe_samples",
]
