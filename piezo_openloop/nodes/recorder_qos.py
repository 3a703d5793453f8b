"""The recorder's subscriptions follow what the publishers offer, as ``ros2 bag record``
does (rosbag2_transport ``qos.cpp``, ``adapt_request_to_offers``): a topic is
subscribed once its first publishers are discovered, RELIABLE only if all of them offer
RELIABLE and TRANSIENT_LOCAL only if all offer it, with the history depth of the
package's own profile for that kind of topic.  Their offers go into the bag's metadata
(``offered_qos_profiles``).  A publisher that turns up later with an offer the
subscription cannot take is reported in one WARN line (its node, its offer, the fix),
never silently unrecorded.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from piezo_openloop.io.bag.qos import adapt_to_offers, compatible
from piezo_openloop.nodes.bag_qos import offer_of

#: s between two looks at the ROS graph for topics not subscribed yet; the subscribed
#: ones are looked at every RESCAN_TICKS of them (a late publisher)
POLL_S = 0.1
RESCAN_TICKS = 10


def _describe(reliable: bool, transient_local: bool) -> str:
    return (
        f"{'reliable' if reliable else 'best effort'}, "
        f"{'transient local' if transient_local else 'volatile'}"
    )


class OfferFollower:
    """Subscribe each of ``topics`` (full name -> (message class, raw callback, history
    depth)) once its publishers are discovered; ``on_subscribed(topic, offers)`` is called
    just before (the recorder registers the topic in the bag with those offers)."""

    def __init__(
        self,
        node: Node,
        topics: dict[str, tuple[type, Callable[[bytes], None], int]],
        on_subscribed: Callable[[str, list[Any]], None],
    ) -> None:
        self.node = node
        self.pending = dict(topics)
        self.on_subscribed = on_subscribed
        #: topic -> (reliable, transient_local) of its subscription
        self.requested: dict[str, tuple[bool, bool]] = {}
        self.subs: list[Any] = []
        self._known: dict[str, set[bytes]] = {}  # publisher gids already looked at
        self._ticks = 0
        self.poll()
        self.timer = node.create_timer(
            POLL_S, self.poll, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def poll(self) -> None:
        """Subscribe what has publishers now; now and then, check the late publishers of
        what is subscribed."""
        for topic in list(self.pending):
            infos = self.node.get_publishers_info_by_topic(topic)
            if infos:
                self._subscribe(topic, infos)
        self._ticks += 1
        if self._ticks % RESCAN_TICKS == 0:
            for topic in self.requested:
                self._check_late(topic, self.node.get_publishers_info_by_topic(topic))

    def _subscribe(self, topic: str, infos: list[Any]) -> None:
        cls, callback, depth = self.pending.pop(topic)
        offers = [offer_of(i.qos_profile) for i in infos]
        reliable, latched = adapt_to_offers(offers)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        self.on_subscribed(topic, offers)
        self.requested[topic] = (reliable, latched)
        self._known[topic] = {bytes(i.endpoint_gid) for i in infos}
        if cls is not String:  # a sample topic: behind the foreign-publisher guard
            base = topic.rstrip("/").rpartition("/")[2]
            callback = self.node.guard.wrap(topic, base, callback)
        self.subs.append(self.node.create_subscription(cls, topic, callback, qos, raw=True))
        self.node.get_logger().debug(
            f"recording {topic} as {_describe(reliable, latched)} ({len(infos)} publisher(s))"
        )

    def _check_late(self, topic: str, infos: list[Any]) -> None:
        reliable, latched = self.requested[topic]
        known = self._known[topic]
        for info in infos:
            gid = bytes(info.endpoint_gid)
            if gid in known:
                continue
            known.add(gid)
            offer = offer_of(info.qos_profile)
            if compatible(offer, reliable, latched):
                continue
            offered = _describe(
                offer.reliability.name == "RELIABLE", offer.durability.name == "TRANSIENT_LOCAL"
            )
            who = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            self.node.get_logger().warning(
                f"{topic}: a publisher that came later ({who}) offers {offered}, which the "
                f"recording subscription ({_describe(reliable, latched)}, made for the "
                "first publishers) cannot take: its samples are NOT recorded; start the "
                "recorder after it, or set the recorder's input_qos (sensor_data takes any)"
            )
