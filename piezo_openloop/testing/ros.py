"""rclpy in the test process (the ``ros_probe`` fixture): a node on a background
executor thread, publishers and readers for the signals of the signal table
(:mod:`piezo_openloop.signals`) in the package's QoS and wire form
(:mod:`piezo_openloop.nodes.blocks`: JointState per sample for B = 1, JointTrajectory
blocks for B > 1, the end-of-stream message).  Import after ``ros_env`` (rclpy reads
the environment at init)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from piezo_openloop.nodes.blocks import SampleBlock, SamplePublisher, subscribe_samples
from piezo_openloop.nodes.common import SAMPLE_QOS
from piezo_openloop.signals import SIGNAL_FIELDS, SIGNALS


@contextmanager
def ros_context(
    name: str, namespace: str = "/test"
) -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """An rclpy context of its own with one node ``namespace/name`` and an executor
    (not spinning: the caller spins it); everything destroyed on exit."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, namespace=namespace, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _field(signal: str) -> str:
    if signal not in SIGNALS:
        raise ValueError(f"{signal!r} is not a signal: one of {list(SIGNALS)}")
    if signal == "temperature":
        raise ValueError("temperature (sensor_msgs/Temperature) has no sample blocks")
    return SIGNAL_FIELDS[signal][1]


class SignalReader:
    """Every sample of one signal, as it arrives: ``stamps`` (int64 ns), ``values``
    ((n, channels) in the signal's unit), ``end_stamp`` of the end-of-stream message
    (None before it)."""

    def __init__(self, field: str) -> None:
        self.field = field
        self._lock = threading.Lock()
        self._stamps: list[np.ndarray] = []
        self._values: list[np.ndarray] = []
        self.names: list[str] = []
        self.end_stamp: int | None = None

    def on_block(self, block: SampleBlock) -> None:
        with self._lock:
            self.names = list(block.names)
            self._stamps.append(np.asarray(block.stamps, dtype=np.int64))
            self._values.append(np.asarray(block.values.get(self.field, np.zeros((len(block), 0)))))

    def on_end(self, stamp: int) -> None:
        self.end_stamp = stamp

    @property
    def stamps(self) -> np.ndarray:
        with self._lock:
            return np.concatenate(self._stamps) if self._stamps else np.zeros(0, np.int64)

    @property
    def values(self) -> np.ndarray:
        with self._lock:
            return np.concatenate(self._values) if self._values else np.zeros((0, 0))

    def __len__(self) -> int:
        with self._lock:
            return sum(s.size for s in self._stamps)

    def wait_for(self, predicate: Callable[[SignalReader], bool], timeout_s: float) -> bool:
        """Poll ``predicate(self)`` until true or ``timeout_s`` (s, a hang guard)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(0.05)
        return bool(predicate(self))

    def wait_for_end(self, timeout_s: float) -> bool:
        """Until the end-of-stream message came (True) or ``timeout_s`` (s) passed."""
        return self.wait_for(lambda r: r.end_stamp is not None, timeout_s)


class RosProbe:
    """A node ``/test/<name>`` of the test process, spun on a background thread.
    Use as a context manager (the fixture does)."""

    def __init__(self, name: str, namespace: str = "/test") -> None:
        self.name, self.namespace = name, namespace
        self._ctx: Any = None
        self._thread: threading.Thread | None = None
        self.node: Node
        self.executor: SingleThreadedExecutor

    def __enter__(self) -> RosProbe:
        self._ctx = ros_context(self.name, self.namespace)
        self.node, self.executor = self._ctx.__enter__()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass

    def __exit__(self, *exc: object) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self._ctx.__exit__(*exc)

    def publisher(
        self, signal: str, namespace: str = "/piezo", samples_per_message: int = 1
    ) -> SignalPublisher:
        """Publish samples of ``signal`` on ``namespace/signal`` as the package's nodes
        do (their QoS: reliable, transient local, KEEP_LAST(HISTORY_DEPTH))."""
        return SignalPublisher(self.node, signal, namespace, samples_per_message)

    def reader(
        self, signal: str, namespace: str = "/piezo", samples_per_message: int = 1
    ) -> SignalReader:
        """Collect every sample of ``signal`` on ``namespace/signal`` (the package's QoS:
        nothing lost, also samples published before the reader matched)."""
        reader = SignalReader(_field(signal))
        topic = f"{namespace.rstrip('/')}/{signal}"
        subscribe_samples(
            self.node, topic, samples_per_message, reader.on_block, SAMPLE_QOS, reader.on_end
        )
        return reader

    def subscribe(
        self,
        signal: str,
        callback: Callable[[np.ndarray, list[str], np.ndarray], None],
        namespace: str = "/piezo",
        samples_per_message: int = 1,
        on_end: Callable[[int], None] | None = None,
    ) -> None:
        """``callback(stamps, names, values)`` for each message of ``signal`` (stamps
        int64 ns, values (n, channels) in the signal's unit), ``on_end(stamp)`` for its
        end-of-stream message; on the executor thread (e.g. a stand-in for a lab's
        sensor that answers every drive sample)."""
        field = _field(signal)

        def on_block(block: SampleBlock) -> None:
            callback(block.stamps, list(block.names), block.values[field])

        topic = f"{namespace.rstrip('/')}/{signal}"
        subscribe_samples(self.node, topic, samples_per_message, on_block, SAMPLE_QOS, on_end)


class SignalPublisher:
    """Samples of one signal: :meth:`publish` (stamps ns, values (n, channels) in the
    signal's unit), :meth:`publish_end` (the end-of-stream message)."""

    def __init__(self, node: Node, signal: str, namespace: str, samples_per_message: int) -> None:
        self.field = _field(signal)
        self.topic = f"{namespace.rstrip('/')}/{signal}"
        self._pub = SamplePublisher(node, self.topic, samples_per_message, SAMPLE_QOS)
        self._names: list[str] = []

    def publish(
        self, stamps: Sequence[int] | np.ndarray, names: Sequence[str], values: Any
    ) -> None:
        """Samples at ``stamps`` (ns) of channels ``names``: ``values`` (n, channels)."""
        values = np.asarray(values, dtype=float).reshape(len(stamps), len(names))
        self._names = list(names)
        self._pub.publish(stamps, names, {self.field: values})

    def publish_end(self, stamp: int, names: Sequence[str] | None = None) -> None:
        """The end-of-stream message after the last sample (``stamp`` ns; ``names``
        default: those of the last samples published)."""
        self._pub.publish_end(stamp, self._names if names is None else names)

    def subscription_count(self) -> int:
        return self._pub.get_subscription_count()
