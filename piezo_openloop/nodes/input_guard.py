"""The foreign-publisher guard (issue 25 item 9): a node acts only on the upstream nodes
its graph names.

Which publishers an input accepts (docs/interfaces.md "Foreign-publisher guard"): the
registry's nodes that publish the input's signal (:data:`piezo_openloop.registry.NODES`,
``publishes`` and ``events``), in the node's own namespace, and the nodes the parameter
``upstream_node`` names (comma-separated; a name without a leading ``/`` is in the
node's namespace; ``*`` switches the guard off).  On the inputs other people's nodes
may feed (:data:`piezo_openloop.signals.EXTERNAL_SIGNALS`: a lab's sensor, an assembly
planner) with ``upstream_node`` empty, one publisher that is not the registry's node is
accepted as the lab's node in its place (as the reference generator's start-up check
counts it); a second publisher beside it is foreign.

What the guard can and cannot do: rclpy callbacks do not say which publisher sent a
message, so the guard watches the graph (DDS discovery, every :data:`CHECK_PERIOD_S`)
and, once a foreign publisher is on an input, refuses the whole input from then on,
for the rest of the node's life (latched: a stray publisher may have sent samples
before discovery reported it, so the run is not trusted again; restart the node).
Samples that arrive before discovery reports the publisher (typically 1-4 s on
loopback) are processed; a publisher whose node name is not discovered yet is given
:data:`NAME_WAIT_S` for it, then counts as foreign.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from piezo_openloop.registry import NODE_TABLE
from piezo_openloop.signals import EXTERNAL_SIGNALS

#: how rmw names a publisher's node before the node's name has been discovered
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: how long a publisher's unknown node name is waited for before it counts as foreign (s)
NAME_WAIT_S = 3.0
#: period of the graph check (s, steady clock)
CHECK_PERIOD_S = 0.5
#: ``upstream_node`` value that accepts any publisher (the guard off)
ANY_PUBLISHER = "*"


def registry_publishers(signal: str) -> tuple[str, ...]:
    """The registry's nodes that publish ``signal`` (a sample signal or an event topic)."""
    return tuple(n.name for n in NODE_TABLE if signal in n.publishes or signal in n.events)


def full_name(namespace: str, name: str) -> str:
    """``/ns/name`` of a node (the root namespace gives ``/name``)."""
    return f"{namespace.rstrip('/')}/{name}"


def parse_upstream(value: str, namespace: str) -> set[str] | None:
    """The fully qualified node names ``upstream_node`` names; None for ``*`` (any)."""
    names = [v.strip() for v in str(value).split(",") if v.strip()]
    if ANY_PUBLISHER in names:
        return None
    return {n if n.startswith("/") else full_name(namespace, n) for n in names}


class InputGuard:
    """The guard of one node's inputs (module docstring).  :meth:`wrap` a subscription's
    callback; ``on_foreign(topic, publishers)`` is called once per input when it is
    refused (after the ERROR on /rosout)."""

    def __init__(
        self, node: Node, upstream: str, on_foreign: Callable[[str, list[str]], None]
    ) -> None:
        self.node = node
        ns = node.get_namespace()
        self.namespace = ns
        self.extra = parse_upstream(upstream, ns)
        self.on_foreign = on_foreign
        self.allowed: dict[str, set[str]] = {}  # topic -> accepted publishers
        self.external: dict[str, bool] = {}  # topic -> a lab's node may stand in
        self.refused: dict[str, list[str]] = {}  # topic -> the foreign publishers (latched)
        self.refused_messages = 0
        self._unknown_since: dict[str, float] = {}
        self._timer = None

    @property
    def enabled(self) -> bool:
        return self.extra is not None

    def wrap(self, topic: str, signal: str, callback: Callable[[Any], None]):
        """``callback`` behind the guard of input ``topic`` (fully qualified) carrying
        ``signal``: it is not called once the input is refused."""
        if not self.enabled:
            return callback
        own = {full_name(self.namespace, n) for n in registry_publishers(signal)}
        self.allowed[topic] = own | self.extra
        self.external[topic] = signal in EXTERNAL_SIGNALS and not self.extra
        if self._timer is None:
            self._timer = self.node.create_timer(CHECK_PERIOD_S, self.check)
        refused = self.refused

        def guarded(msg: Any) -> None:
            if topic in refused:
                self.refused_messages += 1
                return
            callback(msg)

        return guarded

    def foreign_on(self, topic: str) -> list[str]:
        """The publishers of ``topic`` the input does not accept (empty: none, or names
        still being discovered)."""
        infos = self.node.get_publishers_info_by_topic(topic)
        names = sorted({full_name(i.node_namespace, i.node_name) for i in infos})
        unknown = [n for n in names if n.endswith(UNKNOWN_NODE)]
        if unknown:
            since = self._unknown_since.setdefault(topic, time.monotonic())
            if time.monotonic() - since < NAME_WAIT_S:
                return []
        else:
            self._unknown_since.pop(topic, None)
        allowed = self.allowed[topic]
        foreign = [n for n in names if n not in allowed]
        if self.external[topic] and len(foreign) == 1 and len(names) == 1:
            return []  # a lab's sensor or planner in place of the registry's node
        return foreign

    def check(self) -> None:
        """One look at the graph: refuse every input that has a foreign publisher."""
        for topic in self.allowed:
            if topic in self.refused:
                continue
            foreign = self.foreign_on(topic)
            if not foreign:
                continue
            self.refused[topic] = foreign
            expected = ", ".join(sorted(self.allowed[topic])) or "none"
            self.node.get_logger().error(
                f"refusing {topic}: publisher(s) {', '.join(foreign)} are not of this graph "
                f"(accepted: {expected}); no sample of it is used from now on (restart the "
                "node; a lab's own node is accepted with parameter upstream_node)"
            )
            self.on_foreign(topic, foreign)
            diagnostics = getattr(self.node, "diagnostics", None)
            if diagnostics is not None:  # the ERROR on /diagnostics now, not in up to 1 s
                diagnostics.publish()

    def summary(self) -> str:
        """The refused inputs and their foreign publishers, for /diagnostics."""
        if not self.refused:
            return "none"
        return "; ".join(f"{t}: {', '.join(names)}" for t, names in self.refused.items())
