"""The peer of the project's graph: seven plain rclpy processes (benchmarks/bench_peer.py).

A source, five relays doing one numpy operation per block and a sink, over topics
``p0`` .. ``p5`` (JointTrajectory, B samples per message, the project's raw-bytes codec
``piezo_openloop.io.blocks``), no parameters, no registry, no bag:

    source -p0-> relay1 -p1-> ... relay5 -p5-> sink     (and p5 back to the source)

The source paces like ``reference_generator``: ``lockstep`` keeps at most ``window``
samples in flight (the next ones go out as ``p5`` comes back), ``realtime`` publishes a
message every B / fs s on a timer.  It starts once every topic has its publisher and
subscribers (as the generator's start-up wait), then ``settle`` 0.5 s; after the last
sample a message with no points and ``header.frame_id`` "end" goes down the chain.
The sink takes ``p5`` (form ``chain``) or every topic (form ``all``, as the recorder
does; it counts, it does not decode) and writes, as JSON, the samples it received per
topic and the receive times (ns) of the ``p5`` messages.  QoS: ``--qos`` (see :data:`QOS`).

Run by bench_peer.py:  python benchmarks/peer.py ROLE INDEX --form chain --b 100 ...
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import struct
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from piezo_openloop.io.blocks import decode_block, encode_block

RELAYS = 5
TOPICS = [f"p{i}" for i in range(RELAYS + 1)]

#: the QoS profiles the peer can run with: ``keep_all`` is the issue's peer (RELIABLE,
#: KEEP_ALL, VOLATILE); ``transient_local`` is the project's QoS before issue 26
#: (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10000), to price TRANSIENT_LOCAL and the depth
QOS = {
    "keep_all": QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_ALL,
        durability=DurabilityPolicy.VOLATILE,
    ),
    "keep_last": QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=10000,
        durability=DurabilityPolicy.VOLATILE,
    ),
    "transient_local": QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=10000,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    ),
}


END = b"end\0"


def end_message() -> JointTrajectory:
    """The end of the run: no points, ``header.frame_id`` "end"."""
    msg = JointTrajectory()
    msg.header.frame_id = "end"
    return msg


def is_end(raw: bytes) -> bool:
    """Whether CDR bytes are :func:`end_message` (frame_id after the 12-byte stamp)."""
    return raw[12:20] == struct.pack("<I", len(END)) + END


class Peer(Node):
    def __init__(self, a: argparse.Namespace) -> None:
        super().__init__(f"{a.role}{a.index if a.role == 'relay' else ''}", namespace="/peer")
        self.a, self.qos = a, QOS[a.qos]
        self.done = False
        self.names = ["tip"]
        if a.role == "relay":
            self.pub = self.create_publisher(JointTrajectory, TOPICS[a.index], self.qos)
            self.create_subscription(
                JointTrajectory, TOPICS[a.index - 1], self.relay, self.qos, raw=True
            )
        elif a.role == "sink":
            self.counts = {t: 0 for t in self.sink_topics()}
            self.ended: set[str] = set()
            self.first_ns = self.last_ns = 0
            self.times: list[int] = []  # receive times of the p5 messages (ns)
            for t in self.sink_topics():
                self.create_subscription(JointTrajectory, t, self.taker(t), self.qos, raw=True)
        else:
            self.sent = self.back = 0
            self.end_sent = False
            self.pub = self.create_publisher(JointTrajectory, TOPICS[0], self.qos)
            self.create_subscription(JointTrajectory, TOPICS[-1], self.returned, self.qos, raw=True)
            self.matched_at = 0.0
            self.wait = self.create_timer(0.05, self.try_start)

    def sink_topics(self) -> list[str]:
        return TOPICS if self.a.form == "all" else TOPICS[-1:]

    # relay: one numpy operation per block
    def relay(self, raw: bytes) -> None:
        if is_end(raw):
            self.pub.publish(raw)
            self.done = True
            return
        stamps, names, values = decode_block(raw)
        self.pub.publish(encode_block(stamps, names, {"position": values["position"] * 1.001}))

    # sink: count, time the last topic
    def taker(self, topic: str):
        last = topic == TOPICS[-1]

        def take(raw: bytes) -> None:
            if is_end(raw):
                self.ended.add(topic)
                self.done = len(self.ended) == len(self.counts)
                return
            self.counts[topic] += self.a.b  # no decode: the recorder writes the bytes
            if last:
                self.last_ns = time.time_ns()
                self.first_ns = self.first_ns or self.last_ns
                self.times.append(self.last_ns)

        return take

    # source: start-up wait, pacing, end
    def ready(self) -> bool:
        ns = self.get_namespace()
        subscribers = {t: 1 for t in TOPICS}
        subscribers[TOPICS[-1]] = 2  # the sink and the source
        if self.a.form == "all":
            subscribers = {t: n + (t != TOPICS[-1]) for t, n in subscribers.items()}
        for t, n in subscribers.items():
            topic = f"{ns}/{t}"
            if not self.get_publishers_info_by_topic(topic):
                return False
            if len(self.get_subscriptions_info_by_topic(topic)) < n:
                return False
        return True

    def try_start(self) -> None:
        if not self.ready():
            self.matched_at = 0.0
            return
        now = time.monotonic()
        self.matched_at = self.matched_at or now
        if now - self.matched_at < 0.5:
            return
        self.wait.cancel()
        self.t0 = time.monotonic()
        if self.a.pacing == "lockstep":
            self.publish_upto(self.a.window)
        else:
            self.timer = self.create_timer(self.a.b / self.a.fs, self.on_timer)

    def publish_upto(self, k_end: int) -> None:
        b, n = self.a.b, self.a.n
        while self.sent < min(k_end, n):
            k = np.arange(self.sent, min(self.sent + b, n))
            stamps = (k * (1e9 / self.a.fs)).astype(np.int64)
            pos = 30e-6 + 20e-6 * np.sin(2 * np.pi * k / self.a.fs)
            self.pub.publish(encode_block(stamps, self.names, {"position": pos[:, None]}))
            self.sent = int(k[-1]) + 1
        if self.sent >= n and not self.end_sent:
            self.end_sent = True
            self.pub.publish(end_message())

    def on_timer(self) -> None:
        due = int((time.monotonic() - self.t0) * self.a.fs) + 1
        self.publish_upto(due // self.a.b * self.a.b if due < self.a.n else self.a.n)
        if self.sent >= self.a.n:
            self.timer.cancel()

    def returned(self, raw: bytes) -> None:
        if is_end(raw):
            self.done = True
            return
        stamps = decode_block(raw)[0]
        self.back += stamps.size
        if self.a.pacing == "lockstep":
            self.publish_upto(self.back + self.a.window)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", choices=("source", "relay", "sink"))
    ap.add_argument("index", type=int, nargs="?", default=0)
    ap.add_argument("--form", choices=("chain", "all"), default="chain")
    ap.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--qos", choices=tuple(QOS), default="keep_all")
    ap.add_argument("--fs", type=float, default=10000.0)
    ap.add_argument("--b", type=int, default=100)
    ap.add_argument("--n", type=int, default=100000)
    ap.add_argument("--window", type=int, default=1000)
    ap.add_argument("--out", default="", help="sink: the JSON result file")
    a = ap.parse_args()
    rclpy.init()
    node = Peer(a)
    try:
        from rclpy.experimental import EventsExecutor  # as the project's nodes

        executor = EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not node.done:
            # 1 s: with 0.1 s the events executor left ready messages for up to the
            # timeout now and then (gaps of 0.1-0.28 s in a lockstep run at load 15)
            executor.spin_once(timeout_sec=1.0)
        for pub in node.publishers:
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    if a.role == "sink" and a.out:
        with open(a.out, "w") as f:
            json.dump(
                {
                    "counts": node.counts,
                    "first_ns": node.first_ns,
                    "last_ns": node.last_ns,
                    "times_ns": node.times,
                },
                f,
            )
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
