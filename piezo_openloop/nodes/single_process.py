"""Every node of the graph in one process, one executor: still separate nodes talking
over topics (and DDS), without the per-process cost.  ``piezo-openloop run
--single-process``.  Exits once the reference generator is done, after the recorder has
drained and finalized the bag."""

from __future__ import annotations

from piezo_openloop.nodes.actuator_driver import ActuatorDriver
from piezo_openloop.nodes.common import run_nodes
from piezo_openloop.nodes.plant_simulator import PlantSimulator
from piezo_openloop.nodes.recorder import Recorder
from piezo_openloop.nodes.reference_generator import ReferenceGenerator
from piezo_openloop.nodes.stage import STAGE_TOPICS, StageNode


def main(args: list[str] | None = None) -> None:
    from piezo_openloop.chain import BUILDERS

    def stage(name: str):
        return lambda: StageNode(name, *STAGE_TOPICS[name], BUILDERS[name])

    # Created in this order; at the end each finishes in reverse: the generator first,
    # the recorder last (it drains and finalizes the bag).
    factories = [Recorder, PlantSimulator, ActuatorDriver]
    factories += [stage(n) for n in reversed(STAGE_TOPICS)]
    factories.append(ReferenceGenerator)
    raise SystemExit(run_nodes(factories, args))
