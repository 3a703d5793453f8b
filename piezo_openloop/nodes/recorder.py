"""recorder: writes every topic of the run to a rosbag2 bag (mcap default, or sqlite3).

Subscriptions are raw (serialized CDR bytes, no decode on the hot path) and go straight
into the bag through :class:`piezo_openloop.io.BagRecorder`.  With ``input_qos: adapt``
(the default) each topic is subscribed once its publishers are discovered, with the QoS
that takes all their offers (:mod:`piezo_openloop.nodes.recorder_qos`, as ``ros2 bag
record``); set to another value, the subscriptions are the other nodes' (``subscribe``).
Either way each topic's ``offered_qos_profiles`` (what its publishers offered) goes into
the bag's metadata.  One run-information
record (``RunInfo`` of piezo_openloop_interfaces: configuration snapshot, package version, stage
settings, start time) is written when the first reference sample arrives, so a bag says
how it was made.  The end-of-stream messages (docs/interfaces.md "End of stream") hold
no sample and are not written; on SIGINT/SIGTERM the recorder keeps recording until the
end-of-stream has come on every sample topic that carried samples (at most
``END_DRAIN_S``), drains what is still in flight and finalizes the bag before it exits.
"""

from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path

from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import Temperature
from std_msgs.msg import String

from piezo_openloop.io import BagRecorder
from piezo_openloop.io.blocks import decode_block
from piezo_openloop.nodes.bag_qos import offer_of
from piezo_openloop.nodes.blocks import header_of, is_end_of_stream, message_type
from piezo_openloop.nodes.common import (
    EVENT_QOS,
    SAMPLE_QOS,
    NodeLoop,
    PiezoNode,
    run_node,
    stamp_ns,
)
from piezo_openloop.nodes.diagnostics import Health, behind_real_time_s
from piezo_openloop.nodes.run_info import run_info_publisher
from piezo_openloop.params.files import ParamsError, parse_params
from piezo_openloop.registry import EVENT_MSGTYPE, STAGES, event_topics
from piezo_openloop.signals import (
    JOINT_STATE_MSGTYPE,
    JOINT_TRAJECTORY_MSGTYPE,
    TEMPERATURE_MSGTYPE,
)


def default_bag_path() -> str:
    return str(Path("bags") / datetime.now().strftime("run_%Y%m%d_%H%M%S"))


