"""A chain stage as a node: samples in, one core block per channel, samples out.

Samples are processed strictly in stamp order and republished with the same stamp and
channel names; a sample whose stamp is not newer than the last one is dropped and
counted (it would break the sample-for-sample equivalence with the offline chain).
The end-of-stream is forwarded after the last sample (docs/interfaces.md "End of
stream").
"""

from __future__ import annotations

import numpy as np

from piezo_openloop.graph.chain import BUILDERS
from piezo_openloop.nodes.blocks import (
    SampleBlock,
    SamplePublisher,
    check_channels,
    newer_than,
    subscribe_samples,
)
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node
from piezo_openloop.nodes.diagnostics import Health, stream_health
from piezo_openloop.registry import stage_io


class StageNode(PiezoNode):
    """Subscribe the stage's input signal, publish its output signal (the registry's
    ``subscribes``/``publishes`` and the fields of the signal table), one block per
    channel from :data:`piezo_openloop.graph.chain.BUILDERS`; each message's samples go
    through the block's ``process()`` (``samples_per_message`` B per message)."""

    def __init__(self, node_name: str) -> None:
        super().__init__(node_name)
        in_topic, in_field, out_topic, out_field = stage_io(node_name)
        make_block = BUILDERS[node_name]
        self.channels = list(self.params["channels"])
        self.blocks = [make_block(self.params, i) for i in range(len(self.channels))]
        for block in self.blocks:
            # the first process() call builds what it needs (the block path's matrices,
            # core/block_lti.py): do it now, not on the first samples; reset() is the
            # initial state
            block.process(np.zeros(2))
            block.reset()
        self.in_field = in_field
        self.out_field = out_field
        self.last_stamp = -1
        self.dropped_out_of_order = 0
        self.bad_width = 0
        self.samples = 0
        b = self.params["samples_per_message"]
        self.pub = SamplePublisher(self, out_topic, b, SAMPLE_QOS)
        self.sub = subscribe_samples(
            self, in_topic, b, self.on_block, SAMPLE_QOS, on_end=self.on_end
        )

    diagnostic_role = "stage"

    def diagnostic_status(self) -> Health:
        """Inputs (common), samples processed and dropped, how far behind real time the
        newest sample is (docs/interfaces.md "/diagnostics")."""
        health = super().diagnostic_status()
        health.update({"samples": self.samples})
        return stream_health(
            self, health, self.last_stamp, self.dropped_out_of_order, self.bad_width
        )

    def on_end(self, stamp: int) -> None:
        self.pub.publish_end(stamp, self.channels)
        self.stream_open = False

    def on_block(self, block: SampleBlock) -> None:
        self.stream_open = True
        start = newer_than(block, self.last_stamp)
        if start:
            self.dropped_out_of_order += start
            self.get_logger().warning(
                f"dropped a sample out of stamp order ({self.dropped_out_of_order} so far)",
                throttle_duration_sec=5.0,
            )
            if start == len(block):
                return
            block = block.tail(start)
        if not check_channels(self, block, self.in_field, self.channels):
            self.bad_width += 1
            return
        self.last_stamp = int(block.stamps[-1])
        self.samples += len(block)
        x = block.values[self.in_field]
        y = np.empty_like(x)
        for i, b in enumerate(self.blocks):
            y[:, i] = b.process(x[:, i]) if len(x) > 1 else b.step(float(x[0, i]))
        self.pub.publish(block.stamps, block.names, {self.out_field: y})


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
