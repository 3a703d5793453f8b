"""reference_generator: publishes the scenario's reference samples on ``reference``.

Pacing ``realtime``: samples are published on a timer at the sample rate (a late timer
catches up, so the average rate is exact).  Pacing ``lockstep``: at most ``window``
samples are in flight; the next ones go out only as ``displacement`` samples come back,
so long experiments run faster than real time without losing a sample.  Stamps are
t_start + k / fs exactly.  The node exits (status 0) once every sample has come back as
displacement.  Before the first sample it refuses to start (status 3, naming them) when
a run topic has more than one publisher: another graph on the same domain.  Status 1,
with an error message, if no displacement came back for
``completion_timeout_s`` (also in lockstep, where the window then never advances), and
when stopped by a signal after its first sample and before every sample came back.
"""

from __future__ import annotations

import time

import numpy as np

from piezo_openloop.core.reference import (
    reference_signal,
    sample_count,
    sample_times,
    stamp_offsets_ns,
)
from piezo_openloop.nodes.blocks import SampleBlock, SamplePublisher, subscribe_samples
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, StopNode, run_node
from piezo_openloop.params.schema import subtree
from piezo_openloop.signals import SIGNALS

#: how rmw names a publisher's node before the node's name has been discovered
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: how long a refusal waits for an unknown foreign node's name (s)
NAME_WAIT_S = 3.0


