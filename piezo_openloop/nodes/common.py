"""What every node shares: environment, QoS, parameter declaration and the main loop.

Nodes are thin adapters: declare parameters (:mod:`piezo_openloop.nodes.parameters`, from
each node's schema in :mod:`piezo_openloop.registry`), subscribe, call a core block per
sample, publish.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from piezo_openloop import registry
from piezo_openloop.nodes.diagnostics import Health, NodeDiagnostics, input_health
from piezo_openloop.nodes.input_guard import InputGuard
from piezo_openloop.nodes.parameters import (
    NODE_ARGS,
    declare_parameters,
    refuse_fixed,
    warn_near_misses,
)
from piezo_openloop.nodes.stop_signals import StopFlag, ignore_stop_signals
from piezo_openloop.params.files import ParamsError
from piezo_openloop.signals import EXTERNAL_SIGNALS, HISTORY_DEPTH


def ros_environment_defaults() -> None:
    """DDS stays on loopback unless the user chose otherwise (set before rclpy.init)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


# Sample topics: the chain's one QoS contract (docs/interfaces.md "QoS").  RELIABLE with
# a deep KEEP_LAST history (10 000 messages of slack for a slow subscriber; the lockstep
# window and the realtime lag bound stay far below it) and TRANSIENT_LOCAL, so a
# subscriber whose match completes a moment after the first samples still receives them
# (discovery can take ~3 s here).  VOLATILE was measured: it lost the first lockstep
# window of a run at a late match (load 7); TRANSIENT_LOCAL cost the peer graph 12 % of
# its lockstep rate (benchmarks/bench_peer.py --what qos).
SAMPLE_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=HISTORY_DEPTH,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# What ``input_qos`` chooses for the subscriptions to the signals that other people's
# nodes may publish (signals.EXTERNAL_SIGNALS).  Every profile keeps the deep history.
INPUT_QOS = {
    "lossless": SAMPLE_QOS,
    "reliable": QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=10000,
        durability=DurabilityPolicy.VOLATILE,
    ),
    "sensor_data": QoSProfile(
        reliability=ReliabilityPolicy.BEST_EFFORT,
        history=HistoryPolicy.KEEP_LAST,
        depth=10000,
        durability=DurabilityPolicy.VOLATILE,
    ),
}

