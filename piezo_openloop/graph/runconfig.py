"""One run's configuration, resolved once for the node graph and the offline chain.

:func:`resolve_run` reads the run configuration file (a ROS 2 params file), the scenario
file and per-node overrides, and validates every node's parameters against the schema.
The node graph gets the result as one params file (:func:`write_run_params`, also the
configuration snapshot stored in the bag); the offline simulator uses it directly, so
both run the same configuration.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from piezo_openloop.params import rcl_yaml
from piezo_openloop.params.files import (
    DEFAULT_NAMESPACE,
    ParamsError,
    close_section,
    deep_merge,
    merge_sections,
    node_fqn,
    node_params,
    parse_sections,
    plain_values,
    section_matches,
    unflatten,
)
from piezo_openloop.params.resources import PACKAGE_URI, resolve_config
from piezo_openloop.registry import CLOSED_LOOP, NODES, OPEN_LOOP, graph_nodes, validate

RunParams = dict[str, dict[str, Any]]  # node name -> flat validated parameters


def resolve_run(
    config: str | Path = "default",
    scenario: str | Path | None = "default",
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    graph: str | None = None,
) -> RunParams:
    """Validated parameters of every node: config, then scenario, then ``overrides``.

    ``config`` and ``scenario`` are paths or names in config/ and config/scenarios/.
    ``overrides`` maps a node name (or ``"*"`` for all nodes) to nested parameters.
    The node set is the open-loop chain, or the closed-loop PI baseline when the config
    file has a ``pi_controller`` section (the graphs of :mod:`piezo_openloop.registry`);
    ``graph`` ("open_loop" or "closed_loop") chooses it explicitly.
    Every section of the config and scenario files must apply to a node of the graph
    (of any graph when ``graph`` is given: a config reused for the other graph), and
    every ``overrides`` key must be a node of the graph (:func:`check_sections`).
    A relative ``model_file`` in a params file is relative to that file's folder; in
    ``overrides``, to the cwd; ``package://`` URIs and absolute paths stay as they are
    (:func:`piezo_openloop.params.resources.resolve_file`).
    """
    config_path = resolve_config(config)
    chosen = graph is not None
    if graph is None:
        graph = CLOSED_LOOP if names_node(config_path, "pi_controller") else OPEN_LOOP
    nodes = graph_nodes(graph)
    scenario_path = resolve_config(scenario, "scenarios") if scenario is not None else None
    overrides = overrides or {}
    for node in overrides:
        if node not in ("*", *nodes):
            guess = difflib.get_close_matches(node, nodes, n=1)
            hint = f"; did you mean '{guess[0]}'?" if guess else ""
            raise ParamsError(
                f"parameters for node '{node}' (--set): the {graph} graph has no such "
                f"node{hint} (its nodes: {', '.join(nodes)})"
            )
    for path in (config_path, scenario_path):
        if path is not None:
            check_sections(path, None if chosen else graph)
    # the config, then the scenario, as rcl merges --params-file config --params-file
    # scenario (merge_sections), so that run and a launched graph agree
    files = [config_path] if scenario_path is None else [config_path, scenario_path]
    sections = merge_sections([_relative_sections(path) for path in files])
    out: RunParams = {}
    for node in nodes:
        raw = node_params(sections, node, " and ".join(str(p) for p in files))
        raw = deep_merge(raw, overrides.get("*", {}))
        raw = deep_merge(raw, overrides.get(node, {}))
        out[node] = validate(node, raw)
    check_run_agrees(out)
    return out


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ParamsError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def _sections(path: Path) -> list[str]:
    return list(parse_sections(_read(path), str(path)))


def names_node(path: Path, node: str) -> bool:
    """Whether the params file has a section for ``node`` itself (not only ``/**``)."""
    return any(key.rstrip("/").rpartition("/")[2] == node for key in _sections(path))


def check_sections(path: Path, graph: str | None) -> None:
    """Every section of the params file applies to a node of ``graph`` (None: of any graph
    of the registry) in the namespace the nodes run in
    (:data:`~piezo_openloop.params.files.DEFAULT_NAMESPACE`), as rclpy applies sections;
    otherwise a ParamsError naming the section and the close match, so a typo
    (``/**/actuator_drivr``) never runs with the defaults."""
    nodes = list(graph_nodes(graph) if graph is not None else NODES)
    for key in _sections(path):
        if not any(section_matches(key, node_fqn(n)) for n in nodes):
            guess = close_section(key, nodes)
            hint = f"; did you mean '{guess}'?" if guess else ""
            where = f"the {graph} graph" if graph is not None else "this package"
            raise ParamsError(
                f"{path}: section '{key}' applies to no node of {where}{hint} "
                f"(its nodes run as {DEFAULT_NAMESPACE}/<node>: {', '.join(nodes)})"
            )


def is_closed_loop(run: RunParams) -> bool:
    return "pi_controller" in run


def _relative_sections(path: Path) -> dict[str, dict[str, Any]]:
    """The file's sections, a relative file name in each resolved against its folder."""
    sections = parse_sections(_read(path), str(path))
    for params in sections.values():
        if "model_file" in params:
            params["model_file"] = _relative_path(path, params["model_file"], False)
        for key in ("channel_model_files", "channel_presets"):
            entries = params.get(key)
            if isinstance(entries, list):
                params[key] = [_relative_path(path, e, key == "channel_presets") for e in entries]
    return sections


def _relative_path(params_file: Path, entry: Any, preset: bool) -> Any:
    """A relative file name in a params file is relative to its folder (a preset only
    when it names a .yaml file: a bare name is a preset of config/plants/); package://
    URIs and absolute paths stay as they are."""
    if not isinstance(entry, str) or not entry or entry.startswith(PACKAGE_URI):
        return entry
    if Path(entry).is_absolute() or (preset and not entry.endswith(".yaml")):
        return entry
    return str((params_file.parent / entry).resolve())


def check_run_agrees(run: RunParams) -> None:
    """Every node of a run has the same ``channels`` and ``samples_per_message`` (a
    ParamsError naming both otherwise: the topics would not match)."""
    for key in ("channels", "samples_per_message"):
        first_node, first = next(iter(run.items()))
        for node, params in run.items():
            if params.get(key) != first.get(key):
                raise ParamsError(
                    f"parameter '{key}': {node} has {params.get(key)!r} but "
                    f"{first_node} has {first.get(key)!r}"
                )


def run_params_yaml(run: RunParams) -> str:
    """The resolved run as one ROS 2 params file: a ``/**/<node>`` section per node (any
    namespace)."""
    doc = {
        f"/**/{node}": {"ros__parameters": plain_values(unflatten(params))}
        for node, params in run.items()
    }
    return rcl_yaml.dump(doc)


def write_run_params(run: RunParams, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(run_params_yaml(run), encoding="utf-8")
    return path
