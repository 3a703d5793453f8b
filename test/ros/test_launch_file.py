"""The launch file, where ROS 2 `launch` is importable (not with the PyPI wheels)."""

from __future__ import annotations

import importlib.util
import runpy
from pathlib import Path

import pytest

LAUNCH = Path(__file__).resolve().parents[2] / "launch" / "openloop.launch.py"

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("launch") is None or importlib.util.find_spec("launch_ros") is None,
    reason="ROS 2 'launch'/'launch_ros' are not installed (the PyPI wheels have no launch); "
    "piezo-openloop run starts the same nodes here",
)


def test_launch_file_describes_the_seven_nodes(ros_env):
    from launch_ros.actions import Node

    description = runpy.run_path(str(LAUNCH))["generate_launch_description"]()
    nodes = [a for a in description.entities if isinstance(a, Node)]
    assert len(nodes) == 7
