"""/diagnostics: every node's health as ``diagnostic_msgs/DiagnosticArray``, at 1 Hz.

One status per node (docs/interfaces.md "/diagnostics"): name ``<node name>: <role>``
(the role is the node class's :attr:`~piezo_openloop.nodes.common.PiezoNode.diagnostic_role`),
``hardware_id`` the node's namespace, a level (OK / WARN / ERROR, by the thresholds
below and in each node's ``diagnostic_status``), a one-line message and key/value pairs
(strings; SI units in the key names).  The topic is the absolute ``/diagnostics`` (the
ROS convention: rqt_robot_monitor and diagnostic_aggregator read it there), with the
default QoS (reliable, volatile, depth 10).  The timer runs on the steady clock.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

DIAGNOSTICS_TOPIC = "/diagnostics"
#: seconds between two DiagnosticArray messages of a node
PERIOD_S = 1.0
#: the levels as ints (rclpy's DiagnosticStatus.OK etc. are ``bytes``, the msg's ``byte``)
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
#: the driver WARNs when more than this share of its samples were clamped to the voltage
#: range: none, as ``run`` warns ("at driver limits") when the share is not zero
AT_LIMITS_WARN = 0.0
#: the generator (realtime pacing): WARN once the chain's output lags real time by more
#: than this share of ``max_lag_s`` (at ``max_lag_s`` the run stops: ERROR)
LAG_WARN_SHARE = 0.5


@dataclass
class Health:
    """What a node says about itself: a level, why (one line), and its values."""

    level: int = OK
    reasons: list[str] = field(default_factory=list)
    values: dict[str, object] = field(default_factory=dict)

    def raise_to(self, level: int, reason: str) -> None:
        """At least ``level``, saying ``reason``."""
        self.level = max(self.level, level)
        self.reasons.append(reason)

    def update(self, values: Mapping[str, object]) -> None:
        self.values.update(values)

    @property
    def message(self) -> str:
        return "; ".join(self.reasons) if self.reasons else "ok"


def status_of(node: Node, role: str, health: Health) -> DiagnosticStatus:
    """The node's DiagnosticStatus (module docstring)."""
    status = DiagnosticStatus()
    status.level = bytes([health.level])
    status.name = f"{node.get_name()}: {role}"
    status.hardware_id = node.get_namespace()
    status.message = health.message
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in health.values.items()]
    return status