# Events (std_msgs/String, JSON): few, none lost, a late subscriber (the recorder) gets
# them all.
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class PiezoNode(Node):
    """A node whose parameters come from its registry entry
    (:data:`piezo_openloop.registry.NODES`); refuses bad values by name.

    The values are rclpy's parameter overrides: what rcl made of every ``--params-file``
    and ``-p`` of the command line (rcl's precedence, docs/interfaces.md "Node
    parameters"); the node never reads a params file for values.  An integer given to a
    float parameter is that float (as the offline tools read it).  Every parameter is
    declared read-only: a run's configuration is fixed once the node runs (a change
    mid-run would break the graph/offline equivalence), ``ros2 param describe`` says so,
    and ``ros2 param set`` is refused with :data:`FIXED_FOR_THE_RUN`.  ``use_sim_time``
    is read-only too, and must be false (the nodes pace and stamp by the system clock).
    Models arrive as parameter subtrees (``hysteresis.*``, ``creep.*``, ...) of variable
    shape written by ``identify``: each given override below the node's model prefixes
    is declared read-only too.
    """

    # The node whose constructor runs now: a start-up error is logged through its logger
    # (console, ROS log file and /rosout), see run_nodes.
    under_construction: Node | None = None

    def __init__(self, node_name: str, load_parameters: bool = True) -> None:
        super().__init__(
            node_name,
            namespace=os.environ.get("PIEZO_NAMESPACE", "/piezo"),
            automatically_declare_parameters_from_overrides=True,
        )
        PiezoNode.under_construction = self
        self.registry_info = registry.node(node_name)
        warn_near_misses(self, node_name)
        self.params: dict[str, Any] = {}
        self.qos_incompatible = 0
        if load_parameters:
            self.load_parameters()

    def load_parameters(self) -> None:
        """Declare the parameters (read-only from then on) and check them: a ParamsError
        naming a bad value.  At construction, or (a managed node) at ``configure``; then
        the input guard and /diagnostics (issue 25 items 7 and 9: /diagnostics at 1 Hz;
        only the graph's nodes feed the node), once."""
        self.params = declare_parameters(self, self.registry_info)
        if getattr(self, "guard", None) is None:
            self.guard = InputGuard(self, self.params["upstream_node"], self.on_foreign_input)
            self.diagnostics = NodeDiagnostics(self, self.diagnostic_role, self.diagnostic_status)

    #: the role in the node's /diagnostics status name, ``<node name>: <role>``
    diagnostic_role = "node"

    def diagnostic_status(self) -> Health:
        """The node's /diagnostics status (nodes/diagnostics.py); nodes add their own."""
        return input_health(self)

    def on_foreign_input(self, topic: str, publishers: list[str]) -> None:
        """The guard refused input ``topic`` (nodes/input_guard.py): the node's reaction
        besides the ERROR already logged (the driver goes to its safe state)."""

    def set_parameters(self, parameter_list: list[Any]) -> list[SetParametersResult]:
        """rclpy's, but a read-only parameter is refused with :data:`FIXED_FOR_THE_RUN`."""
        return [
            refuse_fixed(self, [p]) or super(PiezoNode, self).set_parameters([p])[0]
            for p in parameter_list
        ]

    def set_parameters_atomically(self, parameter_list: list[Any]) -> SetParametersResult:
        """rclpy's (the parameter services call it), but a read-only parameter is refused
        with :data:`FIXED_FOR_THE_RUN`."""
        refused = refuse_fixed(self, parameter_list)
        return refused or super().set_parameters_atomically(parameter_list)

    #: a chain node: True once it took a sample of the run, until it forwarded the
    #: end-of-stream (docs/interfaces.md "End of stream"); a node that is stopped in
    #: between keeps spinning until then (bounded: :data:`END_DRAIN_S`), so no sample in
    #: flight is lost
    stream_open: bool = False
    #: the end-of-stream came on the node's input (nodes/blocks.py subscribe_samples)
    end_seen: bool = False
    #: messages taken on the node's subscriptions (:func:`drain_until_end`)
    messages_in: int = 0

    def begin_stop(self) -> None:
        """The first stop signal: the node's part in ending the run (the reference
        generator stops publishing and sends the end-of-stream)."""

    def awaiting_end(self) -> bool:
        """Whether the node still waits for the end-of-stream of a run: it took samples
        and has not forwarded the end yet, or it has taken none and no end came while a
        publisher feeds its input (the run's samples may still be on their way to it: a
        Ctrl-C of ``ros2 launch`` at load reached a node before its first sample, which
        exited at once, and none of the 3870 samples in flight reached the bag)."""
        if self.stream_open:
            return True
        if self.end_seen or self.guard.refused:
            return False
        return bool(self.input_publishers())

    def input_publishers(self) -> int | None:
        """The publishers this node sees on its first input (its own view of the graph,
        which discovery may give later than the publisher's); None without an input."""
        inputs = self.registry_info.subscribes
        return self.count_publishers(self.resolve_topic_name(inputs[0])) if inputs else None

    def on_stop(self, loop: NodeLoop) -> None:
        """At shutdown, before the node is destroyed: flush what it published."""
        flush_publishers(self)

    def subscribe(self, msg_type: Any, topic: str, callback: Callable, raw: bool = False):
        """A subscription to a sample topic: lossless (:data:`SAMPLE_QOS`) between the
        package's own nodes; for a signal that other people's nodes may publish, the QoS
        that parameter ``input_qos`` chooses, and an error naming the fix when a
        publisher with an incompatible QoS turns up.  Behind the foreign-publisher
        guard (nodes/input_guard.py)."""
        base = topic.rstrip("/").rpartition("/")[2]
        choice = self.params.get("input_qos", "lossless") if base in EXTERNAL_SIGNALS else None
        qos = INPUT_QOS[choice] if choice else SAMPLE_QOS

        def on_incompatible(info: Any) -> None:
            policy = getattr(info.last_policy_kind, "name", info.last_policy_kind)
            hint = (
                input_qos_hint(choice, str(policy), self.get_name() == "recorder")
                if choice
                else "this topic is the package's own; publish it reliable, transient local"
            )
            self.qos_incompatible += 1
            self.get_logger().error(
                f"a publisher of {self.resolve_topic_name(topic)} offers an incompatible QoS "
                f"({policy}): its samples are not received; {hint}",
                throttle_duration_sec=5.0,
            )

        events = SubscriptionEventCallbacks(incompatible_qos=on_incompatible)
        guarded = self.guard.wrap(self.resolve_topic_name(topic), base, callback)

        def callback(msg: Any) -> None:
            self.messages_in += 1  # the stop's drain goes on while messages arrive
            guarded(msg)

        return self.create_subscription(
            msg_type, topic, callback, qos, event_callbacks=events, raw=raw
        )

    def stop_status(self) -> int:
        """Exit status when stopped by a signal: 0, unless the node's work was cut short."""
        return 0

    def create_timer(self, timer_period_sec: float, callback: Callable, *args, **kwargs):
        """rclpy's create_timer; a :class:`StopNode` the callback raises is handed to
        :class:`NodeLoop` (which raises it from ``spin_once``) instead of going through
        the executor: the events executor would log it as a fatal error first.  The
        wrapper takes no argument: rclpy from Kilted on passes a ``TimerInfo`` to a
        callback whose signature accepts one, which the node callbacks do not."""

        def deferring_stop():
            try:
                return callback()
            except StopNode as stop:
                PENDING_STOPS.append(stop)
                return None

        return super().create_timer(timer_period_sec, deferring_stop, *args, **kwargs)


