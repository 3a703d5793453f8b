"""What the reference generator watches in the ROS graph: whether every node of its graph
is up and every signal of the chain has its publisher and subscribers (before the first
sample), and how far each signal of the chain lags (during a realtime run).

Start-up (docs/interfaces.md "Reference generator"): the nodes are those of the graph in
the registry (:func:`piezo_openloop.registry.graph_nodes`), in the generator's
namespace; a lab's sensor in place of ``plant_simulator`` counts as that node when it
publishes ``displacement``.  ``temperature`` is optional.  The actuator driver is a
managed node: the graph is complete only once it is ``active`` (its ``get_state``
service, :class:`DriverState`); before that it drops every command.
"""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from piezo_openloop.nodes.blocks import header_of, message_type
from piezo_openloop.registry import NODES, graph_nodes
from piezo_openloop.signals import SIGNALS

PLANT = "plant_simulator"
DRIVER = "actuator_driver"
OPTIONAL_SIGNALS = ("temperature",)
#: a get_state request unanswered this long is sent again (s): one sent before the
#: reply path matched is lost
STATE_RESEND_S = 2.0


class DriverState:
    """The actuator driver's lifecycle state, asked over its ``get_state`` service
    (``<namespace>/actuator_driver/get_state``) whenever :meth:`label` is called and no
    request is in flight; '' until the first answer."""

    def __init__(self, node: Node) -> None:
        from lifecycle_msgs.srv import GetState

        self.request = GetState.Request()
        ns = node.get_namespace().rstrip("/")
        self.client = node.create_client(GetState, f"{ns}/{DRIVER}/get_state")
        self.future = None
        self.sent_at = 0.0
        self.last = ""

    def label(self) -> str:
        """The last state label answered (asking again for the next call)."""
        now = time.monotonic()
        if self.future is not None and self.future.done():
            result = self.future.result()
            self.last = result.current_state.label if result is not None else self.last
            self.future = None
        elif self.future is not None and now - self.sent_at > STATE_RESEND_S:
            self.client.remove_pending_request(self.future)
            self.future = None
        if self.future is None and self.client.service_is_ready():
            self.future = self.client.call_async(self.request)
            self.sent_at = now
        return self.last

    def destroy(self, node: Node) -> None:
        node.destroy_client(self.client)


def missing_from_graph(node: Node, graph: str, driver: DriverState | None = None) -> list[str]:
    """What is not there yet, one phrase each (empty: the graph is complete).  With
    ``driver``, also until the actuator driver is ``active``."""
    ns = node.get_namespace()
    members = graph_nodes(graph)
    up = {name for name, space in node.get_node_names_and_namespaces() if space == ns}
    sensor = bool(node.get_publishers_info_by_topic(node.resolve_topic_name("displacement")))
    plant_up = PLANT in up
    missing = []
    for member in members:
        if member != node.get_name() and member not in up and not (member == PLANT and sensor):
            missing.append(f"node {ns.rstrip('/')}/{member} is not up")
    for signal in SIGNALS:
        if signal in OPTIONAL_SIGNALS:
            continue
        topic = node.resolve_topic_name(signal)
        publishers = [m for m in members if signal in NODES[m].publishes]
        if not publishers:
            continue  # no node of this graph publishes it: no one to wait for
        if not node.get_publishers_info_by_topic(topic):
            missing.append(f"{topic} has no publisher ({' or '.join(publishers)})")
        subscribed = {
            i.node_name
            for i in node.get_subscriptions_info_by_topic(topic)
            if i.node_namespace == ns
        }
        for member in members:
            if member == PLANT and not plant_up:
                continue  # a lab's sensor subscribes as it likes
            if signal in NODES[member].subscribes and member not in subscribed:
                if member != node.get_name():
                    missing.append(f"{topic} is not subscribed by {member}")
    if driver is not None and DRIVER in members and DRIVER in up:
        label = driver.label()
        if label != "active":
            state = f"lifecycle state '{label}'" if label else "no answer from get_state yet"
            missing.append(f"node {ns.rstrip('/')}/{DRIVER} is not active ({state})")
    return missing


# What the lag monitor subscribes with: no history, no acknowledgement (a best-effort
# reader costs a reliable writer one send per message and never holds it up).
MONITOR_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.VOLATILE,
)


class ChainLag:
    """The newest stamp seen on each intermediate signal of ``graph`` (raw, header only),
    to name the slowest node when the run falls behind."""

    def __init__(self, node: Node, graph: str, samples_per_message: int) -> None:
        members = graph_nodes(graph)
        self.publisher = {s: m for s in SIGNALS for m in members if s in NODES[m].publishes}
        self.chain = [s for s in SIGNALS if s not in OPTIONAL_SIGNALS and s in self.publisher]
        self.stamps: dict[str, int] = {s: -1 for s in self.chain}
        self.subs = []
        cls = message_type(samples_per_message)
        for signal in self.chain[1:-1]:  # the generator knows reference and displacement
            self.subs.append(
                node.create_subscription(cls, signal, self._on_raw(signal), MONITOR_QOS, raw=True)
            )

    def _on_raw(self, signal: str):
        stamps = self.stamps

        def on_raw(raw: bytes) -> None:
            stamp = header_of(raw)[0]
            if stamp > stamps[signal]:
                stamps[signal] = stamp

        return on_raw

    def slowest(self, reference_ns: int, displacement_ns: int) -> tuple[str, float]:
        """(node, seconds behind its input) of the node furthest behind its input."""
        self.stamps[self.chain[0]] = reference_ns
        self.stamps[self.chain[-1]] = displacement_ns
        best, behind = "?", -1.0
        for upstream, downstream in zip(self.chain, self.chain[1:], strict=False):
            up, down = self.stamps[upstream], self.stamps[downstream]
            if up < 0:
                continue
            lag = (up - max(down, 0)) * 1e-9 if down >= 0 else float("inf")
            if lag > behind:
                best, behind = self.publisher[downstream], lag
        return best, behind
