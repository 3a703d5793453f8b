"""Every node of the graph in one process, one executor: still separate nodes talking
over topics (and DDS), without the per-process cost.  ``piezo-openloop run
--single-process``.  Exits once the reference generator is done, after the recorder has
drained and finalized the bag."""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from piezo_openloop.nodes.actuator_driver import ActuatorDriver
from piezo_openloop.nodes.common import StopNode, ros_environment_defaults
from piezo_openloop.nodes.plant_simulator import PlantSimulator
from piezo_openloop.nodes.recorder import Recorder, StopFlag, drain
from piezo_openloop.nodes.reference_generator import ReferenceGenerator
from piezo_openloop.nodes.stage import STAGE_TOPICS, StageNode
from piezo_openloop.params import ParamsError


def main(args: list[str] | None = None) -> None:
    from piezo_openloop.chain import BUILDERS

    ros_environment_defaults()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    nodes = []
    status = 0
    recorder = None
    try:
        recorder = Recorder()
        nodes.append(recorder)
        nodes += [PlantSimulator(), ActuatorDriver()]
        nodes += [StageNode(n, *STAGE_TOPICS[n], BUILDERS[n]) for n in reversed(STAGE_TOPICS)]
        nodes.append(ReferenceGenerator())
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        while not stop.set:
            try:
                executor.spin_once(timeout_sec=0.1)
            except StopNode as done:
                status = done.status
                break
        drain(executor, recorder)
    except (ParamsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 2
    finally:
        if recorder is not None:
            recorder.bag.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    raise SystemExit(status)
