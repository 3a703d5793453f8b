"""plant_simulator: the simulated actuator, stepped once per drive sample.

Subscribes ``drive_voltage`` (JointState.effort, V), steps one plant per channel
(:mod:`piezo_openloop.plant`, preset ``preset``) and publishes ``displacement``
(JointState.position, m; velocity optional) with the same stamp, and the plant's ambient
temperature on ``temperature`` (sensor_msgs/Temperature, degC) with the same stamp.
Nothing depends on wall-clock time: the plant advances one sample period per message.
"""

from __future__ import annotations

from sensor_msgs.msg import JointState, Temperature

from piezo_openloop.graph.chain import build_plant
from piezo_openloop.nodes.common import SAMPLE_QOS, PiezoNode, run_node, stamp_ns


class PlantSimulator(PiezoNode):
    def __init__(self, node_name: str = "plant_simulator") -> None:
        super().__init__(node_name)
        p = self.params
        self.plants = [build_plant(p, i) for i in range(len(p["channels"]))]
        self.fs = p["sample_rate_hz"]
        self.velocity = p["publish_velocity"]
        self.last_stamp = -1
        self.last_position = [0.0] * len(self.plants)
        self._out = JointState()
        self._temp = Temperature()
        self._temp.header.frame_id = "ambient"
        self.pub = self.create_publisher(JointState, "displacement", SAMPLE_QOS)
        self.temp_pub = self.create_publisher(Temperature, "temperature", SAMPLE_QOS)
        self.sub = self.subscribe(JointState, "drive_voltage", self.on_drive)
        self.get_logger().info(f"plant preset '{p['preset']}', seed {p['seed']}")

    def on_drive(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns <= self.last_stamp or len(msg.effort) != len(self.plants):
            return
        self.last_stamp = ns
        out = self._out
        out.header = msg.header
        out.name = msg.name
        position = [p.step(v) for p, v in zip(self.plants, msg.effort, strict=True)]
        out.position = position
        if self.velocity:
            out.velocity = [
                (y - y0) * self.fs for y, y0 in zip(position, self.last_position, strict=True)
            ]
            self.last_position = position
        self.pub.publish(out)
        temp = self._temp
        temp.header.stamp = msg.header.stamp
        temp.temperature = float(self.plants[0].temperature)
        self.temp_pub.publish(temp)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlantSimulator, args))


if __name__ == "__main__":
    main()