class Recorder(PiezoNode):
    def __init__(self, node_name: str = "recorder") -> None:
        super().__init__(node_name)
        p = self.params
        self.bag_path = p["bag_path"] or default_bag_path()
        # what is on the wire: JointState per sample, or JointTrajectory blocks (B > 1)
        self.per_message = p["samples_per_message"]
        sample_msgtype = JOINT_STATE_MSGTYPE if self.per_message == 1 else JOINT_TRAJECTORY_MSGTYPE
        topics = {}
        for rel in p["topics"]:
            full = self.resolve_topic_name(rel)
            topics[full] = TEMPERATURE_MSGTYPE if rel == "temperature" else sample_msgtype
        for rel, msgtype in event_topics().items():  # the nodes' events (watchdog trips)
            topics[self.resolve_topic_name(rel)] = msgtype
        self.bag = BagRecorder(
            self.bag_path,
            storage=p["storage"],
            topics=topics,
            run_info_topic=self.resolve_topic_name("run_info"),  # <namespace>/run_info
            deferred=True,  # each topic registered with its publishers' offers
        ).open()
        self.received = 0
        self.counts: dict[str, int] = {}  # messages written per topic
        self.last_raw: dict[str, bytes] = {}  # the newest message per topic
        self.open_topics: set[str] = set()  # sample topics with samples and no end yet
        self.carried: set[str] = set()  # sample topics that carried samples
        self.ended: set[str] = set()  # sample topics whose end-of-stream came
        self.sample_topics: list[str] = []
        self.run_info_written = False
        self.graph_params = None  # without a snapshot: asked from the start (nodes/graph_params.py)
        if not p["config_snapshot"]:
            from piezo_openloop.nodes.graph_params import GraphParameters

            self.graph_params = GraphParameters(self)
            self.info_timer = self.create_timer(0.1, self._poll_graph_params)
        # <namespace>/run_info where piezo_openloop_interfaces is built (nodes/run_info.py)
        self.publish_run_info = run_info_publisher(self)  # None: into the bag only
        self.subs = []
        wanted = {}
        for full, msgtype in topics.items():
            if msgtype == EVENT_MSGTYPE:
                wanted[full] = (String, self._writer_for(full, False), EVENT_QOS.depth)
            elif msgtype == TEMPERATURE_MSGTYPE:
                wanted[full] = (Temperature, self._writer_for(full, False), SAMPLE_QOS.depth)
            else:
                writer = self._sample_writer_for(full, full.endswith("/reference"))
                self.sample_topics.append(full)
                wanted[full] = (message_type(self.per_message), writer, SAMPLE_QOS.depth)
        if p["input_qos"] == "adapt":
            from piezo_openloop.nodes.recorder_qos import OfferFollower

            self.follower = OfferFollower(self, wanted, self.bag.connect)
        else:  # as the other nodes subscribe; the offers are looked up at the first message
            for full, (cls, writer, _) in wanted.items():
                if cls is String:
                    sub = self.create_subscription(cls, full, writer, EVENT_QOS, raw=True)
                else:
                    sub = self.subscribe(cls, full, writer, raw=True)
                self.subs.append(sub)
        # on disk every FLUSH_PERIOD_S: a SIGKILL loses at most that (then reindex)
        self.flush_timer = self.create_timer(
            BagRecorder.FLUSH_PERIOD_S,
            self.bag.flush,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self.get_logger().info(f"recording {len(topics)} topics to {self.bag_path}")

    diagnostic_role = "recorder"

    def diagnostic_status(self) -> Health:
        """Inputs (common: refused inputs, QoS mismatches), messages written per topic,
        how far behind real time the newest reference is (docs/interfaces.md
        "/diagnostics")."""
        health = super().diagnostic_status()
        last = self.last_raw.get(self.resolve_topic_name("reference"))
        stamp = header_of(last)[0] if last is not None else -1  # the message's header
        health.update(
            {
                "bag": self.bag_path,
                "messages_written": self.received,
                **{f"messages {t}": n for t, n in sorted(self.counts.items())},
                "reference_behind_real_time_s": behind_real_time_s(self, stamp),
                "topics_open": len(self.open_topics),
            }
        )
        return health

    def _writer_for(self, topic: str, is_reference: bool):
        write = self.bag.write_raw
        bag, registered = self.bag, self.bag.connected
        counts, last_raw = self.counts, self.last_raw
        counts.setdefault(topic, 0)

        def on_raw(data: bytes) -> None:
            if is_reference and not self.run_info_written:
                self.write_run_info(data)
            if topic not in registered:  # input_qos set: the offers of now
                infos = self.get_publishers_info_by_topic(topic)
                bag.connect(topic, [offer_of(i.qos_profile) for i in infos])
            write(topic, data, time.time_ns())
            self.received += 1
            counts[topic] += 1
            last_raw[topic] = data

        return on_raw

    def _sample_writer_for(self, topic: str, is_reference: bool):
        """A sample topic's writer: the end-of-stream closes the topic, unwritten."""
        write = self._writer_for(topic, is_reference)
        open_topics, carried, ended = self.open_topics, self.carried, self.ended

        def on_raw(data: bytes) -> None:
            if is_end_of_stream(data):
                open_topics.discard(topic)
                ended.add(topic)
                return
            open_topics.add(topic)
            carried.add(topic)
            write(data)

        return on_raw

    def on_foreign_input(self, topic: str, publishers: list[str]) -> None:
        """A refused topic is recorded no further: a stop does not wait for its end."""
        self.open_topics.discard(topic)
        self.ended.add(topic)

    @property
    def messages_in(self) -> int:
        """The stop's drain goes on while messages arrive: every message written."""
        return self.received

    @messages_in.setter
    def messages_in(self, value: int) -> None:  # PiezoNode.subscribe counts; received does
        pass

    def awaiting_end(self) -> bool:
        """A stop waits until every sample topic that carried samples has ended and,
        once the run has begun, every other sample topic with a publisher too (its
        node may not have published the run's samples yet: at load the end of
        creep_compensated_reference came before hysteresis_inverse's first sample)."""
        if self.open_topics:
            return True
        if not self.carried:
            return False
        waiting = (t for t in self.sample_topics if t not in self.ended)
        return any(self.count_publishers(t) > 0 for t in waiting)

    def on_stop(self, loop: NodeLoop, quiet_s: float = 0.5) -> None:
        """Drain: keep taking samples until nothing new has arrived for ``quiet_s``; then
        the RunInfo record if it still waits for the graph's parameters."""
        last, quiet_since = self.received, time.monotonic()
        while time.monotonic() - quiet_since < quiet_s:
            loop.spin_once(timeout_sec=0.05)
            if self.received != last:
                last, quiet_since = self.received, time.monotonic()
        self._poll_graph_params(final=True)

    def destroy_node(self) -> None:
        """Finalize the bag (also after an error), then destroy the node."""
        bag = getattr(self, "bag", None)  # None if __init__ failed before opening it
        if bag is not None:
            bag.close()
            self.get_logger().info(f"bag {self.bag_path} finalized: {bag.message_counts}")
        super().destroy_node()

    def write_run_info(self, first_reference: bytes) -> None:
        """The RunInfo record, at the first reference sample: with ``config_snapshot``
        (``run``, the launch file) at once; without one (``ros2 run``) once every node of
        the graph told its parameters over its parameter services (at most 5 s; what
        answered by the stop otherwise)."""
        self.run_info_written = True
        if self.per_message == 1:
            from rclpy.serialization import deserialize_message
            from sensor_msgs.msg import JointState

            start_ns = stamp_ns(deserialize_message(first_reference, JointState).header.stamp)
        else:
            start_ns = int(decode_block(first_reference)[0][0])
        p = self.params
        if p["config_snapshot"]:
            self._write_info(start_ns, p["config_snapshot"], p["scenario_name"], p["plant_preset"])
            return
        self.info_start_ns = start_ns
        self.graph_params.start_deadline()
        self._poll_graph_params()

    def _poll_graph_params(self, final: bool = False) -> None:
        gp = self.graph_params
        if gp is None:
            return
        gp.poll()
        if not self.run_info_written:  # no reference sample yet: only ask
            return
        if not (gp.done or final):
            return
        self.info_timer.cancel()
        self.graph_params = None
        from piezo_openloop.graph.runconfig import run_params_yaml

        run = gp.snapshot()
        run["recorder"] = dict(self.params, config_snapshot="")
        gen = run.get("reference_generator", {})
        scenario = self.params["scenario_name"] or str(gen.get("scenario.type", ""))
        plant = self.params["plant_preset"] or str(run.get("plant_simulator", {}).get("preset", ""))
        self._write_info(self.info_start_ns, run_params_yaml(run), scenario, plant)

    def _write_info(self, start_ns: int, config_yaml: str, scenario: str, plant: str) -> None:
        enabled = []
        if config_yaml:
            try:
                enabled = [
                    bool(parse_params(config_yaml, s, "config_snapshot").get("enabled", True))
                    for s in STAGES
                ]
            except ParamsError as exc:
                self.get_logger().warning(f"config_snapshot: {exc}")
        p = self.params
        info = self.bag.write_run_info(
            start_time_ns=start_ns,
            config_yaml=config_yaml,
            scenario=scenario,
            stage_names=list(STAGES) if enabled else [],
            stage_enabled=enabled,
            plant_preset=plant,
            channel_names=list(p["channels"]),
            sample_rate_hz=p["sample_rate_hz"],
        )
        if self.publish_run_info is not None:
            self.publish_run_info(info)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(Recorder, args))


if __name__ == "__main__":
    main()
