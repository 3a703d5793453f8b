"""YAML as rcl reads a params file: scalars typed by ``rcl_yaml_param_parser`` rules.

rcl (``rcl_yaml_param_parser/src/parse.c``, ``get_value``) does not use the YAML 1.1
resolver that PyYAML does.  A scalar is, in this order:

1. a string when tagged ``!!str`` or quoted (single or double);
2. a bool when exactly one of ``y Y yes Yes YES true True TRUE on On ON`` (true) or
   ``n N no No NO false False FALSE off Off OFF`` (false);
3. an integer (int64) when C ``strtoll(text, base 0)`` reads all of it without overflow:
   ``12``, ``+12``, ``-0``, ``0x10`` (16), ``010`` (8, octal);
4. a double when C ``strtod`` reads all of it without a range error: ``30e-6``,
   ``1.0e7``, ``1e3``, ``.5``, ``-.5e-3``, ``+1.5``, ``2.``, ``08`` (8.0), ``inf``,
   ``nan``, hex floats (``0x1p3``), and YAML's ``.inf -.Inf .nan``;
5. otherwise a string: ``null``, ``~``, ``1_000``, ``0o17``, ``1e400``, ``12e``.

An empty plain value (``key:``) and an alias are errors, as in rcl, and so is a list whose
items are not all of one type (``[1, 2.5]``: write ``[1.0, 2.5]``).  Keys are always
text.  A key that repeats merges into the first (rcl merges sections of one node name).
No ROS import.
"""

from __future__ import annotations

import math
import re
import sys
from typing import Any

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from piezo_openloop.errors import ParamsError

