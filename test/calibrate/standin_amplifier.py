"""A stand-in for a lab's amplifier driver node: a plain rclpy process, no import of
this package.  It takes the graph's ``drive_voltage`` (sensor_msgs/JointState, effort
V) with the default QoS (reliable, volatile) and republishes the amplifier's output
voltage on its own topic (``/lab/amplifier_output``, JointState, effort V, the same
stamp), as a DAQ's output would reach the actuator.

    python standin_amplifier.py [--namespace /piezo] [--last-file PATH]

With ``--last-file`` it keeps the last voltage it output (V) in that file, rewritten on
every sample: what a real amplifier would go on holding once the graph stops.
"""

from __future__ import annotations

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState


class Amplifier(Node):
    def __init__(self, namespace: str, last_file: str) -> None:
        super().__init__("standin_amplifier")
        self.last_file = last_file
        self.pub = self.create_publisher(
            JointState, "/lab/amplifier_output", QoSProfile(depth=1000)
        )
        self.create_subscription(
            JointState, f"{namespace}/drive_voltage", self.on_drive, QoSProfile(depth=1000)
        )

    def on_drive(self, msg: JointState) -> None:
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = list(msg.name)
        out.effort = list(msg.effort)
        if msg.effort and self.last_file:
            with open(self.last_file, "w", encoding="utf-8") as fh:
                fh.write(f"{float(msg.effort[0])!r}\n")
        self.pub.publish(out)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--namespace", default="/piezo")
    parser.add_argument("--last-file", default="")
    args, _ = parser.parse_known_args()
    rclpy.init()
    node = Amplifier(args.namespace, args.last_file)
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
