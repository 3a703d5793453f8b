"""ament_python build for piezo_openloop (colcon build, or pip install for the CLI)."""

import ast
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "piezo_openloop"


def node_executables() -> dict[str, str]:
    """Executable -> module:function of every node, read from the registry's table
    (piezo_openloop/registry.py, the literal ``name=`` and ``entry_point=`` of each
    ``NodeInfo(...)``) without importing the package, so a build needs no numpy."""
    tree = ast.parse(Path(__file__).with_name(PACKAGE).joinpath("registry.py").read_text())
    out = {}
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "NodeInfo":
            kw = {k.arg: k.value for k in call.keywords}
            out[ast.literal_eval(kw["name"])] = ast.literal_eval(kw["entry_point"])
    if not out:
        raise RuntimeError("no NodeInfo entries found in piezo_openloop/registry.py")
    return out


def _version() -> str:
    namespace: dict[str, str] = {}
    with open(f"{PACKAGE}/__init__.py", encoding="utf-8") as f:
        for line in f:
            if line.startswith("__version__"):
                exec(line, namespace)
    return namespace["__version__"]


setup(
    name=PACKAGE,
    version=_version(),
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/plants", glob("config/plants/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/models", glob("config/models/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    # io/RunInfo.msg: a link to piezo_openloop_interfaces/msg/RunInfo.msg (copied on install)
    package_data={PACKAGE: ["data/*.yaml", "io/RunInfo.msg"]},
    include_package_data=False,
    install_requires=["setuptools", "numpy", "scipy", "PyYAML", "rosbags", "matplotlib"],
    zip_safe=True,
    maintainer="piezo_openloop maintainers",
    maintainer_email="maintainers@piezo-openloop.invalid",
    description="Sensorless precision positioning of piezoelectric actuators (ROS 2).",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [f"{n} = {entry}" for n, entry in node_executables().items()]
        + [f"piezo-openloop = {PACKAGE}.cli.main:main"],
        # the pytest plugin of piezo_openloop.testing: fixtures for users' integration tests
        "pytest11": [f"{PACKAGE} = {PACKAGE}.testing.plugin"],
    },
)
