"""Several nodes of the graph in one process, one executor: still separate nodes talking
over topics (and DDS), without the per-process cost.  ``piezo-openloop run
--single-process``.  Exits once the reference generator is done, after the recorder has
drained and finalized the bag."""

from __future__ import annotations

import importlib
from collections.abc import Callable

from rclpy.node import Node

from piezo_openloop.nodes.common import run_nodes
from piezo_openloop.registry import OPEN_LOOP, node, start_order


def node_factory(name: str) -> Callable[[], Node]:
    """The constructor of node ``name`` (its registry entry's ``node_class``)."""
    module, cls = node(name).node_class.split(":")
    node_class = getattr(importlib.import_module(module), cls)
    return lambda: node_class(name)


def main(args: list[str] | None = None) -> None:
    """``all NODE,NODE,... [--ros-args ...]``: the named nodes, in start order (recorder
    first, generator last); at the end each finishes in reverse, the recorder last (it
    drains and finalizes the bag); the recorder is always one of them.  Without a list:
    the open-loop graph."""
    args = list(args or [])
    if args and not args[0].startswith("-"):
        listed = {*args.pop(0).split(","), "recorder"}  # a run always records
        names = sorted(listed, key=lambda n: node(n).start_rank)
    else:
        names = list(start_order(OPEN_LOOP))
    raise SystemExit(run_nodes([node_factory(n) for n in names], args))