def _text(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class NodeDiagnostics:
    """Publishes ``collect()`` of ``node`` on /diagnostics every :data:`PERIOD_S`."""

    def __init__(self, node: Node, role: str, collect: Callable[[], Health]) -> None:
        self.node = node
        self.role = role
        self.collect = collect
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.timer = node.create_timer(
            PERIOD_S, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def publish(self) -> None:
        """One DiagnosticArray with the node's status, stamped with the ROS clock."""
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [status_of(self.node, self.role, self.collect())]
        self.pub.publish(msg)


def level_of(status: DiagnosticStatus) -> int:
    """The level of a received status as an int (rclpy gives ``bytes`` of length 1)."""
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def input_health(node: Node) -> Health:
    """What every node of the package says about its inputs: ERROR while the
    foreign-publisher guard refuses an input (nodes/input_guard.py), WARN once a
    publisher offered an incompatible QoS (its samples are not received).
    ``input_publishers``: the publishers the node sees on its first input (its view of
    the graph: a stage fed by nothing shows 0)."""
    health = Health()
    count = getattr(node, "input_publishers", lambda: None)()
    if count is not None:
        health.update({"input_publishers": count})
    guard = getattr(node, "guard", None)
    qos = getattr(node, "qos_incompatible", 0)
    if guard is not None:
        health.update(
            {
                "foreign_publishers": guard.summary(),
                "refused_messages": guard.refused_messages,
                "guard": "on" if guard.enabled else "off (upstream_node *)",
            }
        )
        if guard.refused:
            health.raise_to(ERROR, f"input refused, foreign publisher(s): {guard.summary()}")
    health.update({"qos_incompatible_events": qos})
    if qos:
        health.raise_to(WARN, f"{qos} incompatible QoS event(s) on an input (input_qos)")
    return health


def behind_real_time_s(node: Node, stamp_ns: int) -> float | str:
    """System time now minus ``stamp_ns``, in s: how far a node's newest sample is behind
    real time in a realtime run, whose stamps are the samples' due times (t_start +
    k / fs); "-" before the first sample.  In lockstep pacing, or with a fixed
    ``t_start_ns``, the stamps are not real time and the value says nothing."""
    if stamp_ns < 0:
        return "-"
    return (node.get_clock().now().nanoseconds - stamp_ns) * 1e-9


def driver_health(driver, health: Health) -> Health:
    """The actuator driver's status (docs/interfaces.md "/diagnostics"), on top of the
    inputs' ``health``: its state, watchdog and guard trips, the share of samples at the
    voltage limits."""
    counters = [d.counters() for d in driver.drivers]
    states = sorted({d.state for d in driver.drivers})
    samples = driver.samples
    at_limits = max(c["range"] for c in counters) / samples if samples else 0.0
    trips = max(c["watchdog_trips"] for c in counters)
    guard_trips = sum(c["guard_trips"] for c in counters)
    rejected = sum(c["rejected"] for c in counters)
    state = ",".join(states)
    if driver.foreign_refused:
        state = f"{state} (input refused)"
    elif driver.end_timer is not None:
        state = f"{state} (end-of-run ramp)"
    health.update(
        {
            "state": state,
            "samples": samples,
            "watchdog_trips": trips,
            "mid_run_watchdog_trips": len(driver.mid_run_trips),
            "guard_trips": guard_trips,
            "at_limits_share": at_limits,
            "rejected_commands": rejected,
            "late_commands_dropped": driver.late_count,
            "output_v": ",".join(f"{d.v_out:g}" for d in driver.drivers),
        }
    )
    if driver.mid_run_trips:
        health.raise_to(ERROR, "watchdog tripped in the middle of the run")
    elif trips:
        health.raise_to(WARN, f"watchdog tripped ({trips}x): ramped to the safe state")
    if guard_trips:
        health.raise_to(WARN, f"frequency/amplitude guard tripped {guard_trips}x")
    if rejected:
        health.raise_to(WARN, f"{rejected} non-finite command(s) rejected")
    if at_limits > AT_LIMITS_WARN:
        health.raise_to(WARN, f"{at_limits:.3g} of the samples clamped to the voltage limits")
    return health


def stream_health(
    node: Node, health: Health, last_stamp: int, dropped: int = 0, malformed: int = 0
) -> Health:
    """A sample-stream node's status on top of its inputs' ``health``: the newest sample
    and how far behind real time it is (:func:`behind_real_time_s`), the samples dropped
    out of stamp order and the malformed messages; WARN once any was dropped."""
    health.update(
        {
            "last_stamp_ns": last_stamp,
            "behind_real_time_s": behind_real_time_s(node, last_stamp),
            "dropped_out_of_order": dropped,
            "malformed_messages": malformed,
            "stream": "open" if getattr(node, "stream_open", False) else "closed",
        }
    )
    if dropped or malformed:
        health.raise_to(WARN, f"dropped: {dropped} out of order, {malformed} malformed")
    return health


def generator_health(gen, health: Health) -> Health:
    """The reference generator's status on top of its inputs' ``health``: the run's
    state and progress; in realtime pacing the lag of the chain's output (displacement)
    behind real time, WARN above :data:`LAG_WARN_SHARE` of ``max_lag_s``, ERROR once
    the bound stopped the run."""
    p = gen.params
    if not gen.started:
        state = "waiting for the graph"
    elif gen.ending is not None:
        state = "stopping early"
    elif gen.published >= gen.n:
        state = "all published, waiting for the chain"
    else:
        state = "publishing"
    health.update(
        {
            "state": state,
            "pacing": p["pacing"],
            "samples": gen.n,
            "published": gen.published,
            "returned": gen.returned,
            "max_lag_s": p["max_lag_s"],
        }
    )
    if gen.stopped_for_lag:
        health.raise_to(ERROR, f"run stopped: {gen.stopped_for_lag}")
    if not gen.started or gen.lockstep or gen.returned >= gen.n:
        return health
    lag_s = max(gen.lag_behind_real_time_s(), 0.0)
    health.update({"chain_lag_s": lag_s})
    if gen.lag is not None:
        slowest, behind = gen.lag.slowest(gen.last_stamp(), gen.last_returned_ns)
        health.update({"slowest_node": slowest, "slowest_node_behind_s": behind})
    bound = p["max_lag_s"]
    if bound > 0.0 and lag_s > LAG_WARN_SHARE * bound and not gen.stopped_for_lag:
        health.raise_to(WARN, f"the chain's output is {lag_s:.2f} s behind real time")
    return health
