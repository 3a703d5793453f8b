"""The launch file with the real ROS 2 `launch` (not in the PyPI wheels: skipped there;
test/test_registry.py checks the same file everywhere with stand-ins for `launch`)."""

from __future__ import annotations

import importlib.util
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


def test_launch_file_describes_the_open_loop_graph(ros_env):
    from launch import LaunchContext
    from launch_ros.actions import Node

    description = runpy.run_path(str(LAUNCH))["generate_launch_description"]()
    context = LaunchContext()
    actions = []
    for entity in description.entities:
        actions += list(entity.visit(context) or [])
    nodes = [a for a in actions if isinstance(a, Node)]
    assert [n.node_executable for n in nodes] == list(registry.start_order("open_loop"))
