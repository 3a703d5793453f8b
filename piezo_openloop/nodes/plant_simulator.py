"""plant_simulator: the simulated actuator, stepped once per drive sample.

Subscribes ``drive_voltage`` (JointState.effort, V), steps one plant per channel
(:mod:`piezo_openloop.plant`, preset ``preset``) and publishes ``displacement``
(JointState.position, m; velocity optional) with the same stamp, and the plant's ambient
temperature on ``temperature`` (sensor_msgs/Temperature, degC) with the same stamp (with
``samples_per_message`` B > 1: one per message, the stamp and temperature of its first
sample).
Nothing depends on wall-clock time: the plant advances one sample period per message.
The end-of-stream on ``drive_voltage`` is forwarded on ``displacement``.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Temperature

from piezo_openloop.graph.chain import build_plant
from piezo_openloop.nodes.blocks import (
    SampleBlock,
    SamplePublisher,
    check_channels,
    newer_than,
    subscribe_samples,
)
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node, set_stamp
from piezo_openloop.nodes.diagnostics import Health, stream_health


class PlantSimulator(PiezoNode):
    def __init__(self, node_name: str = "plant_simulator") -> None:
        super().__init__(node_name)
        p = self.params
        self.channels = list(p["channels"])
        self.plants = [build_plant(p, i) for i in range(len(self.channels))]
        for plant in self.plants:
            # the first process() builds the block path's matrices: now, not on the
            # first samples; reset() is the initial state (the same noise sequence)
            plant.process(np.zeros(2))
            plant.reset()
        self.fs = p["sample_rate_hz"]
        self.velocity = p["publish_velocity"]
        self.last_stamp = -1
        self.last_position = np.zeros(len(self.plants))
        self._temp = Temperature()
        self._temp.header.frame_id = "ambient"
        b = p["samples_per_message"]
        self.pub = SamplePublisher(self, "displacement", b, SAMPLE_QOS)
        self.temp_pub = self.create_publisher(Temperature, "temperature", SAMPLE_QOS)
        self.sub = subscribe_samples(
            self, "drive_voltage", b, self.on_drive, SAMPLE_QOS, on_end=self.on_end
        )
        self.get_logger().info(f"plant preset '{p['preset']}', seed {p['seed']}")

    diagnostic_role = "simulator"

    def diagnostic_status(self) -> Health:
        """Inputs (common), the newest drive sample stepped and how far behind real time
        it is (docs/interfaces.md "/diagnostics")."""
        return stream_health(self, super().diagnostic_status(), self.last_stamp)

    def on_end(self, stamp: int) -> None:
        self.pub.publish_end(stamp, self.channels)
        self.stream_open = False

    def on_drive(self, block: SampleBlock) -> None:
        self.stream_open = True
        start = newer_than(block, self.last_stamp)
        if start == len(block) or not check_channels(self, block, "effort", self.channels):
            return
        block = block.tail(start) if start else block
        self.last_stamp = int(block.stamps[-1])
        drive = block.values["effort"]
        position = np.empty_like(drive)
        for i, plant in enumerate(self.plants):
            if len(drive) == 1:
                position[0, i] = plant.step(float(drive[0, i]))
            else:
                position[:, i] = plant.process(drive[:, i])
            if i == 0:  # the temperature message is that of the block's first sample
                temperature = plant.temperature_at(0)
        values = {"position": position}
        if self.velocity:
            previous = np.vstack([self.last_position, position[:-1]])
            values["velocity"] = (position - previous) * self.fs
            self.last_position = position[-1].copy()
        self.pub.publish(block.stamps, self.channels, values)
        # one Temperature per message, stamped like the message's first sample
        temp = self._temp
        set_stamp(temp.header.stamp, int(block.stamps[0]))
        temp.temperature = temperature
        self.temp_pub.publish(temp)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlantSimulator, args))


if __name__ == "__main__":
    main()
