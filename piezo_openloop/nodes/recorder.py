"""recorder: writes every topic of the run to a rosbag2 bag (mcap default, or sqlite3).

Subscriptions are raw (serialized CDR bytes, no decode on the hot path) and go straight
into the bag through :class:`piezo_openloop.io.BagRecorder`.  One run-information
record (``msg_defs/RunInfo.msg``: configuration snapshot, package version, stage
settings, start time) is written when the first reference sample arrives, so a bag says
how it was made.  On SIGINT/SIGTERM the recorder drains what is still in flight and
finalizes the bag before it exits.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState, Temperature

from piezo_openloop.chain import STAGES
from piezo_openloop.io import BagRecorder
from piezo_openloop.io.runinfo import JOINT_STATE_MSGTYPE, TEMPERATURE_MSGTYPE
from piezo_openloop.nodes.common import (
    SAMPLE_QOS,
    PiezoNode,
    StopNode,
    ros_environment_defaults,
    stamp_ns,
)
from piezo_openloop.params import ParamsError, parse_params


def default_bag_path() -> str:
    return str(Path("bags") / datetime.now().strftime("run_%Y%m%d_%H%M%S"))


class Recorder(PiezoNode):
    def __init__(self) -> None:
        super().__init__("recorder")
        p = self.params
        self.bag_path = p["bag_path"] or default_bag_path()
        topics = {}
        for rel in p["topics"]:
            full = self.resolve_topic_name(rel)
            topics[full] = TEMPERATURE_MSGTYPE if rel == "temperature" else JOINT_STATE_MSGTYPE
        self.bag = BagRecorder(self.bag_path, storage=p["storage"], topics=topics).open()
        self.received = 0
        self.run_info_written = False
        self.subs = []
        for full, msgtype in topics.items():
            cls = Temperature if msgtype == TEMPERATURE_MSGTYPE else JointState
            self.subs.append(
                self.create_subscription(
                    cls,
                    full,
                    self._writer_for(full, full.endswith("/reference")),
                    SAMPLE_QOS,
                    raw=True,
                )
            )
        self.get_logger().info(f"recording {len(topics)} topics to {self.bag_path}")

    def _writer_for(self, topic: str, is_reference: bool):
        write = self.bag.write_raw

        def on_raw(data: bytes) -> None:
            if is_reference and not self.run_info_written:
                self.write_run_info(data)
            write(topic, data, time.time_ns())
            self.received += 1

        return on_raw

    def write_run_info(self, first_reference: bytes) -> None:
        from rclpy.serialization import deserialize_message

        p = self.params
        msg = deserialize_message(first_reference, JointState)
        enabled = []
        if p["config_snapshot"]:
            try:
                enabled = [
                    bool(
                        parse_params(p["config_snapshot"], s, "config_snapshot").get(
                            "enabled", True
                        )
                    )
                    for s in STAGES
                ]
            except ParamsError as exc:
                self.get_logger().warning(f"config_snapshot: {exc}")
        self.bag.write_run_info(
            start_time_ns=stamp_ns(msg.header.stamp),
            config_yaml=p["config_snapshot"],
            scenario=p["scenario_name"],
            stage_names=list(STAGES) if enabled else [],
            stage_enabled=enabled,
            plant_preset=p["plant_preset"],
            channel_names=list(p["channels"]),
            sample_rate_hz=p["sample_rate_hz"],
        )
        self.run_info_written = True


class StopFlag:
    """Set by SIGINT/SIGTERM instead of rclpy's handler, so the bag can be drained first."""

    def __init__(self) -> None:
        self.set = False
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, signum, frame) -> None:
        self.set = True


def drain(executor: SingleThreadedExecutor, recorder: Recorder, quiet_s: float = 0.5) -> None:
    """Keep taking samples until nothing new has arrived for ``quiet_s``."""
    last, quiet_since = recorder.received, time.monotonic()
    while time.monotonic() - quiet_since < quiet_s:
        executor.spin_once(timeout_sec=0.05)
        if recorder.received != last:
            last, quiet_since = recorder.received, time.monotonic()


def run_recording(make_others: Callable[[], list[Node]], args: list[str] | None) -> int:
    """Spin a recorder (and the nodes ``make_others`` creates in the same executor) until
    SIGINT/SIGTERM or a node raises StopNode; then drain what is in flight and finalize the
    bag.  Returns the exit status."""
    ros_environment_defaults()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    nodes: list[Node] = []
    recorder = None
    status = 0
    try:
        recorder = Recorder()
        nodes = [recorder, *make_others()]
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        while not stop.set:
            try:
                executor.spin_once(timeout_sec=0.1)
            except StopNode as done:
                status = done.status
                break
        drain(executor, recorder)
    except (ParamsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        if recorder is not None:
            recorder.bag.close()
            recorder.get_logger().info(
                f"bag {recorder.bag_path} finalized: {recorder.bag.message_counts}"
            )
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_recording(list, args))


if __name__ == "__main__":
    main()
