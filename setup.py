"""ament_python build for piezo_openloop (colcon build, or pip install for the CLI)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "piezo_openloop"

# executable -> module:function (the three compensator stages share one adapter module)
NODES = {
    "reference_generator": "reference_generator:main",
    "input_shaper": "stage:input_shaper",
    "creep_compensator": "stage:creep_compensator",
    "hysteresis_inverse": "stage:hysteresis_inverse",
    "actuator_driver": "actuator_driver:main",
    "plant_simulator": "plant_simulator:main",
    "recorder": "recorder:main",
    "pi_controller": "pi_controller:main",
}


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
    entry_points={
        "console_scripts": [f"{n} = {PACKAGE}.nodes.{module}" for n, module in NODES.items()]
        + [f"piezo-openloop = {PACKAGE}.cli.main:main"],
    },
)
