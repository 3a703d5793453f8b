"""python -m piezo_openloop.nodes NAME [--ros-args ...]: start one node by name (the
executables of setup.py), or ``all`` for every node in one process."""

from __future__ import annotations

import importlib
import sys

EXECUTABLES = {
    "reference_generator": "piezo_openloop.nodes.reference_generator:main",
    "input_shaper": "piezo_openloop.nodes.stage:input_shaper",
    "creep_compensator": "piezo_openloop.nodes.stage:creep_compensator",
    "hysteresis_inverse": "piezo_openloop.nodes.stage:hysteresis_inverse",
    "actuator_driver": "piezo_openloop.nodes.actuator_driver:main",
    "plant_simulator": "piezo_openloop.nodes.plant_simulator:main",
    "recorder": "piezo_openloop.nodes.recorder:main",
    "pi_controller": "piezo_openloop.nodes.pi_controller:main",
    "all": "piezo_openloop.nodes.single_process:main",
}


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in EXECUTABLES:
        print(
            f"usage: python -m piezo_openloop.nodes {{{','.join(EXECUTABLES)}}} [--ros-args ...]",
            file=sys.stderr,
        )
        raise SystemExit(2)
    module, func = EXECUTABLES[sys.argv[1]].split(":")
    getattr(importlib.import_module(module), func)(sys.argv[2:])


if __name__ == "__main__":
    main()
