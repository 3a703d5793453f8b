"""rclpy QoS profiles and the bag's (``rosbags.interfaces.Qos``, rmw's enum values):
what the recorder stores of the publishers it discovered, and what a player offers."""

from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from piezo_openloop.io.bag.qos import INFINITE
from piezo_openloop.signals import HISTORY_DEPTH

_NS_PER_S = 1_000_000_000
#: rmw reports an unlimited duration as this many ns (or more)
_INFINITE_NS = INFINITE.sec * _NS_PER_S + INFINITE.nsec


def _time(duration: Any) -> QosTime:
    ns = int(duration.nanoseconds)
    if ns <= 0 or ns >= _INFINITE_NS:
        return INFINITE if ns > 0 else QosTime(0, 0)
    return QosTime(*divmod(ns, _NS_PER_S))


def _duration(t: QosTime) -> Duration:
    if (t.sec, t.nsec) in ((0, 0), tuple(INFINITE)):
        return Duration()  # rmw's default: no limit
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def offer_of(profile: QoSProfile) -> Qos:
    """The bag form of a discovered publisher's profile (TopicEndpointInfo.qos_profile)."""
    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _time(profile.deadline),
        _time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def profile_of(offer: Qos) -> QoSProfile:
    """The rclpy profile that offers ``offer`` again.  A history rmw did not report
    (UNKNOWN, or depth 0: discovery does not carry it) becomes KEEP_LAST of the chain's
    depth; a policy it reports as UNKNOWN becomes the system default."""

    def known(value: Any, policy: Any) -> Any:
        return policy(value.value) if value.name != "UNKNOWN" else policy.SYSTEM_DEFAULT

    history = known(offer.history, HistoryPolicy)
    depth = int(offer.depth)
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL) or (
        history == HistoryPolicy.KEEP_LAST and depth <= 0
    ):
        history, depth = HistoryPolicy.KEEP_LAST, HISTORY_DEPTH
    return QoSProfile(
        history=history,
        depth=max(depth, 1),
        reliability=known(offer.reliability, ReliabilityPolicy),
        durability=known(offer.durability, DurabilityPolicy),
        deadline=_duration(offer.deadline),
        lifespan=_duration(offer.lifespan),
        liveliness=known(offer.liveliness, LivelinessPolicy),
        liveliness_lease_duration=_duration(offer.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(offer.avoid_ros_namespace_conventions),
    )
