"""actuator_driver: the last stage before the hardware, with its safety limits.

Subscribes ``voltage_command`` (effort, V), publishes ``drive_voltage`` (the same
stamps; per-sample JointState, or blocks of ``samples_per_message``).  Whatever arrives
(NaN, inf, bursts, values out of range), the output stays within the read-only hardware
limits ``limits.*`` (voltage range, slew rate, optional frequency/amplitude guard), and
a run starts from rest (``soft_start_s``, docs/models.md s.1 "Soft start"):
:class:`piezo_openloop.core.driver.SafeDriver`, one per channel.  Watchdog: when no
command arrives for ``watchdog_timeout_s`` of wall time, the driver ramps every channel
to ``limits.safe_voltage`` at the slew limit, publishing the ramp with stamps that
continue the sample grid, and then holds (the defined safe state).  The watchdog's
timers run on the steady (monotonic) clock, so ``use_sim_time`` (a ROS clock that only
moves with /clock) cannot stop them.  Every trip is an event on ``driver_event``
(std_msgs/String, JSON ``{"event", "stamp_ns", ...}``, recorded in the bag); a trip in
the middle of a run (commands came again after it) also ends the node with status 4, so
such a run fails loudly instead of mixing the safe ramp into its samples.
End of a run (docs/interfaces.md "End of stream"): the end-of-stream on
``voltage_command`` is the defined end, not a fault: the driver ramps every channel to
``limits.safe_voltage`` at the slew limit, publishing the ramp (one message of B samples
per B sample periods, stamps continuing the grid), logs it at INFO, marks it on
``driver_event`` as ``end_of_run`` and then forwards the end-of-stream on
``drive_voltage``; the watchdog does not trip after it (the driver is safe).
Managed (lifecycle) node (docs/interfaces.md "Actuator driver: lifecycle"):
``configure`` reads and checks the parameters (limits fixed from then on; an invalid one
fails the transition, the reason logged, the node stays unconfigured) and creates the
topics; ``activate`` enables the output (before it, and while inactive, every command is
dropped and nothing is published on ``drive_voltage``); ``deactivate`` ramps every
channel to the safe state at the slew limit (the ramp published at once, stamps
continuing the grid), then the output is silent; ``cleanup`` removes the topics;
``shutdown`` from any state and ``on_error`` leave the drive in the safe state (ramping
first when active).  ``autostart`` (default true) configures and activates at start, as
an unmanaged node; false waits unconfigured for a lifecycle manager.
A foreign publisher on ``voltage_command`` (docs/interfaces.md "Foreign-publisher
guard") is refused: ``foreign_publisher`` on ``driver_event``, the same ramp to the safe
state, then the end-of-stream; the driver stays safe.  Its status on /diagnostics:
nodes/diagnostics.py ``driver_health``.
In a real set-up this node writes to the DAQ; here it feeds the plant simulator.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import String

from piezo_openloop.graph.chain import build_driver
from piezo_openloop.graph.preflight import driver_warnings
from piezo_openloop.nodes.blocks import (
    SampleBlock,
    SamplePublisher,
    check_channels,
    newer_than,
    subscribe_samples,
)
from piezo_openloop.nodes.common import (
    EVENT_QOS,
    FLUSH_TIMEOUT,
    SAMPLE_QOS,
    PiezoNode,
    run_node,
)
from piezo_openloop.nodes.diagnostics import Health, driver_health
from piezo_openloop.params.files import ParamsError
from piezo_openloop.params.schema import ACTUATOR_DRIVER, check_value
from piezo_openloop.registry import DRIVER_EVENT

#: the schema entry of parameter ``autostart`` (read at construction, before configure)
AUTOSTART = next(spec for spec in ACTUATOR_DRIVER if spec.name == "autostart")


class ActuatorDriver(PiezoNode, LifecycleNode):
    def __init__(self, node_name: str = "actuator_driver") -> None:
        super().__init__(node_name, load_parameters=False)  # read at configure
        self.active = False  # the output gate: open only in state "active"
        self.dropped_inactive = 0  # commands that arrived while not active
        self.configure_error: Exception | None = None
        self.drivers: list = []
        self.names: list[str] = []
        self.pub: SamplePublisher | None = None
        self.sub = None
        self.watchdog_timer = None
        self.ramp_timer = None
        self.end_timer = None  # the end-of-run ramp, while it runs
        self.last_stamp = -1
        self.late_count = 0
        self.samples = 0  # commands taken (per channel)
        self.foreign_refused = False  # the guard refused voltage_command: safe for good
        self.last_input_wall = time.monotonic()
        self.tripped_at: int | None = None  # stamp of the last watchdog trip
        self.mid_run_trips: list[int] = []  # trips after which commands came again
        self.end_ramp_samples = 0
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.event_pub = self.create_publisher(String, DRIVER_EVENT, EVENT_QOS)
        given = self.get_parameter("autostart").value if self.has_parameter("autostart") else True
        self.autostart = check_value(AUTOSTART, given)
        if not self.autostart:
            self.get_logger().info(
                "autostart false: unconfigured, waiting for a lifecycle manager "
                f"({self.get_fully_qualified_name()}/change_state)"
            )
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            # one line, exit status 2 (run_nodes)
            raise self.configure_error or ValueError("configure failed (the log says why)")
        self.trigger_activate()

    # ---- lifecycle transitions (rclpy calls them; an exception would be an ERROR) ----

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read and check the parameters (once: fixed from the first successful
        configure on, also across cleanup), build the drivers, create the topics."""
        self.configure_error = None
        try:
            if not self.params:
                self.load_parameters()
            p = self.params
            drivers = [build_driver(p) for _ in p["channels"]]
        except (ParamsError, ValueError, TypeError) as exc:
            self.configure_error = exc
            if not self.autostart:  # with autostart, run_nodes says it and exits 2
                self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        except Exception as exc:  # rclpy would turn it into an ERROR without a word
            self.get_logger().error(f"configure: {type(exc).__name__}: {exc}")
            return TransitionCallbackReturn.ERROR
        self.drivers = drivers
        self.names = list(p["channels"])
        self.period_ns = round(1e9 / p["sample_rate_hz"])
        self.timeout = p["watchdog_timeout_s"]
        self.per_message = b = p["samples_per_message"]
        self.pub = SamplePublisher(self, "drive_voltage", b, SAMPLE_QOS)
        self.sub = subscribe_samples(
            self, "voltage_command", b, self.on_command, SAMPLE_QOS, on_end=self.on_end
        )
        if self.timeout > 0.0:
            self.watchdog_timer = self.create_timer(
                min(0.05, self.timeout / 2), self.on_watchdog, clock=self.steady
            )
        for warning in driver_warnings(p):
            self.get_logger().warning(warning)
        lim = self.drivers[0].limits
        self.get_logger().info(
            f"configured: limits {lim.v_min:g}..{lim.v_max:g} V, slew "
            f"{lim.slew_rate_v_per_s:g} V/s, soft start {lim.soft_start_s or 0.0:g} s, "
            f"watchdog {self.timeout:g} s -> {lim.safe_voltage:g} V"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the output: commands are driven from now on (from the safe state: with
        the soft start)."""
        self.last_input_wall = time.monotonic()
        self.active = True
        self.event("activate", self.last_stamp)
        self.get_logger().info("active: output enabled")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Ramp to the safe state at the slew limit (published), then close the output."""
        self.to_safe_state("deactivate")
        self.get_logger().info("inactive: output disabled")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured: the topics and timers go (the drive is already safe)."""
        self.release()
        self.get_logger().info("unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """From any state: the safe state (ramped when active), then nothing more."""
        self.to_safe_state("shutdown")
        self.release()
        self.get_logger().info("finalized: the drive is at the safe state")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: the safe state, then unconfigured."""
        self.get_logger().error(f"error in a lifecycle transition from '{state.label}'")
        try:
            self.to_safe_state("error")
        finally:
            self.release()
        return TransitionCallbackReturn.SUCCESS

    def to_safe_state(self, reason: str) -> None:
        """Active: ramp every channel to ``limits.safe_voltage`` at the slew limit now
        (any watchdog or end-of-run ramp under way is taken over), publish it in messages
        of B samples with stamps continuing the grid, then close the output gate.  Not
        active: no ramp (the output never left the safe state).  Marked on
        ``driver_event`` as ``reason`` (``stamp_ns``: the last sample before the ramp)."""
        safe = self.drivers[0].limits.safe_voltage if self.drivers else None
        before, samples = self.last_stamp, 0
        if self.active:
            ending = self.end_timer is not None
            for timer in (self.ramp_timer, self.end_timer):
                if timer is not None:
                    timer.cancel()
            self.ramp_timer = self.end_timer = None
            while self.last_stamp >= 0 and (block := self.ramp_block()) is not None:
                samples += len(block)
            self.get_logger().info(
                f"{reason}: ramped to the safe state ({safe:g} V) at the slew limit in "
                f"{samples} sample(s)"
            )
            if ending:  # the run had ended: its end-of-stream still goes down the chain
                self.pub.publish_end(self.last_stamp, self.names)
            self.tripped_at = None  # a watchdog ramp under way ended here, by design
        self.event(reason, before, safe_voltage=safe, ramp_samples=samples)
        self.active = False
        self.stream_open = False

    def ramp_block(self) -> np.ndarray | None:
        """Publish the next B samples of the ramp to the safe state (None: all safe)."""
        parts = [d.end_ramp(self.per_message) for d in self.drivers]
        m = max(len(p) for p in parts)
        if not m:
            return None
        ramp = np.empty((m, len(parts)))
        for i, (d, part) in enumerate(zip(self.drivers, parts, strict=True)):
            ramp[:, i] = d.v_out  # a channel already safe holds
            ramp[: len(part), i] = part
        stamps = self.last_stamp + self.period_ns * np.arange(1, m + 1, dtype=np.int64)
        self.pub.publish(stamps, self.names, {"effort": ramp})
        self.last_stamp = int(stamps[-1])
        return ramp

    def release(self) -> None:
        """Destroy what ``configure`` created (topics, timers)."""
        for timer in (self.watchdog_timer, self.ramp_timer, self.end_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self.watchdog_timer = self.ramp_timer = self.end_timer = None
        if self.sub is not None:
            self.destroy_subscription(self.sub)
        if self.pub is not None:
            # what it published (a ramp) reaches every matched subscriber first
            if not self.pub.pub.wait_for_all_acked(FLUSH_TIMEOUT):
                self.get_logger().warning("drive_voltage: samples not acknowledged by all")
            self.destroy_publisher(self.pub.pub)
        self.sub = self.pub = None
        self.active = False
        self.stream_open = False

    # ---- the sample stream (state "active") ----

    def on_command(self, block: SampleBlock) -> None:
        if not self.active:  # the gate: nothing reaches the amplifier unless active
            self.dropped_inactive += len(block)
            self.get_logger().warning(
                f"not active: {self.dropped_inactive} command(s) dropped",
                throttle_duration_sec=5.0,
            )
            return
        self.stream_open = True
        if self.end_timer is not None:  # a new run before the ramp ended: it takes over
            self.end_timer.cancel()
            self.end_timer = None
        if self.tripped_at is not None:  # commands again after a trip: it was mid-run
            self.mid_run_trips.append(self.tripped_at)
            self.event("watchdog_mid_run", self.tripped_at, first_command_ns=int(block.stamps[0]))
            self.tripped_at = None
        start = newer_than(block, self.last_stamp)
        if start:
            # Only after a watchdog ramp (which used these stamps): the stall was a fault,
            # the run is incomplete and the generator will say so.
            self.late_count += start
            self.get_logger().error(
                f"{self.late_count} command(s) arrived after the watchdog ramp took their "
                "stamps: dropped",
                throttle_duration_sec=5.0,
            )
            if start == len(block):
                return
            block = block.tail(start)
        self.last_stamp = int(block.stamps[-1])
        self.samples += len(block)
        self.last_input_wall = time.monotonic()
        if self.ramp_timer is not None:
            self.ramp_timer.cancel()
            self.ramp_timer = None
        drivers = self.drivers
        if check_channels(self, block, "effort", self.names):
            values = block.values["effort"]
        else:
            # A malformed sample is a non-finite command on every channel: the safe state.
            values = np.full((len(block), len(drivers)), math.nan)
        out = np.empty_like(values)
        for i, d in enumerate(drivers):
            out[:, i] = d.process(values[:, i]) if len(out) > 1 else d.step(float(values[0, i]))
        self.pub.publish(block.stamps, self.names, {"effort": out})

    def awaiting_end(self) -> bool:
        """As every chain node (:meth:`PiezoNode.awaiting_end`), while active (inactive,
        it drops every command: nothing of the run passes it)."""
        return self.stream_open or (self.active and super().awaiting_end())

    diagnostic_role = "driver"

    def diagnostic_status(self) -> Health:
        """docs/interfaces.md "/diagnostics": ERROR for a refused input or a mid-run
        watchdog trip; WARN for a watchdog or guard trip, rejected commands, or
        samples clamped to the voltage limits (:data:`AT_LIMITS_WARN`)."""
        return driver_health(self, super().diagnostic_status())

    def on_foreign_input(self, topic: str, publishers: list[str]) -> None:
        """The guard refused ``voltage_command``: an event, and the ramp to the safe
        state at the slew limit (published, stamps continuing the grid), after which the
        end-of-stream goes downstream; the driver stays there (latched)."""
        self.foreign_refused = True
        self.event("foreign_publisher", self.last_stamp, topic=topic, publishers=publishers)
        if self.last_stamp < 0 or not self.stream_open:
            return  # nothing driven, or the run already ended: the output is safe
        self.get_logger().info("input refused: ramping to the safe state at the slew limit")
        self.on_end(self.last_stamp, reason="foreign_publisher")

    def on_end(self, stamp: int, reason: str = "end_of_run") -> None:
        """The run's end-of-stream: ramp to the safe state by design, then forward it
        (``reason`` foreign_publisher: the same ramp, when the guard refused the input)."""
        if self.end_timer is not None or not self.active:
            return
        if self.ramp_timer is not None:  # a watchdog ramp under way: the end ramp goes on
            self.ramp_timer.cancel()
            self.ramp_timer = None
        safe = self.drivers[0].limits.safe_voltage
        if reason == "end_of_run":
            self.get_logger().info(
                f"end of stream after stamp {max(stamp, self.last_stamp)} ns: ramping to "
                f"the safe state ({safe:g} V) at the slew limit"
            )
            self.event("end_of_run", self.last_stamp, safe_voltage=safe)
        self.end_ramp_samples = 0
        self.end_timer = self.create_timer(
            self.per_message * self.period_ns * 1e-9, self.on_end_ramp, clock=self.steady
        )
        self.on_end_ramp()

    def on_end_ramp(self) -> None:
        """The next B samples of the end-of-run ramp; at the safe state, the end-of-stream."""
        if self.end_timer is None:
            return
        if self.last_stamp >= 0 and (block := self.ramp_block()) is not None:
            self.end_ramp_samples += len(block)
            return
        self.end_timer.cancel()
        self.end_timer = None
        self.pub.publish_end(self.last_stamp, self.names)
        self.stream_open = False
        self.get_logger().info(
            f"safe state reached: end of run ({self.end_ramp_samples} ramp sample(s))"
        )

    def on_watchdog(self) -> None:
        if self.ramp_timer is not None or self.end_timer is not None or self.last_stamp < 0:
            return
        if not self.active:
            return
        if time.monotonic() - self.last_input_wall <= self.timeout:
            return
        if all(d.state == "safe" for d in self.drivers):
            return
        for d in self.drivers:
            d.check_watchdog(math.inf)
        self.get_logger().warning(
            f"watchdog: no command for {self.timeout:g} s, ramping to the safe state"
        )
        self.tripped_at = self.last_stamp
        self.event("watchdog", self.last_stamp, timeout_s=self.timeout)
        self.ramp_timer = self.create_timer(self.period_ns * 1e-9, self.on_ramp, clock=self.steady)

    def on_ramp(self) -> None:
        self.last_stamp += self.period_ns
        ramp = [[d.idle() for d in self.drivers]]
        self.pub.publish([self.last_stamp], self.names, {"effort": ramp})
        if all(d.state == "safe" for d in self.drivers):
            self.ramp_timer.cancel()
            self.ramp_timer = None
            self.get_logger().info("safe state reached")

    def event(self, name: str, stamp: int, **fields: object) -> None:
        """One event on ``driver_event`` (recorded in the bag)."""
        self.event_pub.publish(
            String(data=json.dumps({"event": name, "stamp_ns": stamp, **fields}))
        )

    def stop_status(self) -> int:
        """4 when the watchdog tripped in the middle of the run."""
        return 4 if self.mid_run_trips else 0

    def destroy_node(self) -> None:
        counts = [d.counters() for d in getattr(self, "drivers", [])]  # [] if __init__ failed
        self.get_logger().info(
            f"driver counters per channel: {counts}; "
            f"{getattr(self, 'dropped_inactive', 0)} command(s) dropped while not active"
        )
        if getattr(self, "mid_run_trips", None):
            self.get_logger().error(
                f"the watchdog tripped during the run (no command for {self.timeout:g} s "
                f"after stamp {self.mid_run_trips[0]} ns; {self.late_count} command(s) "
                "dropped): the drive recorded after it is the safe ramp, not the chain"
            )
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(ActuatorDriver, args))


if __name__ == "__main__":
    main()
