"""reference_generator: publishes the scenario's reference samples on ``reference``.

Start: the first sample goes out only once every node of the graph (parameter ``graph``,
the registry's) is up and every signal of the chain has its publisher and subscribers
and the actuator driver is ``active`` (a managed node: its ``get_state`` service)
(:func:`piezo_openloop.nodes.graph_watch.missing_from_graph`), then ``settle_s``; after
``start_timeout_s`` it gives up naming what is missing (status 1).  With
``wait_for_subscribers: 0`` it starts at once, alone.  The completion clock starts with
the first sample.
Pacing ``realtime``: samples are published on a timer at the sample rate (a late timer
catches up, so the average rate is exact); when ``displacement`` lags real time by more
than ``max_lag_s`` the run stops with one line (how far behind, which node is slowest),
status 1.  Pacing ``lockstep``: at most ``window`` samples are in flight; the next ones
go out only as ``displacement`` samples come back, so long experiments run faster than
real time without losing a sample.  Stamps are t_start + k / fs exactly.  The scenario is
generated as it streams (:class:`piezo_openloop.core.stream.ReferenceStream`): memory
does not grow with the duration.
End: after the last sample (or when stopped early) the end-of-stream goes down the chain
(docs/interfaces.md "End of stream"); the node exits (status 0) once it has come back on
``displacement`` after every sample (with a lab's sensor, which does not forward it:
once every sample came back).  Before the first sample it refuses to start (status 3,
naming them) when a run topic has more than one publisher: another graph on the same
domain.  Status 1, with an error message, if no displacement came back for
``completion_timeout_s`` (also in lockstep, where the window then never advances), and
when stopped by a signal (SIGINT, SIGTERM, SIGHUP) after its first sample and before
every sample came back: it then stops publishing, sends the end-of-stream and waits
(at most ``END_DRAIN_S``) until it came back, so every sample in flight is recorded.
"""

from __future__ import annotations

import time

import numpy as np

from piezo_openloop.core.reference import stamp_offsets_ns
from piezo_openloop.core.stream import ReferenceStream
from piezo_openloop.nodes.blocks import SampleBlock, SamplePublisher, subscribe_samples
from piezo_openloop.nodes.common import END_DRAIN_S, SAMPLE_QOS, PiezoNode, StopNode, run_node
from piezo_openloop.nodes.diagnostics import Health, generator_health
from piezo_openloop.nodes.graph_watch import PLANT, ChainLag, DriverState, missing_from_graph
from piezo_openloop.nodes.input_guard import NAME_WAIT_S, UNKNOWN_NODE
from piezo_openloop.params.schema import subtree
from piezo_openloop.signals import SIGNALS