class ReferenceGenerator(PiezoNode):
    def __init__(self, node_name: str = "reference_generator") -> None:
        super().__init__(node_name)
        p = self.params
        self.fs = p["sample_rate_hz"]
        scenario = subtree(p, "scenario")
        self.n = sample_count(scenario, self.fs)
        self.values = np.asarray(reference_signal(scenario, sample_times(self.n, self.fs)))
        self.offsets_ns = np.asarray(stamp_offsets_ns(self.n, self.fs), dtype=np.int64)
        self.channels = list(p["channels"])
        self.per_message = p["samples_per_message"]
        self.window = p["window"]
        self.lockstep = p["pacing"] == "lockstep"
        self.published = 0
        self.returned = 0
        self.t0_ns = 0
        self.started = False
        self.progress_at = time.monotonic()
        self.n_stop = self.n  # samples to publish at most (less once stopping)
        self.pub = SamplePublisher(self, "reference", self.per_message, SAMPLE_QOS)
        self.sub = subscribe_samples(
            self, "displacement", self.per_message, self.on_displacement, SAMPLE_QOS
        )
        self._matched_at: float | None = None
        self._not_before = time.monotonic() + p["start_delay_s"]
        self.wait_timer = self.create_timer(0.05, self.try_start)
        self.get_logger().info(
            f"{scenario.get('type', 'step')} scenario: {self.n} samples at {self.fs:g} Hz, "
            f"{p['pacing']} pacing"
        )

    def try_start(self) -> None:
        now = time.monotonic()
        if (
            now < self._not_before
            or self.pub.get_subscription_count() < self.params["wait_for_subscribers"]
        ):
            return
        if self._matched_at is None:
            self._matched_at = now
        if now - self._matched_at < self.params["settle_s"]:
            return
        self.wait_timer.cancel()
        self.refuse_foreign("refusing to start")
        self.t0_ns = self.params["t_start_ns"] or self.get_clock().now().nanoseconds
        self.started = True
        self.get_logger().info(f"publishing from t0 = {self.t0_ns} ns")
        self._wall0 = time.monotonic()
        if self.lockstep:
            self.publish_upto(min(self.n, self.window))
        else:
            self.timer = self.create_timer(self.per_message / self.fs, self.on_timer)
        self.progress_at = time.monotonic()
        self.watch = self.create_timer(0.1, self.check_done)
        self.graph_watch = self.create_timer(
            1.0, lambda: self.refuse_foreign("stopping the run, its samples are mixed")
        )

    def refuse_foreign(self, what: str) -> None:
        """StopNode(3), naming them, when a run topic has a publisher this graph did not
        start.  Checked before the first sample and every second of the run (discovery of
        another process can take seconds).  A publisher's node name arrives after its
        endpoint (DDS discovery sends it separately): while a name is still unknown the
        refusal waits for it, up to :data:`NAME_WAIT_S`, so that the message can name it."""
        foreign = self.foreign_publishers()
        deadline = time.monotonic() + NAME_WAIT_S
        while foreign and UNKNOWN_NODE in " ".join(foreign) and time.monotonic() < deadline:
            time.sleep(0.1)  # rmw's discovery thread updates the graph cache meanwhile
            foreign = self.foreign_publishers()
        if foreign:
            self.get_logger().error(
                f"{what}: the run's topics have publishers this graph did not start "
                f"(another graph on this ROS_DOMAIN_ID?): {'; '.join(foreign)}"
            )
            for timer in (getattr(self, "timer", None), getattr(self, "watch", None)):
                if timer is not None:
                    timer.cancel()
            raise StopNode(3)

    def foreign_publishers(self) -> list[str]:
        """Run topics with more publishers than the one node of a graph that publishes
        each (``topic: node, node``): another graph, or a stray publisher, would mix its
        samples into this run."""
        out = []
        for signal in SIGNALS:
            topic = self.resolve_topic_name(signal)
            infos = self.get_publishers_info_by_topic(topic)
            if len(infos) > 1:
                names = ", ".join(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
                out.append(f"{topic}: {len(infos)} publishers ({names})")
        return out

    def publish_upto(self, k_end: int, whole_blocks: bool = False) -> None:
        """Publish samples up to ``k_end`` in messages of ``samples_per_message`` B (the
        last message of the run may be shorter); ``whole_blocks``: only messages whose
        last sample is below ``k_end`` (realtime: a message goes out when its last
        sample is due), else up to the message holding sample ``k_end - 1`` (lockstep)."""
        b, n, nch = self.per_message, min(self.n, self.n_stop), len(self.channels)
        k_end = min(k_end, n)
        start = self.published
        if whole_blocks:
            stop = start + (k_end - start) // b * b if k_end < n else n
        else:
            stop = min(n, start + -(-(k_end - start) // b) * b)
        if stop <= start:
            return
        column = self.values[start:stop, None]
        self.pub.publish(
            self.t0_ns + self.offsets_ns[start:stop],
            self.channels,
            {"position": np.repeat(column, nch, axis=1)},
        )
        self.published = stop

    def on_timer(self) -> None:
        due = int((time.monotonic() - self._wall0) * self.fs) + 1
        self.publish_upto(due, whole_blocks=True)
        if self.published >= self.n:
            self.timer.cancel()

    def on_displacement(self, block: SampleBlock) -> None:
        if not self.started:
            return
        self.returned += len(block)
        self.progress_at = time.monotonic()
        if self.lockstep:
            self.publish_upto(self.returned + self.window)

    def check_done(self) -> None:
        waiting = self.params["wait_for_displacement"]
        if self.published >= self.n and (not waiting or self.returned >= self.n):
            self.get_logger().info(f"done: {self.published} published, {self.returned} returned")
            self.graph_watch.cancel()
            self.watch.cancel()  # in one process with the recorder, the spin goes on a while
            raise StopNode(0)
        # Realtime pacing publishes on its own; lockstep (and the end of any run) waits
        # for displacement: no displacement for completion_timeout_s is a failure.
        if (self.published < self.n and not self.lockstep) or not waiting:
            return
        silent_s = time.monotonic() - self.progress_at
        if silent_s > self.params["completion_timeout_s"]:
            self.get_logger().error(
                f"incomplete: no displacement for {silent_s:.1f} s "
                f"(completion_timeout_s); {self.n - self.returned} of {self.n} samples "
                f"never came back ({self.published} published)"
            )
            self.watch.cancel()
            raise StopNode(1)

    def on_stop(self, loop) -> None:
        """Publish nothing more (in one process with the recorder, its drain spins this
        node's timers too), then flush."""
        self.n_stop = min(self.published, self.n)
        timers = ("timer", "wait_timer", "watch", "graph_watch")
        for timer in (getattr(self, name, None) for name in timers):
            if timer is not None:
                timer.cancel()
        super().on_stop(loop)

    def stop_status(self) -> int:
        """Stopped by a signal after it started and before every sample came back:
        status 1 (stopped while still waiting for its subscribers: 0)."""
        complete = self.published >= self.n and (
            self.returned >= self.n or not self.params["wait_for_displacement"]
        )
        if not self.started:
            self.get_logger().info("stopped before the first sample")
            return 0
        if not complete:
            self.get_logger().error(
                f"stopped before the end: {self.published} of {self.n} samples published, "
                f"{self.returned} returned"
            )
        return 0 if complete else 1


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(ReferenceGenerator, args))


if __name__ == "__main__":
    main()
