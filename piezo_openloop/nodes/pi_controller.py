"""pi_controller: the thesis's closed-loop PI baseline, in place of the open-loop chain.

Subscribes ``reference`` (JointState.position, m) and ``displacement`` (JointState.position,
m), publishes ``voltage_command`` (JointState.effort, V) with the reference sample's stamp
and channel names, for the actuator_driver.  One
:class:`piezo_openloop.core.feedback.PIController` per channel
(:func:`piezo_openloop.graph.closed_loop.build_pi_controller`); parameters
:data:`piezo_openloop.params.schema.PI_CONTROLLER`.

Pairing of reference and measurement (parameter ``pairing``):

- ``lockstep``: reference sample k is processed once the displacement stamped like
  reference k-1 has arrived (sample 0 uses ``initial_measurement_m``), so e(k) =
  r(k) - y(k-1) exactly as in :func:`piezo_openloop.core.feedback.simulate_closed_loop`
  and the graph agrees sample for sample with the offline loop.  Waiting references are
  queued in stamp order.
- ``latest``: each reference is processed on arrival with the newest displacement (a
  real-time loop on hardware).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from piezo_openloop.graph.closed_loop import NODE_NAME, build_pi_controller
from piezo_openloop.nodes.blocks import (
    SampleBlock,
    SamplePublisher,
    check_channels,
    newer_than,
    subscribe_samples,
)
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node
from piezo_openloop.nodes.diagnostics import Health, stream_health


class PiControllerNode(PiezoNode):
    def __init__(self, node_name: str = NODE_NAME) -> None:
        super().__init__(node_name)
        p = self.params
        self.channels = list(p["channels"])
        self.controllers = [build_pi_controller(p) for _ in self.channels]
        self.lockstep = p["pairing"] == "lockstep"
        self.measurement = [float(p["initial_measurement_m"])] * len(self.controllers)
        self.last_reference_stamp = -1  # last reference received
        self.last_processed_stamp = -1  # last reference turned into a command
        self.last_displacement_stamp = -1
        self.pending: deque[tuple[int, list[float]]] = deque()  # (stamp ns, references)
        self.dropped_out_of_order = 0
        self.bad_width = 0
        b = p["samples_per_message"]
        self.pub = SamplePublisher(self, "voltage_command", b, SAMPLE_QOS)
        self.ref_sub = subscribe_samples(
            self, "reference", b, self.on_reference, SAMPLE_QOS, on_end=self.on_end
        )
        self.end_stamp: int | None = None  # the reference's end-of-stream, until forwarded
        self.meas_sub = subscribe_samples(self, "displacement", b, self.on_displacement, SAMPLE_QOS)
        self.get_logger().info(
            f"PI kp {p['kp']:g} V/m, ki {p['ki']:g} V/(m s), feedforward "
            f"{p['feedforward_gain']:g} V/m, output {p['u_min']:g}..{p['u_max']:g} V, "
            f"pairing {p['pairing']}"
        )

    diagnostic_role = "controller"

    def diagnostic_status(self) -> Health:
        """Inputs (common), the references waiting for their measurement, dropped samples
        and how far behind real time the last command is (docs/interfaces.md
        "/diagnostics")."""
        health = super().diagnostic_status()
        health.update({"pending_references": len(self.pending)})
        return stream_health(
            self, health, self.last_processed_stamp, self.dropped_out_of_order, self.bad_width
        )

    def _width_ok(self, block: SampleBlock) -> bool:
        if check_channels(self, block, "position", self.channels):
            return True
        self.bad_width += 1
        return False

    def on_end(self, stamp: int) -> None:
        """Forwarded on voltage_command once every pending reference has its command."""
        self.end_stamp = stamp
        self._forward_end()

    def _forward_end(self) -> None:
        if self.end_stamp is not None and not self.pending:
            self.pub.publish_end(self.end_stamp, self.channels)
            self.end_stamp = None
            self.stream_open = False

    def on_reference(self, block: SampleBlock) -> None:
        self.stream_open = True
        start = newer_than(block, self.last_reference_stamp)
        if start:
            self.dropped_out_of_order += start
            self.get_logger().warning(
                f"dropped a reference out of stamp order ({self.dropped_out_of_order} so far)",
                throttle_duration_sec=5.0,
            )
            if start == len(block):
                return
            block = block.tail(start)
        if not self._width_ok(block):
            return
        self.last_reference_stamp = int(block.stamps[-1])
        samples = zip(block.stamps.tolist(), block.values["position"].tolist(), strict=True)
        if self.lockstep:
            self.pending.extend(samples)
            self._drain()
        else:
            self._publish([self._command(ns, r) for ns, r in samples])

    def on_displacement(self, block: SampleBlock) -> None:
        start = newer_than(block, self.last_displacement_stamp)
        if start == len(block) or not self._width_ok(block):
            return
        self.last_displacement_stamp = int(block.stamps[-1])
        self.measurement = block.values["position"][-1].tolist()
        if self.lockstep:
            self._drain()

    def _drain(self) -> None:
        # reference k waits for the displacement of reference k-1 (none for sample 0), so
        # with blocks (B > 1) commands go out one sample per message in this pairing
        ready = []
        while self.pending and self.last_displacement_stamp >= self.last_processed_stamp:
            ns, r = self.pending.popleft()
            ready.append(self._command(ns, r))
        self._publish(ready)
        self._forward_end()

    def _command(self, ns: int, references: list[float]) -> tuple[int, list[float]]:
        self.last_processed_stamp = ns
        return ns, [
            c.step(r, y)
            for c, r, y in zip(self.controllers, references, self.measurement, strict=True)
        ]

    def _publish(self, commands: list[tuple[int, list[float]]]) -> None:
        if commands:
            stamps = [ns for ns, _ in commands]
            self.pub.publish(stamps, self.channels, {"effort": np.array([u for _, u in commands])})

    def destroy_node(self) -> None:
        counts = [(c.saturated_count, c.rejected_count) for c in getattr(self, "controllers", [])]
        self.get_logger().info(f"PI (saturated, rejected) samples per channel: {counts}")
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PiControllerNode, args))


if __name__ == "__main__":
    main()
