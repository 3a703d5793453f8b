"""ROS 2 parameter YAML files: the one source of truth for configuration.

A file in ``config/`` is a standard ROS 2 params file, readable by a node through
``--params-file`` and by the offline tools through :func:`load_params`::

    /**:                      # or /piezo/<node_name>
      ros__parameters:
        sample_rate_hz: 1000.0
        hysteresis:
          thresholds: [0.0, 1.5, 3.0]

Nested mappings become dotted parameter names (``hysteresis.thresholds``), as in rclpy.
Leaves are scalars (bool, int, float, str) or homogeneous lists of them: ROS 2 parameters
have no null and no lists of mappings.  No ROS import here.
"""

from __future__ import annotations

import copy
import fnmatch
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from piezo_openloop.errors import ParamsError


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

    Sections are merged in file order; a section applies when its key is ``/**``, the
    plain node name, or a fully qualified pattern matching ``/<ns>/<node_name>`` (the
    ``*`` and ``**`` wildcards of rcl).  With ``node_name=None`` every section is merged.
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
    """yaml.safe_load, once per text: a study or a test session loads the same preset
    and config files hundreds of times, and PyYAML's pure-Python loader takes ~3 ms per
    file.  Callers get a deep copy (:func:`parse_params`); errors are not cached."""
    return yaml.safe_load(text)


def parse_params(text: str, node_name: str | None = None, source: str = "<text>") -> dict[str, Any]:
    """:func:`load_params` on the text of a params file (``source`` names it in errors)."""
    path = source
    try:
        doc = copy.deepcopy(_yaml_document(text))
    except yaml.YAMLError as exc:
        reason = " ".join(str(exc).split())  # one line
        raise ParamsError(f"{path}: not valid YAML ({reason})") from None
    if not isinstance(doc, Mapping):
        raise ParamsError(f"{path}: a params file is a mapping of node names to ros__parameters")
    merged: dict[str, Any] = {}
    for key, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParamsError(f"{path}: section '{key}' has no 'ros__parameters' mapping")
        if node_name is not None and not _section_matches(str(key), node_name):
            continue
        params = section["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ParamsError(f"{path}: '{key}.ros__parameters' is not a mapping")
        for name, value in flatten(params).items():
            _check_leaf(name, value, str(path))
        merged = deep_merge(merged, params)
    return merged


def dump_params(params: Mapping[str, Any], path: str | Path, section: str = "/**") -> None:
    """Write nested parameters as a ROS 2 params file under ``section``."""
    for name, value in flatten(params).items():
        _check_leaf(name, value, str(path))
    doc = {section: {"ros__parameters": plain_values(params)}}
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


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


def _section_matches(key: str, node_name: str) -> bool:
    if key in ("/**", node_name):
        return True
    if not key.startswith("/"):
        return False
    # rcl: '**' matches any number of tokens, '*' one token.
    pattern = key.replace("/**", "/__ANY__").replace("*", "[!/]*").replace("/__ANY__", "*")
    return any(fnmatch.fnmatchcase(fq, pattern) for fq in (f"/{node_name}", f"/piezo/{node_name}"))