def input_qos_hint(choice: str, policy: str, recorder: bool = False) -> str:
    """What to set ``input_qos`` to for a publisher whose offer fails on ``policy``
    (RELIABILITY: it is best effort; DURABILITY: it is volatile), never the value set."""
    if "RELIABILITY" in policy:
        values = ["'sensor_data' (best effort: any publisher, samples may be lost)"]
    else:
        values = [
            "'reliable' for a publisher with the default QoS",
            "'sensor_data' for any publisher",
        ]
    values = [v for v in values if not v.startswith(f"'{choice}'")]
    if recorder:
        values.insert(0, "'adapt' (follow the publishers' offers)")
    return f"set parameter input_qos (now '{choice}') to " + ", or ".join(values)


FLUSH_TIMEOUT = Duration(seconds=10.0)
#: after a stop signal, how long a node waits for the end-of-stream of a run with no
#: message arriving (s)
END_DRAIN_S = 10.0
#: ... and at most in all while messages keep arriving (s): a chain slower than real
#: time at load drains its backlog (the plant took 14 s after a Ctrl-C 4 s into a
#: realtime run at load 20).  With the flush (10 s), within the launch file's
#: ``sigterm_timeout`` and ``run``'s SIGINT wait (60 and 55 s).
DRAIN_CAP_S = 40.0


def _messages_in(nodes: Sequence[Node]) -> int:
    return sum(getattr(n, "messages_in", 0) for n in nodes)


def drain_until_end(
    loop: NodeLoop, nodes: Sequence[Node], quiet_s: float, cap_s: float = DRAIN_CAP_S
) -> bool:
    """Spin until no node :meth:`~PiezoNode.awaiting_end` (every sample in flight went
    through); give up when no message arrived for ``quiet_s`` or after ``cap_s`` in
    all.  True if it got there.  A StopNode meanwhile ends the wait."""
    import time

    start = quiet_since = time.monotonic()
    seen = _messages_in(nodes)
    waiting = [n for n in nodes if getattr(n, "awaiting_end", lambda: False)()]
    for n in waiting:
        n.get_logger().info(
            f"stopping: waiting for the end of the stream (while samples arrive, at most "
            f"{cap_s:g} s)"
        )
    while waiting:
        now = time.monotonic()
        if now - quiet_since > quiet_s or now - start > cap_s:
            break
        try:
            loop.spin_once(timeout_sec=0.05)
        except StopNode:
            break
        if (count := _messages_in(nodes)) != seen:
            seen, quiet_since = count, time.monotonic()
        waiting = [n for n in nodes if n.awaiting_end()]
    for n in waiting:
        n.get_logger().warning(
            f"stopping without the end of the stream (nothing for {quiet_s:g} s, or "
            f"{cap_s:g} s in all): samples still in flight upstream are not processed"
        )
    return not waiting


def flush_publishers(node: Node, timeout: Duration = FLUSH_TIMEOUT) -> bool:
    """Wait until every matched reliable subscriber acknowledged what ``node`` published
    (so a node that exits loses no sample in flight).  True if all were acknowledged."""
    ok = all(pub.wait_for_all_acked(timeout) for pub in list(node.publishers))
    if not ok:
        node.get_logger().warning("exiting with samples not acknowledged by every subscriber")
    return ok


