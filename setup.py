"""ament_python build for piezo_openloop (colcon build, or pip install for the CLI)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "piezo_openloop"

NODES = [
    "reference_generator",
    "input_shaper",
    "creep_compensator",
    "hysteresis_inverse",
    "actuator_driver",
    "plant_simulator",
    "recorder",
]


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
        (f"share/{PACKAGE}/msg_defs", glob("msg_defs/*.msg")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    package_data={PACKAGE: ["data/*.yaml"]},
    include_package_data=False,
    install_requires=["setuptools", "numpy", "scipy", "PyYAML", "rosbags", "matplotlib"],
    zip_safe=True,
    maintainer="piezo_openloop maintainers",
    maintainer_email="maintainers@piezo-openloop.invalid",
    description="Sensorless precision positioning of piezoelectric actuators (ROS 2).",
    license="Apache-2.0",
    python_requires=">=3.10",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{n} = {PACKAGE}.nodes.{n}:main" for n in NODES]
        + [f"piezo-openloop = {PACKAGE}.cli.main:main"],
    },
)
