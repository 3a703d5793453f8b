"""The launch file with the real ROS 2 `launch` (not in the PyPI wheels: skipped there;
test/test_registry.py checks the same file everywhere with stand-ins for `launch`).
Where `launch` is installed: its pytest plugins are turned off (pyproject addopts:
launch_testing's hooks do not load under the pinned pytest), and the editable install
is put in an ament index (the piezo_ament_prefix fixture of piezo_openloop.testing), so
launch_ros finds the package and its executables; DEVELOPERS.md says how to check it."""

from __future__ import annotations

import importlib.util
import os
import runpy
from pathlib import Path

import pytest

from piezo_openloop import registry

LAUNCH = Path(__file__).resolve().parents[2] / "launch" / "openloop.launch.py"

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("launch") is None or importlib.util.find_spec("launch_ros") is None,
    reason="ROS 2 'launch'/'launch_ros' are not installed (the PyPI wheels have no launch); "
    "test/test_registry.py checks the launch file with stand-ins",
)


def test_launch_file_describes_the_open_loop_graph(ros_env, piezo_ament_prefix):
    from launch import LaunchContext
    from launch_ros.actions import Node

    description = runpy.run_path(str(LAUNCH))["generate_launch_description"]()
    context = LaunchContext()
    actions = []
    for entity in description.entities:
        actions += list(entity.visit(context) or [])
    nodes = [a for a in actions if isinstance(a, Node)]
    assert [n.node_executable for n in nodes] == list(registry.start_order("open_loop"))


def test_launch_finds_every_executable_of_the_package(ros_env, piezo_ament_prefix):
    """As launch_ros resolves ``Node(package=, executable=)``: through the ament index."""
    from launch import LaunchContext
    from launch_ros.substitutions import ExecutableInPackage

    for name in registry.start_order("open_loop"):
        path = Path(ExecutableInPackage(name, "piezo_openloop").perform(LaunchContext()))
        assert path.is_file() and os.access(path, os.X_OK), path


def test_the_launch_file_runs_the_graph_to_a_complete_bag(ros_env, piezo_ament_prefix, tmp_path):
    """``ros2 launch piezo_openloop openloop.launch.py scenario:=... bag:=...`` through
    launch's LaunchService: every node started from the ament index, the launch ends
    when the run is over, and the bag holds every sample."""
    from launch import LaunchDescription, LaunchService
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    from piezo_openloop.io import load_run

    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(
        "/**/reference_generator:\n  ros__parameters:\n    pacing: lockstep\n"
        "    scenario:\n      type: step\n      amplitude_m: 40.0e-6\n      duration_s: 0.3\n",
        encoding="utf-8",
    )
    bag = tmp_path / "bag"
    service = LaunchService(argv=[])
    arguments = {"scenario": str(scenario), "bag": str(bag)}
    source = PythonLaunchDescriptionSource(str(LAUNCH))
    service.include_launch_description(
        LaunchDescription([IncludeLaunchDescription(source, launch_arguments=arguments.items())])
    )
    assert service.run() == 0
    data = load_run(bag)
    assert data.time.size == 300 and data.missing_samples == {}
    assert data.run_info["scenario"] == "scenario"
