"""reference_generator: publishes the scenario's reference samples on ``reference``.

Pacing ``realtime``: samples are published on a timer at the sample rate (a late timer
catches up, so the average rate is exact).  Pacing ``lockstep``: at most ``window``
samples are in flight; the next ones go out only as ``displacement`` samples come back,
so long experiments run faster than real time without losing a sample.  Stamps are
t_start + k / fs exactly.  The node exits (status 0) once every sample has come back as
displacement (status 1 if some did not within ``completion_timeout_s``).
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
        self.done_at: float | None = None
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
        self.t0_ns = self.params["t_start_ns"] or self.get_clock().now().nanoseconds
        self.started = True
        self._wall0 = time.monotonic()
        if self.lockstep:
            self.publish_upto(min(self.n, self.window))
        else:
            self.timer = self.create_timer(self.per_message / self.fs, self.on_timer)
        self.watch = self.create_timer(0.1, self.check_done)

    def publish_upto(self, k_end: int, whole_blocks: bool = False) -> None:
        """Publish samples up to ``k_end`` in messages of ``samples_per_message`` B (the
        last message of the run may be shorter); ``whole_blocks``: only messages whose
        last sample is below ``k_end`` (realtime: a message goes out when its last
        sample is due), else up to the message holding sample ``k_end - 1`` (lockstep)."""
        b, n, nch = self.per_message, self.n, len(self.channels)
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
        if self.lockstep:
            self.publish_upto(self.returned + self.window)

    def check_done(self) -> None:
        if self.published < self.n:
            return
        if not self.params["wait_for_displacement"] or self.returned >= self.n:
            self.get_logger().info(f"done: {self.published} published, {self.returned} returned")
            self.watch.cancel()  # in one process with the recorder, the spin goes on a while
            raise StopNode(0)
        if self.done_at is None:
            self.done_at = time.monotonic()
        elif time.monotonic() - self.done_at > self.params["completion_timeout_s"]:
            self.get_logger().error(
                f"incomplete: {self.n - self.returned} of {self.n} samples never came back"
            )
            self.watch.cancel()
            raise StopNode(1)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(ReferenceGenerator, args))


if __name__ == "__main__":
    main()
