"""RunInfo as a ROS 2 message on ``<namespace>/run_info``, where the generated interface
package ``piezo_openloop_interfaces`` is importable (a colcon workspace that built it).

Without it (the editable venv install, which has no colcon build) nothing is published:
the record goes into the bag only, as before.  The bytes published are those written into
the bag (rosbags' CDR of the same ``RunInfo.msg``), so a subscriber and a bag reader see
one record.  QoS: reliable, transient local, depth 1, so a late subscriber (``ros2 topic
echo``) still receives it while the recorder runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from piezo_openloop.io.runinfo import RunInfo, serialize_run_info

RUN_INFO_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def generated_run_info_type() -> Any | None:
    """``piezo_openloop_interfaces.msg.RunInfo``, or None where it is not built."""
    try:
        from piezo_openloop_interfaces.msg import RunInfo as RunInfoMsg
    except ImportError:
        return None
    return RunInfoMsg


def run_info_publisher(node: Node, topic: str = "run_info") -> Callable[[RunInfo], None] | None:
    """A function that publishes one :class:`RunInfo` on ``topic`` (relative: in the node's
    namespace), or None without the generated package."""
    msg_type = generated_run_info_type()
    if msg_type is None:
        return None
    publisher = node.create_publisher(msg_type, topic, RUN_INFO_QOS)

    def publish(info: RunInfo) -> None:
        publisher.publish(serialize_run_info(info))  # raw CDR: rclpy publishes bytes as is

    return publish
