"""A chain stage as a node: JointState in, one core block per channel, JointState out.

Samples are processed strictly in stamp order and republished with the same stamp and
channel names; a sample whose stamp is not newer than the last one is dropped and
counted (it would break the sample-for-sample equivalence with the offline chain).
"""

from __future__ import annotations

from collections.abc import Callable

from sensor_msgs.msg import JointState

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, stamp_ns


class StageNode(PiezoNode):
    """Subscribe ``in_topic`` (field ``in_field``), publish ``out_topic`` (``out_field``)."""

    def __init__(
        self,
        node_name: str,
        in_topic: str,
        in_field: str,
        out_topic: str,
        out_field: str,
        make_block: Callable[[], StreamingBlock],
    ) -> None:
        super().__init__(node_name)
        self.blocks = [make_block() for _ in self.params["channels"]]
        self.in_field = in_field
        self.out_field = out_field
        self.last_stamp = -1
        self.dropped_out_of_order = 0
        self.bad_width = 0
        self._out = JointState()
        self.pub = self.create_publisher(JointState, out_topic, SAMPLE_QOS)
        self.sub = self.create_subscription(JointState, in_topic, self.on_sample, SAMPLE_QOS)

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
