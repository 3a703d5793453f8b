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

from sensor_msgs.msg import JointState

from piezo_openloop.graph.closed_loop import NODE_NAME, build_pi_controller
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node, stamp_ns


class PiControllerNode(PiezoNode):
    def __init__(self, node_name: str = NODE_NAME) -> None:
        super().__init__(node_name)
        p = self.params
        self.controllers = [build_pi_controller(p) for _ in p["channels"]]
        self.lockstep = p["pairing"] == "lockstep"
        self.measurement = [float(p["initial_measurement_m"])] * len(self.controllers)
        self.last_reference_stamp = -1  # last reference received
        self.last_processed_stamp = -1  # last reference turned into a command
        self.last_displacement_stamp = -1
        self.pending: deque[JointState] = deque()
        self.dropped_out_of_order = 0
        self.bad_width = 0
        self._out = JointState()
        self.pub = self.create_publisher(JointState, "voltage_command", SAMPLE_QOS)
        self.ref_sub = self.create_subscription(
            JointState, "reference", self.on_reference, SAMPLE_QOS
        )
        self.meas_sub = self.create_subscription(
            JointState, "displacement", self.on_displacement, SAMPLE_QOS
        )
        self.get_logger().info(
            f"PI kp {p['kp']:g} V/m, ki {p['ki']:g} V/(m s), feedforward "
            f"{p['feedforward_gain']:g} V/m, output {p['u_min']:g}..{p['u_max']:g} V, "
            f"pairing {p['pairing']}"
        )

    def _width_ok(self, values) -> bool:
        if len(values) == len(self.controllers):
            return True
        self.bad_width += 1
        self.get_logger().error(
            f"sample has {len(values)} values for {len(self.controllers)} channels: dropped",
            throttle_duration_sec=5.0,
        )
        return False

    def on_reference(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns <= self.last_reference_stamp:
            self.dropped_out_of_order += 1
            self.get_logger().warning(
                f"dropped a reference out of stamp order ({self.dropped_out_of_order} so far)",
                throttle_duration_sec=5.0,
            )
            return
        if not self._width_ok(msg.position):
            return
        self.last_reference_stamp = ns
        if self.lockstep:
            self.pending.append(msg)
            self._drain()
        else:
            self._command(msg, ns)

    def on_displacement(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns <= self.last_displacement_stamp or not self._width_ok(msg.position):
            return
        self.last_displacement_stamp = ns
        self.measurement = list(msg.position)
        if self.lockstep:
            self._drain()

    def _drain(self) -> None:
        # reference k waits for the displacement of reference k-1 (none for sample 0)
        while self.pending and self.last_displacement_stamp >= self.last_processed_stamp:
            msg = self.pending.popleft()
            self._command(msg, stamp_ns(msg.header.stamp))

    def _command(self, msg: JointState, ns: int) -> None:
        self.last_processed_stamp = ns
        out = self._out
        out.header = msg.header
        out.name = msg.name
        out.effort = [
            c.step(r, y)
            for c, r, y in zip(self.controllers, msg.position, self.measurement, strict=True)
        ]
        self.pub.publish(out)

    def destroy_node(self) -> None:
        counts = [(c.saturated_count, c.rejected_count) for c in getattr(self, "controllers", [])]
        self.get_logger().info(f"PI (saturated, rejected) samples per channel: {counts}")
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PiControllerNode, args))


if __name__ == "__main__":
    main()