_TRUE = frozenset("y Y yes Yes YES true True TRUE on On ON".split())
_FALSE = frozenset("n N no No NO false False FALSE off Off OFF".split())
_YAML_SPECIALS = frozenset(
    ".nan .NaN .NAN .inf .Inf .INF +.inf +.Inf +.INF -.inf -.Inf -.INF".split()
)
_SPACE = " \t\n\v\f\r"  # C isspace: strtoll and strtod skip it in front
_INT = re.compile(r"[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_DEC = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_HEX = re.compile(r"[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?[0-9]+)?")
_INF_NAN = re.compile(r"[+-]?(inf|infinity|nan(\([0-9A-Za-z_]*\))?)", re.IGNORECASE)
_STR_TAG = "tag:yaml.org,2002:str"
_PLAIN = "tag:piezo_openloop,rcl:plain"  # an untagged scalar, typed by rcl's rules


def _strtoll(text: str) -> int | None:
    """C ``strtoll(text, &end, 0)`` when it reads the whole text without overflow."""
    body = text.lstrip(_SPACE)
    if not body or not _INT.fullmatch(body):
        return None
    digits = body.lstrip("+-")
    if digits[:2] in ("0x", "0X"):
        value = int(digits[2:], 16)
    elif digits.startswith("0"):
        value = int(digits, 8)
    else:
        value = int(digits)
    value = -value if body.startswith("-") else value
    return value if -(2**63) <= value < 2**63 else None


def _strtod(text: str) -> float | None:
    """C ``strtod`` (glibc) when it reads the whole text without a range error (ERANGE:
    an overflow to infinity, or an inexact result below the smallest normal double)."""
    body = text.lstrip(_SPACE)
    if _INF_NAN.fullmatch(body):
        word = body.lstrip("+-").lower()
        value = math.nan if word.startswith("nan") else math.inf
        return -value if body.startswith("-") else value
    if _DEC.fullmatch(body):
        value = float(body)
        mantissa = _DEC.fullmatch(body).group(1)  # type: ignore[union-attr]
    elif _HEX.fullmatch(body):
        mantissa = _HEX.fullmatch(body).group(1)  # type: ignore[union-attr]
        hex_text = body if "p" in body.lower() else body + "p0"
        try:
            value = float.fromhex(hex_text)
        except OverflowError:
            return None
        if value != 0.0:
            return value  # (an inexact hex subnormal, ERANGE in glibc, is read here)
    else:
        return None
    nonzero = any(c not in "0." for c in mantissa.lower().replace("x", ""))
    if math.isinf(value) or (nonzero and abs(value) < sys.float_info.min):
        return None
    return value


def scalar_value(text: str, quoted: bool = False, str_tag: bool = False) -> Any:
    """The value rcl gives a YAML scalar: bool, int, float or str (module docstring)."""
    if str_tag or quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if (number := _strtoll(text)) is not None:
        return number
    if text in _YAML_SPECIALS:
        value = math.nan if "n" in text.lower().replace("inf", "") else math.inf
        return -value if text.startswith("-") else value
    if (real := _strtod(text)) is not None:
        return real
    return text


class _RclLoader(yaml.SafeLoader):
    """PyYAML's safe loader that leaves untagged scalars untyped (rcl types them) and
    refuses aliases."""

    def resolve(self, kind, value, implicit):
        if kind is ScalarNode:
            return _PLAIN
        return super().resolve(kind, value, implicit)

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            line = self.peek_event().start_mark.line + 1
            raise ParamsError(f"line {line}: aliases (*name) are not supported (rcl refuses them)")
        return super().compose_node(parent, index)


def _line(node: yaml.Node) -> int:
    return node.start_mark.line + 1


def _build(node: yaml.Node) -> Any:
    if isinstance(node, ScalarNode):
        quoted = node.style in ("'", '"')
        if not quoted and node.value == "" and node.tag != _STR_TAG:
            raise ParamsError(f"line {_line(node)}: no value (rcl: 'No value at line')")
        return scalar_value(node.value, quoted, node.tag == _STR_TAG)
    if isinstance(node, SequenceNode):
        items = [_build(item) for item in node.value]
        kinds = {type(v) for v in items}
        if len(kinds) > 1 and not any(isinstance(v, (dict, list)) for v in items):
            names = " and ".join(sorted(k.__name__ for k in kinds))
            raise ParamsError(
                f"line {_line(node)}: a list mixes {names} (rcl: a list has one type; "
                "write every number of a float list with a '.', e.g. 1.0)"
            )
        return items
    out: dict[str, Any] = {}
    assert isinstance(node, MappingNode)
    for key_node, value_node in node.value:
        if not isinstance(key_node, ScalarNode) or key_node.value == "":
            raise ParamsError(f"line {_line(key_node)}: a key is not a name")
        key, value = key_node.value, _build(value_node)
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load(text: str) -> Any:
    """The document of a params file's text, scalars typed as rcl types them.  Raises
    ParamsError (without the file name; the caller adds it) or yaml.YAMLError."""
    loader = _RclLoader(text)
    try:
        node = loader.get_single_node()
    finally:
        loader.dispose()
    return None if node is None else _build(node)


def value(text: str) -> Any:
    """A ``-p name:=value`` / ``--set NODE:NAME=VALUE`` value as rcl reads it
    (``rcl_parse_yaml_value``): a scalar or a list, YAML flow syntax."""
    doc = load(text) if text.strip() else None
    if doc is None or isinstance(doc, dict):
        raise ParamsError(f"'{text}': expected a value or a [list]")
    return doc


class _RclDumper(yaml.SafeDumper):
    """PyYAML's safe dumper that quotes every string rcl would read as another type
    (PyYAML quotes only what YAML 1.1 reads so: ``y``, ``08`` and ``1e3`` it leaves plain)."""


def _represent_str(dumper: yaml.SafeDumper, text: str) -> yaml.ScalarNode:
    if text and scalar_value(text) == text and type(scalar_value(text)) is str:
        return dumper.represent_scalar("tag:yaml.org,2002:str", text)
    return dumper.represent_scalar("tag:yaml.org,2002:str", text, style="'")


_RclDumper.add_representer(str, _represent_str)


def dump(doc: Any) -> str:
    """YAML text of ``doc`` that rcl (and :func:`load`) reads back as ``doc``."""
    return yaml.dump(doc, Dumper=_RclDumper, sort_keys=False)
