"""python -m piezo_openloop.nodes NAME [--ros-args ...]: start one node by name (the
executables of :mod:`piezo_openloop.registry`), or ``all`` for several nodes in one
process (:mod:`piezo_openloop.nodes.single_process`)."""

from __future__ import annotations

import importlib
import sys

from piezo_openloop.registry import executables

ALL = "piezo_openloop.nodes.single_process:main"


def main() -> None:
    entries = {**executables(), "all": ALL}
    if len(sys.argv) < 2 or sys.argv[1] not in entries:
        print(
            f"usage: python -m piezo_openloop.nodes {{{','.join(entries)}}} [--ros-args ...]",
            file=sys.stderr,
        )
        raise SystemExit(2)
    module, func = entries[sys.argv[1]].split(":")
    getattr(importlib.import_module(module), func)(sys.argv[2:])


if __name__ == "__main__":
    main()
