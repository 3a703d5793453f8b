"""The folder layout is the architecture: each package imports only from the packages
below it (README "Layout"), never upward and never in a circle."""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "piezo_openloop"

# Lowest first.  A module may import from its own package and from those before it.
LAYERS = (
    "__init__",
    "errors",
    "signals",
    "core",
    "params",
    "registry",
    "plant",
    "io",
    "graph",
    "identify",
    "diagnose",
    "compare",
    "workflows",
    "calibrate",
    "nodes",
    "cli",
    "testing",
)
NO_ROS = ("core", "plant", "params", "registry", "signals", "errors", "io", "graph", "calibrate")


@cache  # each file is parsed once for the three tests below
def imports_of(path: Path) -> frozenset[str]:
    """Every module ``path`` imports (at the top and inside functions), absolute names."""
    module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = module.rsplit(".", 1)[0] if path.name != "__init__.py" else module[:-9]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)
    return frozenset(out)


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "piezo_openloop":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_top_level_module_and_package_has_a_layer():
    top = {p.stem if p.suffix == ".py" else p.name for p in PACKAGE.iterdir()}
    top -= {"__pycache__", "__main__"}
    assert top <= set(LAYERS), top - set(LAYERS)


def test_no_import_runs_upward():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        own = layer_of(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
        rank = LAYERS.index(own)
        for name in imports_of(path):
            target = layer_of(name)
            if target is None or target == own:
                continue
            if target in LAYERS and LAYERS.index(target) > rank:
                upward.append(f"{path.relative_to(PACKAGE.parent)} imports {name}")
    assert not upward, "\n".join(sorted(upward))


def test_the_lower_layers_do_not_import_rclpy():
    found = []
    for layer in NO_ROS:
        paths = [PACKAGE / f"{layer}.py"] if (PACKAGE / f"{layer}.py").exists() else []
        paths += list((PACKAGE / layer).rglob("*.py")) if (PACKAGE / layer).is_dir() else []
        for path in paths:
            names = imports_of(path)
            bad = {n for n in names if n.split(".")[0] in ("rclpy", "sensor_msgs", "std_msgs")}
            if bad:
                found.append(f"{path.relative_to(PACKAGE.parent)}: {sorted(bad)}")
    assert not found, found


def test_no_circle_between_modules():
    """Within a package too: no two modules import each other, directly or round about."""
    graph: dict[str, set[str]] = {}
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        name = name[:-9] if name.endswith(".__init__") else name
        modules[name] = path
    for name, path in modules.items():
        graph[name] = {m for m in imports_of(path) if m in modules and m != name}
    # a package's __init__ re-exporting its modules is not a circle
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    seen: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        seen[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if seen.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in seen:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        seen[node] = 2
        return None

    for node in sorted(graph):
        if node not in seen:
            cycle = visit(node)
            assert cycle is None, " -> ".join(cycle)
