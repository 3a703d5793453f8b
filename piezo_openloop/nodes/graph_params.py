"""The parameters of every node of a running graph, asked over their parameter services
(``list_parameters``, ``get_parameters``): the configuration snapshot of the RunInfo
record when the recorder was given none (a graph started with ``ros2 run``, node by
node), so a bag says what ran whoever started it."""

from __future__ import annotations

import math
import time
from typing import Any

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from piezo_openloop import registry


def _plain(value: Any) -> Any:
    """array.array and tuples as lists (YAML), everything else as it is."""
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    return list(value)


class GraphParameters:
    """Ask every registry node that is up in ``node``'s namespace for its parameters
    (those of its schema and model subtrees): :meth:`poll` asks the nodes up by then
    (also those that came up since the last poll), until :attr:`done` (every node asked
    answered) or ``timeout_s`` after :meth:`start_deadline`; then :meth:`snapshot`.
    Polled from the recorder's start, the answers come while the generator waits for
    the graph, before a short run can end and its nodes exit."""

    def __init__(self, node: Node, timeout_s: float = 5.0) -> None:
        self.node = node
        self.clients: dict[str, AsyncParameterClient] = {}
        self.values: dict[str, dict[str, Any]] = {}
        self.asked: set[str] = set()
        self.timeout_s = timeout_s
        self.deadline = math.inf
        self._add_nodes_up()

    def _add_nodes_up(self) -> None:
        node = self.node
        ns = node.get_namespace()
        up = {n for n, space in node.get_node_names_and_namespaces() if space == ns}
        for n in registry.NODES:
            if n in up and n != node.get_name() and n not in self.clients:
                self.clients[n] = AsyncParameterClient(node, f"{ns.rstrip('/')}/{n}")

    def start_deadline(self) -> None:
        """From now on, :attr:`done` at the latest after ``timeout_s``."""
        self.deadline = min(self.deadline, time.monotonic() + self.timeout_s)

    @property
    def done(self) -> bool:
        return len(self.values) == len(self.clients) or time.monotonic() > self.deadline

    def poll(self) -> None:
        """Send the questions whose services are there (answers arrive on the executor)."""
        self._add_nodes_up()
        for name, client in self.clients.items():
            if name not in self.asked and client.services_are_ready():
                self.asked.add(name)
                client.list_parameters(callback=lambda f, name=name: self._listed(name, f))

    def _listed(self, name: str, future: Any) -> None:
        info = registry.NODES[name]
        own = {spec.name for spec in info.params}
        listed = [
            p for p in future.result().result.names if p in own or p.startswith(info.model_prefixes)
        ]
        self.clients[name].get_parameters(listed, callback=lambda f: self._got(name, listed, f))

    def _got(self, name: str, names: list[str], future: Any) -> None:
        values = future.result().values
        self.values[name] = {
            n: _plain(parameter_value_to_python(v)) for n, v in zip(names, values, strict=True)
        }

    def snapshot(self) -> dict[str, dict[str, Any]]:
        """Node name -> flat parameters, for every node that answered, in registry order."""
        return {n: self.values[n] for n in registry.NODES if n in self.values}
