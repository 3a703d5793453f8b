"""A chain stage as a node: JointState in, one core block per channel, JointState out.

Samples are processed strictly in stamp order and republished with the same stamp and
channel names; a sample whose stamp is not newer than the last one is dropped and
counted (it would break the sample-for-sample equivalence with the offline chain).
"""

from __future__ import annotations

from sensor_msgs.msg import JointState

from piezo_openloop.graph.chain import BUILDERS
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node, stamp_ns
from piezo_openloop.registry import stage_io


class StageNode(PiezoNode):
    """Subscribe the stage's input signal, publish its output signal (the registry's
    ``subscribes``/``publishes`` and the fields of the signal table), one block per
    channel from :data:`piezo_openloop.graph.chain.BUILDERS`."""

    def __init__(self, node_name: str) -> None:
        super().__init__(node_name)
        in_topic, in_field, out_topic, out_field = stage_io(node_name)
        make_block = BUILDERS[node_name]
        self.blocks = [make_block(self.params) for _ in self.params["channels"]]
        self.in_field = in_field
        self.out_field = out_field
        self.last_stamp = -1
        self.dropped_out_of_order = 0
        self.bad_width = 0
        self._out = JointState()
        self.pub = self.create_publisher(JointState, out_topic, SAMPLE_QOS)
        self.sub = self.subscribe(JointState, in_topic, self.on_sample)

    def on_sample(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns <= self.last_stamp:
            self.dropped_out_of_order += 1
            self.get_logger().warning(
                f"dropped a sample out of stamp order ({self.dropped_out_of_order} so far)",
                throttle_duration_sec=5.0,
            )
            return
        values = getattr(msg, self.in_field)
        blocks = self.blocks
        if len(values) != len(blocks):
            self.bad_width += 1
            self.get_logger().error(
                f"sample has {len(values)} values for {len(blocks)} channels: dropped",
                throttle_duration_sec=5.0,
            )
            return
        self.last_stamp = ns
        out = self._out
        out.header = msg.header
        out.name = msg.name
        setattr(out, self.out_field, [b.step(v) for b, v in zip(blocks, values, strict=True)])
        self.pub.publish(out)


def _stage_main(name: str, args: list[str] | None) -> None:
    raise SystemExit(run_node(lambda: StageNode(name), args))


def input_shaper(args: list[str] | None = None) -> None:
    """ZV/ZVD/EI input shaping against the beam's lightly damped mode."""
    _stage_main("input_shaper", args)


def creep_compensator(args: list[str] | None = None) -> None:
    """Creep compensation without inversion (linear or logarithmic form)."""
    _stage_main("creep_compensator", args)


def hysteresis_inverse(args: list[str] | None = None) -> None:
    """Prandtl-Ishlinskii inverse; bypassed, the open-loop gain V = y / static_gain."""
    _stage_main("hysteresis_inverse", args)
