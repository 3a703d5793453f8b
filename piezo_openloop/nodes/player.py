"""A player of ours: one recorded topic of a bag published again, as recorded (the CDR
bytes, no decode), with the QoS it was recorded with (the bag's
``offered_qos_profiles``, :func:`piezo_openloop.io.bag.qos.playback_profile`), as
``ros2 bag play`` does.  A bag of this package's graph offers its chain topics reliable
and transient local, which the stages' default ``input_qos: lossless`` takes.

It lives in the package, not the test tree, because it is what a user replaying a bag
into their own stack needs, and it is small; ``piezo-openloop replay --graph`` instead
plays the recorded reference through the reference generator (a csv scenario), which
owns the run's start-up wait, flow control and end of stream.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile

from piezo_openloop.io.bag import read_raw_topic
from piezo_openloop.io.bag.qos import playback_profile
from piezo_openloop.nodes.bag_qos import profile_of


def message_class(msgtype: str) -> type:
    """``sensor_msgs/msg/JointState`` -> the rclpy message class."""
    package, _, name = msgtype.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class TopicPlayer:
    """Publish ``topic`` of ``bag`` on ``node`` (as ``out_topic``, default the same name)
    with its recorded QoS; :meth:`play` sends every message in bag order."""

    def __init__(self, node: Node, bag: str | Path, topic: str, out_topic: str | None = None):
        msgtype, offers, messages = read_raw_topic(bag, topic)
        self.offers = offers
        self.qos: QoSProfile = profile_of(playback_profile(offers, topic))
        self.messages: list[tuple[int, bytes]] = messages
        self.pub: Any = node.create_publisher(message_class(msgtype), out_topic or topic, self.qos)

    def play(self, start: int = 0, stop: int | None = None) -> int:
        """Publish messages ``start:stop`` as fast as the publisher takes them (the
        history holds them for a slow reliable subscriber); returns how many."""
        chosen = self.messages[start:stop]
        for _, raw in chosen:
            self.pub.publish(raw)
        return len(chosen)

    def wait_acked(self, timeout_s: float = 60.0) -> bool:
        """Whether every reliable subscriber acknowledged what was played."""
        return bool(self.pub.wait_for_all_acked(Duration(seconds=timeout_s)))
