"""A stand-in for a lab's displacement sensor node: a plain rclpy process, no import of
this package.  It measures a small actuator of its own (numpy: a play operator and a
linear part for the hysteresis, a first-order creep, a gain) driven by the amplifier's
output (``/lab/amplifier_output``) and publishes ``displacement`` (JointState,
position m, one entry per channel, the stamp of the drive sample it answers) with the
sensor-data QoS (best effort, volatile; ``--qos sensor_data``, the default) or the
default QoS (reliable, volatile; ``--qos reliable``): either another QoS than the
package's (reliable, transient local).

    python standin_sensor.py [--namespace /piezo] [--sign -1] [--saturate-m 2e-6]
                             [--qos sensor_data|reliable]
"""

from __future__ import annotations

import argparse

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState

GAIN_M_PER_V = 0.8e-6  # linear part (m/V)
PLAY_M_PER_V = 0.4e-6  # the play operator's weight (m/V)
PLAY_R_V = 2.0  # its threshold (V)
CREEP_SHARE = 0.05  # creep: this share of the static response, time constant CREEP_TAU_S
CREEP_TAU_S = 1.0
FS = 200.0  # the lab's sample rate (Hz): one sample per drive sample


class Sensor(Node):
    def __init__(self, namespace: str, sign: float, saturate_m: float, qos: str) -> None:
        super().__init__("standin_sensor")
        self.sign, self.saturate = sign, saturate_m
        self.play = 0.0
        self.creep = 0.0
        self.alpha = 1.0 - np.exp(-1.0 / (FS * CREEP_TAU_S))
        self.pub = self.create_publisher(
            JointState,
            f"{namespace}/displacement",
            qos_profile_sensor_data if qos == "sensor_data" else QoSProfile(depth=1000),
        )
        self.create_subscription(
            JointState, "/lab/amplifier_output", self.on_voltage, QoSProfile(depth=1000)
        )

    def on_voltage(self, msg: JointState) -> None:
        v = float(msg.effort[0]) if msg.effort else 0.0
        self.play = min(max(self.play, v - PLAY_R_V), v + PLAY_R_V)
        static = GAIN_M_PER_V * v + PLAY_M_PER_V * self.play
        self.creep += self.alpha * (CREEP_SHARE * static - self.creep)
        y = self.sign * (static + self.creep)
        if self.saturate > 0:
            y = min(max(y, -self.saturate), self.saturate)
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = list(msg.name)
        out.position = [y] * max(1, len(msg.name))
        self.pub.publish(out)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--namespace", default="/piezo")
    parser.add_argument("--sign", type=float, default=1.0)
    parser.add_argument("--saturate-m", type=float, default=0.0)
    parser.add_argument("--qos", choices=("sensor_data", "reliable"), default="sensor_data")
    args, _ = parser.parse_known_args()
    rclpy.init()
    node = Sensor(args.namespace, args.sign, args.saturate_m, args.qos)
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