class ReferenceGenerator(PiezoNode):
    def __init__(self, node_name: str = "reference_generator") -> None:
        super().__init__(node_name)
        p = self.params
        self.fs = p["sample_rate_hz"]
        scenario = subtree(p, "scenario")
        self.stream = ReferenceStream(scenario, self.fs)
        self.n = self.stream.n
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
            self,
            "displacement",
            self.per_message,
            self.on_displacement,
            SAMPLE_QOS,
            on_end=self.on_end_back,
        )
        self.end_sent = False  # the end-of-stream went out
        self.end_back = False  # and came back on displacement
        self.end_forwarded = True  # the displacement publisher forwards it (our plant)
        self.ending: tuple[int, float] | None = None  # stopping early: (status, deadline)
        self.last_returned_ns = -1
        self.lag = (
            ChainLag(self, p["graph"], self.per_message)
            if not self.lockstep and p["max_lag_s"] > 0.0
            else None
        )
        self._matched_at: float | None = None
        self.stopped_for_lag = ""  # why check_lag stopped the run
        self._created = time.monotonic()
        self._not_before = self._created + p["start_delay_s"]
        self.driver_state: DriverState | None = None  # asked while waiting to start
        self.wait_timer = self.create_timer(0.05, self.try_start)
        self.get_logger().info(
            f"{scenario.get('type', 'step')} scenario: {self.n} samples at {self.fs:g} Hz, "
            f"{p['pacing']} pacing"
        )

    diagnostic_role = "reference"

    def diagnostic_status(self) -> Health:
        """The run's progress and, in realtime pacing, how far the chain's output
        (displacement) lags real time (docs/interfaces.md "/diagnostics")."""
        return generator_health(self, super().diagnostic_status())

    def lag_behind_real_time_s(self) -> float:
        """Realtime pacing: how far the displacement that came back lags real time (s),
        as the ``max_lag_s`` bound measures it (:meth:`check_lag`); once stopping, of
        the samples published (what is still in flight)."""
        due = min(int((time.monotonic() - self._wall0) * self.fs), self.n, self.n_stop)
        return (due - self.returned - self.per_message) / self.fs

    def try_start(self) -> None:
        now = time.monotonic()
        if now < self._not_before:
            return
        wanted = self.params["wait_for_subscribers"]
        if wanted and self.driver_state is None:
            self.driver_state = DriverState(self)
        missing = (
            missing_from_graph(self, self.params["graph"], self.driver_state) if wanted else []
        )
        if self.pub.get_subscription_count() < wanted:
            missing.append(
                f"{self.pub.pub.topic_name} has {self.pub.get_subscription_count()} of "
                f"{wanted} subscriber(s) matched"
            )
        if missing:
            self._matched_at = None
            waited = now - self._created
            if waited > self.params["start_timeout_s"]:
                self.wait_timer.cancel()
                self.get_logger().error(
                    f"not started: after {waited:.0f} s (start_timeout_s) the "
                    f"{self.params['graph']} graph is incomplete: {'; '.join(missing)}"
                )
                raise StopNode(1)
            return
        if self._matched_at is None:
            self._matched_at = now
        if now - self._matched_at < self.params["settle_s"]:
            return
        self.wait_timer.cancel()
        if self.driver_state is not None:
            self.driver_state.destroy(self)
            self.driver_state = None
        self.refuse_foreign("refusing to start")
        publishers = self.get_publishers_info_by_topic(self.resolve_topic_name("displacement"))
        self.end_forwarded = any(i.node_name == PLANT for i in publishers)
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
            if self.started:  # the end-of-stream lets the chain stop without waiting
                self.n_stop = min(self.published, self.n)
                self.send_end()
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
        column = self.stream.take(start, stop)[:, None]
        offsets = stamp_offsets_ns(stop - start, self.fs, first=start)
        self.pub.publish(
            self.t0_ns + offsets, self.channels, {"position": np.repeat(column, nch, axis=1)}
        )
        self.published = stop
        if stop >= self.n:
            self.send_end()

    def last_stamp(self) -> int:
        """The stamp of the last sample published (-1: none)."""
        if not self.published:
            return -1
        return self.t0_ns + int(stamp_offsets_ns(1, self.fs, first=self.published - 1)[0])

    def send_end(self) -> None:
        """The end-of-stream after the last sample published (once)."""
        if not self.end_sent:
            self.end_sent = True
            self.pub.publish_end(self.last_stamp(), self.channels)

    def on_end_back(self, stamp: int) -> None:
        if self.end_sent:
            self.end_back = True
            self.progress_at = time.monotonic()

    def stop_early(self, status: int) -> None:
        """Publish nothing more, send the end-of-stream; :meth:`check_done` ends the node
        with ``status`` once it came back (or after :data:`END_DRAIN_S`)."""
        self.n_stop = min(self.published, self.n)
        timer = getattr(self, "timer", None)
        if timer is not None:
            timer.cancel()
        self.send_end()
        bound = self.params["max_lag_s"] + END_DRAIN_S
        self.ending = (status, time.monotonic() + bound)

    def check_lag(self) -> None:
        """Realtime: stop the run (status 1, one line) when displacement lags real time
        by more than ``max_lag_s``."""
        bound = self.params["max_lag_s"]
        lag_s = self.lag_behind_real_time_s()
        if self.lag is None or lag_s <= bound or self.returned >= self.n:
            return
        slowest, behind = self.lag.slowest(self.last_stamp(), self.last_returned_ns)
        self.stopped_for_lag = f"{lag_s:.2f} s behind real time, slowest node {slowest}"
        self.get_logger().error(
            f"stopping the run: displacement is {lag_s:.2f} s behind real time (max_lag_s "
            f"{bound:g} s; {self.returned} of {self.n} samples back, {self.published} "
            f"published); slowest node: {slowest} ({behind:.2f} s behind its input)"
        )
        self.stop_early(1)

    def on_timer(self) -> None:
        due = int((time.monotonic() - self._wall0) * self.fs) + 1
        self.publish_upto(due, whole_blocks=True)
        if self.published >= self.n:
            self.timer.cancel()

    def on_displacement(self, block: SampleBlock) -> None:
        if not self.started:
            return
        self.returned += len(block)
        self.last_returned_ns = int(block.stamps[-1])
        self.progress_at = time.monotonic()
        if self.lockstep and self.ending is None:
            self.publish_upto(self.returned + self.window)

    def finished(self) -> bool:
        """Every sample published and back (with our plant: the end-of-stream too)."""
        if self.published < self.n:
            return False
        if not self.params["wait_for_displacement"]:
            return True
        return self.returned >= self.n and (self.end_back or not self.end_forwarded)

    def check_done(self) -> None:
        if self.ending is not None:
            status, deadline = self.ending
            if self.end_back or not self.end_forwarded or time.monotonic() > deadline:
                self.watch.cancel()
                raise StopNode(status)
            return
        if not self.lockstep:
            self.check_lag()
            if self.ending is not None:
                return
        waiting = self.params["wait_for_displacement"]
        if self.finished():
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

    def begin_stop(self) -> None:
        """A stop signal: publish nothing more; after the first sample, send the
        end-of-stream (the drain then waits until it came back)."""
        self.n_stop = min(self.published, self.n)
        for timer in (getattr(self, name, None) for name in ("timer", "wait_timer")):
            if timer is not None:
                timer.cancel()
        if self.started:
            self.send_end()

    def awaiting_end(self) -> bool:
        """Stopping: until the end-of-stream came back (when anything will send it)."""
        return (
            self.end_sent
            and self.end_forwarded
            and not self.end_back
            and self.params["wait_for_displacement"]
            and self.pub.get_subscription_count() > 0
        )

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
        complete = complete and self.ending is None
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
