"""The node registry: every node of the package in one table (no ROS import).

Each :class:`NodeInfo` says what a node is: its executable's entry point, the signals it
subscribes and publishes (:mod:`piezo_openloop.signals`), its parameter schema
(:mod:`piezo_openloop.params.schema`), the graphs it belongs to and its start and stop
rank.  setup.py (the executables), ``python -m piezo_openloop.nodes``, the launcher, the
single-process runner, the launch file, the recorder's topic list and the tests all read
this table; nothing else lists the nodes.

Graphs: ``open_loop`` is the compensation chain of docs/models.md s.1 (reference ->
input shaper -> creep compensator -> hysteresis inverse -> driver -> actuator);
``closed_loop`` is the thesis's PI feedback baseline, whose ``pi_controller`` takes the
place of the three compensator stages.  Both publish ``voltage_command``, so a graph
never has both.

setup.py reads ``name`` and ``entry_point`` of every ``NodeInfo(...)`` below as literals
(without importing the package, so a build needs no numpy): keep them literal strings.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from piezo_openloop.errors import ParamsError
from piezo_openloop.params import schema
from piezo_openloop.params.schema import ParamSpec
from piezo_openloop.params.streaming import check_generator
from piezo_openloop.signals import SIGNAL_FIELDS, SIGNALS

OPEN_LOOP = "open_loop"
CLOSED_LOOP = "closed_loop"
GRAPHS = (OPEN_LOOP, CLOSED_LOOP)
BOTH = (OPEN_LOOP, CLOSED_LOOP)
#: the actuator driver's event topic (watchdog trips; docs/interfaces.md)
DRIVER_EVENT = "driver_event"
EVENT_MSGTYPE = "std_msgs/msg/String"


@dataclass(frozen=True)
class NodeInfo:
    """One node.  ``entry_point`` is ``module:function`` of its executable (the function
    takes the ROS arguments); ``node_class`` is ``module:Class`` of the rclpy node (its
    constructor takes the node name), for the single-process runner.  Nodes start in
    increasing ``start_rank`` (the recorder first, the reference generator last) and stop
    in increasing ``stop_rank`` (upstream first, each flushing what it published; the
    recorder last), which is also the order of the data flow."""

    name: str
    entry_point: str
    node_class: str
    subscribes: tuple[str, ...]
    publishes: tuple[str, ...]
    params: tuple[ParamSpec, ...]
    graphs: tuple[str, ...]
    start_rank: int
    stop_rank: int
    description: str
    model_prefixes: tuple[str, ...] = ()
    check: Callable[[Mapping[str, Any]], None] | None = None
    #: event topics it publishes besides its signals (std_msgs/String, JSON; few
    #: messages, none lost: the recorder records them, :func:`event_topics`)
    events: tuple[str, ...] = ()

    @property
    def is_stage(self) -> bool:
        """A compensator stage: one signal in, one out, a block per channel."""
        return self.node_class.endswith(":StageNode")


NODE_TABLE: tuple[NodeInfo, ...] = (
    NodeInfo(
        name="reference_generator",
        entry_point="piezo_openloop.nodes.reference_generator:main",
        node_class="piezo_openloop.nodes.reference_generator:ReferenceGenerator",
        subscribes=("displacement",),
        publishes=("reference",),
        params=tuple(schema.REFERENCE_GENERATOR),
        graphs=BOTH,
        start_rank=6,
        stop_rank=0,
        description="the scenario's reference samples, paced in real time or in lockstep",
        check=check_generator,
    ),
    NodeInfo(
        name="input_shaper",
        entry_point="piezo_openloop.nodes.stage:input_shaper",
        node_class="piezo_openloop.nodes.stage:StageNode",
        subscribes=("reference",),
        publishes=("shaped_reference",),
        params=tuple(schema.INPUT_SHAPER),
        graphs=(OPEN_LOOP,),
        start_rank=5,
        stop_rank=1,
        description="ZV/ZVD/EI input shaping against the beam's lightly damped mode (m -> m)",
        model_prefixes=("shaper.",),
    ),
    NodeInfo(
        name="creep_compensator",
        entry_point="piezo_openloop.nodes.stage:creep_compensator",
        node_class="piezo_openloop.nodes.stage:StageNode",
        subscribes=("shaped_reference",),
        publishes=("creep_compensated_reference",),
        params=tuple(schema.CREEP_COMPENSATOR),
        graphs=(OPEN_LOOP,),
        start_rank=4,
        stop_rank=2,
        description="creep compensation without inversion, linear or logarithmic (m -> m)",
        model_prefixes=("creep.",),
    ),
    NodeInfo(
        name="hysteresis_inverse",
        entry_point="piezo_openloop.nodes.stage:hysteresis_inverse",
        node_class="piezo_openloop.nodes.stage:StageNode",
        subscribes=("creep_compensated_reference",),
        publishes=("voltage_command",),
        params=tuple(schema.HYSTERESIS_INVERSE),
        graphs=(OPEN_LOOP,),
        start_rank=3,
        stop_rank=3,
        description="Prandtl-Ishlinskii inverse; bypassed, V = y / static_gain (m -> V)",
        model_prefixes=("hysteresis.",),
    ),
    NodeInfo(
        name="pi_controller",
        entry_point="piezo_openloop.nodes.pi_controller:main",
        node_class="piezo_openloop.nodes.pi_controller:PiControllerNode",
        subscribes=("reference", "displacement"),
        publishes=("voltage_command",),
        params=tuple(schema.PI_CONTROLLER),
        graphs=(CLOSED_LOOP,),
        start_rank=3,
        stop_rank=3,
        description="the thesis's PI feedback baseline, in place of the three stages (m -> V)",
        check=schema.check_pi_output_range,
    ),
    NodeInfo(
        name="actuator_driver",
        entry_point="piezo_openloop.nodes.actuator_driver:main",
        node_class="piezo_openloop.nodes.actuator_driver:ActuatorDriver",
        subscribes=("voltage_command",),
        publishes=("drive_voltage",),
        params=tuple(schema.ACTUATOR_DRIVER),
        graphs=BOTH,
        start_rank=2,
        stop_rank=4,
        description="voltage, slew-rate and frequency limits, watchdog to the safe state (V -> V)",
        check=schema.check_driver_limits,
        events=(DRIVER_EVENT,),
    ),
    NodeInfo(
        name="plant_simulator",
        entry_point="piezo_openloop.nodes.plant_simulator:main",
        node_class="piezo_openloop.nodes.plant_simulator:PlantSimulator",
        subscribes=("drive_voltage",),
        publishes=("displacement", "temperature"),
        params=tuple(schema.PLANT_SIMULATOR),
        graphs=BOTH,
        start_rank=1,
        stop_rank=5,
        description="the simulated actuator, stepped once per drive sample (V -> m)",
        model_prefixes=("plant.",),
    ),
    NodeInfo(
        name="recorder",
        entry_point="piezo_openloop.nodes.recorder:main",
        node_class="piezo_openloop.nodes.recorder:Recorder",
        subscribes=SIGNALS,
        publishes=(),
        params=tuple(schema.RECORDER),
        graphs=BOTH,
        start_rank=0,
        stop_rank=6,
        description="every signal to a rosbag2 bag, with the run-information record",
    ),
)

NODES: dict[str, NodeInfo] = {n.name: n for n in NODE_TABLE}

# The compensator stages in chain order (docs/models.md s.1).
STAGES: tuple[str, ...] = tuple(
    n.name for n in sorted(NODE_TABLE, key=lambda n: n.stop_rank) if n.is_stage
)


def node(name: str) -> NodeInfo:
    """The registry entry of ``name``; ParamsError naming the known nodes otherwise."""
    try:
        return NODES[name]
    except KeyError:
        raise ParamsError(f"unknown node '{name}' (known: {', '.join(NODES)})") from None


def graph_nodes(graph: str) -> tuple[str, ...]:
    """The nodes of ``graph`` in data-flow order (the reference generator first, the
    recorder last); this is also the order in which they stop."""
    if graph not in GRAPHS:
        raise ParamsError(f"graph: '{graph}' is not one of {list(GRAPHS)}")
    members = [n for n in NODE_TABLE if graph in n.graphs]
    return tuple(n.name for n in sorted(members, key=lambda n: n.stop_rank))


def start_order(graph: str) -> tuple[str, ...]:
    """The nodes of ``graph`` in the order they start: the recorder first, the reference
    generator last (it publishes once its subscribers match)."""
    return tuple(sorted(graph_nodes(graph), key=lambda name: NODES[name].start_rank))


def stop_order(names: tuple[str, ...] | list[str]) -> list[str]:
    """``names`` in the order they stop: upstream first, the recorder last."""
    return sorted(names, key=lambda name: NODES[name].stop_rank)


def event_topics() -> dict[str, str]:
    """Event topic (relative name) -> message type, of every node that publishes events
    (:attr:`NodeInfo.events`); the recorder records them all beside the signals."""
    return {topic: EVENT_MSGTYPE for n in NODE_TABLE for topic in n.events}


def executables() -> dict[str, str]:
    """Executable name -> ``module:function`` (the console scripts of setup.py)."""
    return {n.name: n.entry_point for n in NODE_TABLE}


def stage_io(name: str) -> tuple[str, str, str, str]:
    """A stage's (in topic, in field, out topic, out field), from the signal table."""
    info = node(name)
    if not info.is_stage:
        raise ParamsError(f"node '{name}' is not a compensator stage")
    (src,), (dst,) = info.subscribes, info.publishes
    return src, SIGNAL_FIELDS[src][1], dst, SIGNAL_FIELDS[dst][1]


def validate(name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """Validate nested or flat parameters of node ``name`` against its schema; return
    flat values with defaults (:func:`piezo_openloop.params.schema.validate_params`)."""
    info = node(name)
    out = schema.validate_params(name, info.params, info.model_prefixes, params)
    if info.check is not None:
        info.check(out)
    return out


__all__ = [
    "CLOSED_LOOP",
    "DRIVER_EVENT",
    "EVENT_MSGTYPE",
    "GRAPHS",
    "NODES",
    "NODE_TABLE",
    "OPEN_LOOP",
    "STAGES",
    "NodeInfo",
    "event_topics",
    "executables",
    "graph_nodes",
    "node",
    "stage_io",
    "start_order",
    "stop_order",
    "validate",
]
