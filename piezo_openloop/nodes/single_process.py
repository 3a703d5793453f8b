"""Every node of the graph in one process, one executor: still separate nodes talking
over topics (and DDS), without the per-process cost.  ``piezo-openloop run
--single-process``.  Exits once the reference generator is done, after the recorder has
drained and finalized the bag."""

from __future__ import annotations

from piezo_openloop.nodes.actuator_driver import ActuatorDriver
from piezo_openloop.nodes.plant_simulator import PlantSimulator
from piezo_openloop.nodes.recorder import run_recording
from piezo_openloop.nodes.reference_generator import ReferenceGenerator
from piezo_openloop.nodes.stage import STAGE_TOPICS, StageNode


def main(args: list[str] | None = None) -> None:
    from piezo_openloop.chain import BUILDERS

    def graph() -> list:
        stages = [StageNode(n, *STAGE_TOPICS[n], BUILDERS[n]) for n in reversed(STAGE_TOPICS)]
        return [PlantSimulator(), ActuatorDriver(), *stages, ReferenceGenerator()]

    raise SystemExit(run_recording(graph, args))