#: Environment variable choosing the executor of every node process: "events" (the
#: default: rclpy.experimental.EventsExecutor, in C++, where rclpy has it; Jazzy and
#: Kilted do) or "single" (rclpy's standard SingleThreadedExecutor, pure Python).  The
#: events executor takes ~40 % less CPU per message over the whole graph and doubles
#: the lockstep rate on this 2-core machine (benchmarks/bench_blocks.py --executor
#: single,events); the test suite passes with either.
EXECUTOR_ENV = "PIEZO_OPENLOOP_EXECUTOR"
EXECUTORS = ("events", "single")


def make_executor():
    """The executor :data:`EXECUTOR_ENV` names (ValueError for another name; "events"
    where rclpy has no EventsExecutor falls back to the standard one)."""
    choice = os.environ.get(EXECUTOR_ENV, "").strip().lower() or "events"
    if choice not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={choice!r}: expected one of {', '.join(EXECUTORS)}")
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy without it (before Jazzy's 7.1 backport)
            if os.environ.get(EXECUTOR_ENV):
                rclpy.logging.get_logger("piezo").warning(
                    f"{EXECUTOR_ENV}=events: this rclpy has no EventsExecutor, using the "
                    "standard one"
                )
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


class NodeLoop:
    """The spin of the sample-stream nodes: one single-threaded executor for
    subscriptions, timers and services (:func:`make_executor`: rclpy's EventsExecutor,
    or its standard SingleThreadedExecutor with ``PIEZO_OPENLOOP_EXECUTOR=single``).
    Each subscription's messages are handled in arrival order, one at a time, on this
    thread."""

    def __init__(self, nodes: Sequence[Node]) -> None:
        self.executor = make_executor()
        for node in nodes:
            self.executor.add_node(node)

    def spin_once(self, timeout_sec: float) -> None:
        """Handle one ready callback, waiting up to ``timeout_sec`` for one; raises the
        :class:`StopNode` a timer callback raised (:meth:`PiezoNode.create_timer`)."""
        if not PENDING_STOPS:
            self.executor.spin_once(timeout_sec=timeout_sec)
        if PENDING_STOPS:
            raise PENDING_STOPS.pop(0)


def run_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """Create the nodes, spin them in one executor until SIGINT/SIGTERM or a StopNode;
    then let each finish in reverse order of creation (``on_stop``: by default flush its
    publishers; the recorder drains and finalizes its bag) and always clean up (Fast DDS
    hangs at exit otherwise).  Returns the exit status; from then on the process ignores
    stop signals (:func:`ignore_stop_signals`): call it only as a process's main loop."""
    ros_environment_defaults()
    NODE_ARGS[:] = list(sys.argv if args is None else args)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    nodes: list[Node] = []
    status = 0
    try:
        for factory in factories:
            PiezoNode.under_construction = None
            nodes.append(factory())
        PiezoNode.under_construction = None
        loop = NodeLoop(nodes)
        while not stop.set:
            try:
                loop.spin_once(timeout_sec=0.1)
            except StopNode as done:
                status = done.status
                break
        if stop.set:
            for node in nodes:
                getattr(node, "begin_stop", lambda: None)()
            drain_until_end(loop, nodes, max(getattr(n, "drain_s", END_DRAIN_S) for n in nodes))
            status = max([status, *(getattr(n, "stop_status", lambda: 0)() for n in nodes)])
        for node in reversed(nodes):
            on_stop = getattr(node, "on_stop", None)
            if on_stop is not None:
                on_stop(loop)
            else:
                flush_publishers(node)
    except (
        ParamsError,
        ValueError,
        InvalidParameterValueException,
        InvalidParameterTypeException,
    ) as exc:
        # A start-up error (bad parameter, missing model file, ...): through the node's
        # logger when the node exists (console, ROS log, /rosout), exit status 2.
        failed = PiezoNode.under_construction
        logger = failed.get_logger() if failed is not None else rclpy.logging.get_logger("piezo")
        logger.fatal(f"error: {exc}")
        if failed is not None:
            Node.destroy_node(failed)  # half built: none of its own clean-up applies
        status = 2
    finally:
        PiezoNode.under_construction = None
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        ignore_stop_signals()  # this is a process's main loop: only its exit follows
    return status


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """One node in its own process: :func:`run_nodes` with one factory."""
    return run_nodes([factory], args)


#: StopNode exceptions raised by timer callbacks, for NodeLoop.spin_once to raise
PENDING_STOPS: list[StopNode] = []


class StopNode(Exception):
    """Raised from a callback to end the node's spin with an exit status."""

    def __init__(self, status: int = 0) -> None:
        super().__init__(status)
        self.status = status


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Any, ns: int) -> None:
    """Integer nanoseconds -> builtin_interfaces/Time, in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)
