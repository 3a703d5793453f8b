"""Every node of the graph in one process, one executor: still separate nodes talking
over topics (and DDS), without the per-process cost.  ``piezo-openloop run
--single-process``.  Exits once the reference generator is done, after the recorder has
drained and finalized the bag."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node

from piezo_openloop.graph.launcher import START_ORDER
from piezo_openloop.nodes.actuator_driver import ActuatorDriver
from piezo_openloop.nodes.common import run_nodes
from piezo_openloop.nodes.plant_simulator import PlantSimulator
from piezo_openloop.nodes.recorder import Recorder
from piezo_openloop.nodes.reference_generator import ReferenceGenerator
from piezo_openloop.nodes.stage import STAGE_TOPICS, StageNode


def node_factory(name: str) -> Callable[[], Node]:
    """The constructor of node ``name`` (the executables of setup.py)."""
    if name in STAGE_TOPICS:
        from piezo_openloop.graph.chain import BUILDERS

        return lambda: StageNode(name, *STAGE_TOPICS[name], BUILDERS[name])
    if name == "pi_controller":
        from piezo_openloop.nodes.pi_controller import PiControllerNode

        return PiControllerNode
    return {
        "recorder": Recorder,
        "plant_simulator": PlantSimulator,
        "actuator_driver": ActuatorDriver,
        "reference_generator": ReferenceGenerator,
    }[name]


def main(args: list[str] | None = None) -> None:
    """``all NODE,NODE,... [--ros-args ...]``: the named nodes, in start order (recorder
    first, generator last); at the end each finishes in reverse, the recorder last (it
    drains and finalizes the bag).  Without a list: the open-loop graph."""
    args = list(args or [])
    default = [n for n in START_ORDER if n != "pi_controller"]
    names = args.pop(0).split(",") if args and not args[0].startswith("-") else default
    if not names or names[0] != "recorder":
        names = ["recorder", *(n for n in names if n != "recorder")]
    raise SystemExit(run_nodes([node_factory(n) for n in names], args))
