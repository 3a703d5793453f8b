"""A node's parameters as rcl has them: declared from the registry's schema, valued by
rclpy's parameter overrides, fixed for the run.

The values are what rcl made of the process's ``--params-file`` and ``-p`` arguments
(rcl's precedence; docs/interfaces.md "Node parameters"): a node never reads a params
file for values.  It looks at the section names of its ``--params-file`` files only, to
warn about a near miss (a section meant for it whose name is mistyped).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node

from piezo_openloop.params.files import ParamsError, near_misses, params_file_args, parse_sections
from piezo_openloop.params.schema import (
    USE_SIM_TIME,
    ParamSpec,
    check_use_sim_time,
    check_value,
)
from piezo_openloop.params.streaming import resolve_auto
from piezo_openloop.registry import NodeInfo

#: The reason a ``set_parameters`` call gets for a parameter fixed for the run.
FIXED_FOR_THE_RUN = "parameter '{name}' is fixed for the run"

#: The command line of the node process (run_nodes sets it): its ``--params-file``
#: names are looked at for near-miss section names, never read for values.
NODE_ARGS: list[str] = []

_PTYPE = {
    "bool": ParameterType.PARAMETER_BOOL,
    "int": ParameterType.PARAMETER_INTEGER,
    "float": ParameterType.PARAMETER_DOUBLE,
    "str": ParameterType.PARAMETER_STRING,
    "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "str[]": ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """ROS 2 descriptor (type, description, range, read-only) of a schema entry."""
    d = ParameterDescriptor(
        name=spec.name,
        type=_PTYPE[spec.kind],
        description=spec.description,
        read_only=True,  # fixed for the run; hardware limits (spec.read_only) always
    )
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.kind == "float" and (spec.min is not None or spec.max is not None):
        d.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.min if spec.min is not None else -sys.float_info.max),
                to_value=float(spec.max if spec.max is not None else sys.float_info.max),
            )
        ]
    if spec.kind == "int" and (spec.min is not None or spec.max is not None):
        d.integer_range = [
            IntegerRange(
                from_value=int(spec.min if spec.min is not None else -(2**63)),
                to_value=int(spec.max if spec.max is not None else 2**63 - 1),
            )
        ]
    return d


# parameters rclpy declares on every node itself (Jazzy: the type description service)
RCLPY_OWN = (USE_SIM_TIME, "start_type_description_service")


def given_names(node: Node) -> list[str]:
    """Names of the parameters given to ``node`` (declared from its overrides)."""
    declared = node.list_parameters([], 0).names
    return [n for n in declared if n not in RCLPY_OWN and not n.startswith("qos_overrides.")]


def declare_parameters(node: Node, info: NodeInfo) -> dict[str, Any]:
    """Declare ``node``'s parameters (schema, model subtrees, ``use_sim_time``), every
    one read-only, valued by its overrides; return the checked values by name.

    A value is checked against the schema (a ParamsError naming it otherwise), so an
    integer given to a float parameter is that float, as the offline tools read it.
    ``use_sim_time`` must be false.  The registry's check of the whole (``info.check``)
    runs before anything is declared read-only.  Overrides below the node's model prefixes are
    passed on as given (the model classes check them); any other name is warned about
    (a typo, or another node's parameter in a shared ``/**`` section) and has no effect."""
    given = {name: node.get_parameter(name).value for name in given_names(node)}
    check_use_sim_time(node.get_parameter(USE_SIM_TIME).value)
    if not node.describe_parameter(USE_SIM_TIME).read_only:  # a configure after a failed one
        node.undeclare_parameter(USE_SIM_TIME)
        node.declare_parameter(
            USE_SIM_TIME,
            False,
            ParameterDescriptor(description="false: the system clock (fixed)", read_only=True),
            ignore_override=True,
        )
    params: dict[str, Any] = {
        spec.name: check_value(spec, given[spec.name]) if spec.name in given else spec.default
        for spec in info.params
    }
    resolve_auto(params)  # samples_per_message / window 0: declared as what they mean
    if info.check is not None:  # before any is fixed: a managed node may be corrected
        info.check(params)
    for spec in info.params:
        if spec.name in given:
            node.undeclare_parameter(spec.name)
        node.declare_parameter(spec.name, params[spec.name], descriptor(spec), ignore_override=True)
    for name, value in given.items():
        if name.startswith(info.model_prefixes):
            node.undeclare_parameter(name)
            node.declare_parameter(
                name, value, ParameterDescriptor(description="model parameter", read_only=True)
            )
            params[name] = value
        elif name not in params:
            # not refused: a lab's shared /** section holds other nodes' parameters
            node.get_logger().warning(
                f"parameter '{name}' is not a parameter of this node: it has no effect"
            )
    return params


def warn_near_misses(node: Node, node_name: str) -> None:
    """Warn about each section of a ``--params-file`` whose name is close to the node's
    but does not apply to it (``/**/actuator_drivr``): its parameters are not set.
    Sections for other nodes (a lab's shared file) are left alone."""
    for path in params_file_args(NODE_ARGS or sys.argv):
        try:
            with open(path, encoding="utf-8") as f:
                keys = list(parse_sections(f.read(), path))
        except (OSError, UnicodeDecodeError, ParamsError):
            continue  # rcl read it; what rcl read is what counts
        for key in near_misses(keys, node_name):
            node.get_logger().warning(
                f"{path}: section '{key}' does not apply to this node "
                f"({node.get_fully_qualified_name()}): its parameters are not set; "
                f"a typo of '{key.rpartition('/')[0]}/{node_name}'?"
            )


def refuse_fixed(node: Node, parameters: Sequence[Any]) -> SetParametersResult | None:
    """The refusal of a set of ``parameters`` when one is read-only, else None."""
    for p in parameters:
        if node.has_parameter(p.name) and node.describe_parameter(p.name).read_only:
            return SetParametersResult(
                successful=False, reason=FIXED_FOR_THE_RUN.format(name=p.name)
            )
    return None
