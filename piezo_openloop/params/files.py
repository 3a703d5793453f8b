"""ROS 2 parameter YAML files: the one source of truth for configuration.

A file in ``config/`` is a standard ROS 2 params file, readable by a node through
``--params-file`` and by the offline tools through :func:`load_params`::

    /**:                      # or /piezo/<node_name>
      ros__parameters:
        sample_rate_hz: 1000.0
        hysteresis:
          thresholds: [0.0, 1.5, 3.0]

Nested mappings become dotted parameter names (``hysteresis.thresholds``), as in rclpy.
Leaves are scalars (bool, int, float, str) or lists of one type of them, typed as rcl types
them (:mod:`.rcl_yaml`: ``30e-6`` is a float, ``yes`` a bool, ``null`` a string).  A section
applies to a node as rclpy applies it (:func:`section_matches`).  No ROS import here.
"""

from __future__ import annotations

import copy
import difflib
import re
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from piezo_openloop.errors import ParamsError
from piezo_openloop.params import rcl_yaml

#: The namespace of the package's nodes unless started in another (``PIEZO_NAMESPACE``).
DEFAULT_NAMESPACE = "/piezo"


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> {dotted.name: leaf}."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{dotted.name: leaf} -> nested mapping."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _check_leaf(name: str, value: Any, source: str) -> None:
    if value is None:
        raise ParamsError(f"{source}: parameter '{name}' is null (ROS 2 parameters have no null)")
    if isinstance(value, list):
        kinds = {type(v) for v in value}
        if any(isinstance(v, (Mapping, list)) or v is None for v in value):
            raise ParamsError(f"{source}: parameter '{name}' is a list of mappings, lists or nulls")
        if len(kinds - {int, float}) > 0 and len(kinds) > 1:
            raise ParamsError(f"{source}: parameter '{name}' mixes types in one list")


def load_params(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Read a ROS 2 params file and return the nested parameters for ``node_name``.

    ``node_name`` is a node's fully qualified name (``/lab/actuator_driver``) or its plain
    name (in :data:`DEFAULT_NAMESPACE`).  Sections are merged in file order, those that
    apply to the node as rclpy applies them (:func:`section_matches`).  With
    ``node_name=None`` every section is merged.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ParamsError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    return parse_params(text, node_name, source=str(path))


@lru_cache(maxsize=128)
def _yaml_document(text: str) -> Any:
    """:func:`piezo_openloop.params.rcl_yaml.load`, once per text: a study or a test
    session loads the same preset and config files hundreds of times, and PyYAML's
    pure-Python loader takes ~3 ms per file.  Callers get a deep copy
    (:func:`parse_params`); errors are not cached."""
    return rcl_yaml.load(text)


def parse_params(text: str, node_name: str | None = None, source: str = "<text>") -> dict[str, Any]:
    """:func:`load_params` on the text of a params file (``source`` names it in errors)."""
    return node_params(parse_sections(text, source), node_name, source)


def node_params(
    sections: Mapping[str, Mapping[str, Any]], node_name: str | None, source: str = "<text>"
) -> dict[str, Any]:
    """The nested parameters the ``sections`` (:func:`parse_sections`, or several files'
    merged by :func:`merge_sections`) give ``node_name`` (None: all of them): those that
    apply to it, merged in their order."""
    fqn = None if node_name is None else node_fqn(node_name)
    merged: dict[str, Any] = {}
    for key, params in sections.items():
        if fqn is not None and not section_matches(key, fqn):
            continue
        for name, value in flatten(params).items():
            _check_leaf(name, value, source)
        merged = deep_merge(merged, params)
    return merged


def merge_sections(
    files: list[Mapping[str, Mapping[str, Any]]],
) -> dict[str, dict[str, Any]]:
    """Several params files' sections, in command-line order, as rcl keeps them: one
    entry per section name, where the name first appears, later values winning within
    it.  (So a node's own section in the first file beats a ``/**`` of the second when
    the first file has ``/**`` before it, as under ``ros2 launch``.)"""
    out: dict[str, dict[str, Any]] = {}
    for sections in files:
        for key, params in sections.items():
            out[key] = deep_merge(out.get(key, {}), params)
    return out


def parse_sections(text: str, source: str = "<text>") -> dict[str, dict[str, Any]]:
    """The sections of a params file's text, in file order: node name (as written, nested
    namespace keys joined with '/') -> nested parameters.  Raises ParamsError naming
    ``source`` for a text that is not a params file as rcl reads one."""
    try:
        doc = copy.deepcopy(_yaml_document(text))
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())  # one line
        raise ParamsError(f"{source}: not valid YAML ({reason})") from None
    except ParamsError as exc:
        raise ParamsError(f"{source}: {exc}") from None
    if not isinstance(doc, Mapping):
        raise ParamsError(f"{source}: a params file is a mapping of node names to ros__parameters")
    out: dict[str, dict[str, Any]] = {}
    _collect_sections(doc, "", source, out)
    return out


