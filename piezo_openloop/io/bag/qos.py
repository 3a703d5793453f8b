"""The QoS in a bag: each topic's ``offered_qos_profiles`` (rosbag2's metadata field: the
profiles the topic's publishers offered when it was recorded, in rosbag2's YAML form), so
that a player republishes a topic with the QoS it had (docs/interfaces.md "Bags").

No rclpy here: profiles are ``rosbags.interfaces.Qos`` tuples, whose enum values are
rmw's (the nodes convert, :mod:`piezo_openloop.nodes.bag_qos`).

- :data:`GRAPH_OFFERS`: what the package's publishers offer (the offline writer,
  ``simulate``, stores these, as the recorder stores what it discovered);
  ``test/io/test_io_bag_qos.py`` checks them against :mod:`piezo_openloop.nodes.common`.
- :func:`adapt_to_offers`: the subscription that receives from every offer, as
  ``ros2 bag record`` makes it (rosbag2_transport ``qos.cpp``, ``adapt_request_to_offers``).
- :func:`read_offered_qos`: topic -> profiles, from a bag.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from piezo_openloop.signals import HISTORY_DEPTH

#: rmw's "no limit" for a duration (deadline, lifespan, lease), as rosbag2 writes it
INFINITE = QosTime(2147483647, 4294967295)


def profile(
    reliable: bool, transient_local: bool, depth: int, history: QosHistory = QosHistory.KEEP_LAST
) -> Qos:
    """A profile with rmw's defaults for the policies that are not chosen here."""
    return Qos(
        history,
        int(depth),
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        INFINITE,
        INFINITE,
        QosLiveliness.AUTOMATIC,
        INFINITE,
        False,
    )


#: what the package's own publishers offer, by kind of topic (nodes/common.py:
#: SAMPLE_QOS for the samples, EVENT_QOS for driver_event); run_info is written by the
#: recorder, not published: a player offers it latched (one message, transient local)
GRAPH_OFFERS: dict[str, Qos] = {
    "sample": profile(True, True, HISTORY_DEPTH),
    "event": profile(True, True, 1000),
    "run_info": profile(True, True, 1),
}


def graph_offer(topic: str) -> Qos:
    """What the package's publisher of ``topic`` (``<ns>/<signal>``) offers."""
    base = topic.rstrip("/").rpartition("/")[2]
    if base == "run_info":
        return GRAPH_OFFERS["run_info"]
    if base == "driver_event":
        return GRAPH_OFFERS["event"]
    return GRAPH_OFFERS["sample"]


def adapt_to_offers(offers: Sequence[Qos]) -> tuple[bool, bool]:
    """(reliable, transient_local) of a subscription that matches every offer: RELIABLE
    only if every publisher offers RELIABLE, TRANSIENT_LOCAL only if every one offers
    it (an empty ``offers``: neither, as rosbag2 subscribes with no publisher)."""
    if not offers:
        return False, False
    reliable = all(q.reliability == QosReliability.RELIABLE for q in offers)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)
    return reliable, latched


def compatible(offer: Qos, reliable: bool, transient_local: bool) -> bool:
    """Whether a publisher offering ``offer`` reaches a subscription that requests
    (``reliable``, ``transient_local``) (DDS's request/offer rule for the two policies)."""
    if reliable and offer.reliability != QosReliability.RELIABLE:
        return False
    return not (transient_local and offer.durability != QosDurability.TRANSIENT_LOCAL)


def playback_profile(offers: Sequence[Qos], topic: str) -> Qos:
    """The profile a player offers ``topic`` with: the recorded offer when the publishers
    agreed (the usual case: one publisher), else one every recorded subscriber could take
    (:func:`adapt_to_offers`); a topic recorded with no offer gets :func:`graph_offer`."""
    if not offers:
        return graph_offer(topic)
    if len(set(offers)) == 1:
        return offers[0]
    reliable, latched = adapt_to_offers(offers)
    return profile(reliable, latched, max(q.depth for q in offers) or HISTORY_DEPTH)


def read_offered_qos(bag: str | Path) -> dict[str, list[Qos]]:
    """Topic -> the ``offered_qos_profiles`` the bag's metadata holds for it (the first
    connection of the topic)."""
    from .folder import _open_reader

    reader = _open_reader(Path(bag))
    try:
        out: dict[str, list[Qos]] = {}
        for conn in reader.connections:
            ext = getattr(conn, "ext", None)
            out.setdefault(conn.topic, list(getattr(ext, "offered_qos_profiles", []) or []))
        return out
    finally:
        reader.close()