def _collect_sections(
    doc: Mapping[str, Any], prefix: str, source: str, out: dict[str, dict[str, Any]]
) -> None:
    """rcl: keys above ``ros__parameters`` are the node's namespace and name."""
    for key, section in doc.items():
        name = f"{prefix}/{key}" if prefix else str(key)
        if not isinstance(section, Mapping):
            raise ParamsError(f"{source}: section '{name}' has no 'ros__parameters' mapping")
        if "ros__parameters" not in section:
            if not section or not all(isinstance(v, Mapping) for v in section.values()):
                raise ParamsError(f"{source}: section '{name}' has no 'ros__parameters' mapping")
            _collect_sections(section, name, source, out)
            continue
        params = section["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ParamsError(f"{source}: '{name}.ros__parameters' is not a mapping")
        out[name] = deep_merge(out.get(name, {}), params)


def dump_params(params: Mapping[str, Any], path: str | Path, section: str = "/**") -> None:
    """Write nested parameters as a ROS 2 params file under ``section``."""
    for name, value in flatten(params).items():
        _check_leaf(name, value, str(path))
    doc = {section: {"ros__parameters": plain_values(params)}}
    Path(path).write_text(rcl_yaml.dump(doc), encoding="utf-8")


def plain_values(value: Any) -> Any:
    """Convert numpy scalars/arrays and tuples to plain YAML-safe Python values."""
    if isinstance(value, Mapping):
        return {str(k): plain_values(v) for k, v in value.items()}
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain_values(v) for v in value]
    return value


def deep_merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """``a`` updated by ``b``, nested mappings merged key by key."""
    out = dict(a)
    for k, v in b.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def node_fqn(node_name: str) -> str:
    """A node's fully qualified name: as given when it starts with '/', else in
    :data:`DEFAULT_NAMESPACE`."""
    return node_name if node_name.startswith("/") else f"{DEFAULT_NAMESPACE}/{node_name}"


def section_matches(key: str, fqn: str) -> bool:
    """Whether a params-file section applies to the node ``fqn``, as rclpy and rclcpp
    decide (rclpy ``_populate_node_parameters_from_rcl_params``): the key, with a leading
    '/' added, is a pattern where ``/*`` is one name token and ``/**`` any number of
    them.  So ``/**``, ``/**/driver`` and ``/piezo/driver`` apply to ``/piezo/driver``;
    a plain ``driver`` is ``/driver``, the node in the root namespace only."""
    pattern = key if key.startswith("/") else "/" + key
    # rclpy's find_and_replace("/*", "(/\\w+)"): "/**" becomes "(/\\w+)*"
    first, *rest = pattern.split("/*")
    regex = re.escape(first) + "".join(
        "(/[A-Za-z0-9_]+)" + ("*" + re.escape(p[1:]) if p.startswith("*") else re.escape(p))
        for p in rest
    )
    return re.fullmatch(regex, fqn) is not None


def close_section(key: str, node_names: list[str], cutoff: float = 0.6) -> str | None:
    """The section key a typo'd ``key`` was meant to be: its last name replaced by the
    closest of ``node_names`` (difflib), or None when none is close."""
    head, _, last = key.rpartition("/")
    match = difflib.get_close_matches(last, node_names, n=1, cutoff=cutoff)
    if not match or match[0] == last:
        return None
    return f"{head}/{match[0]}" if head or key.startswith("/") else match[0]


def near_misses(keys: list[str], node_name: str, cutoff: float = 0.85) -> list[str]:
    """The section keys that look meant for ``node_name`` but do not name it: the last
    name of the key is close to it (difflib ratio >= ``cutoff``, e.g. ``actuator_drivr``)
    without being it.  Sections of other nodes (``camera_driver``) are not near misses."""
    out = []
    for key in keys:
        last = key.rpartition("/")[2]
        if last != node_name and "*" not in last:
            if difflib.SequenceMatcher(None, last, node_name).ratio() >= cutoff:
                out.append(key)
    return out


def params_file_args(argv: list[str]) -> list[str]:
    """The files given with ``--params-file`` in the ``--ros-args`` scopes of ``argv``."""
    out, in_ros, it = [], False, iter(argv)
    for arg in it:
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file":
            out.append(next(it, ""))
    return [f for f in out if f]
