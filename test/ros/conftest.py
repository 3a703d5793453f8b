"""Fixtures for tests over real DDS: a probe node in the test process (after ros_env).
The shared graph run, staircase_graph, is in test/conftest.py (diagnose reads it too)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest


@pytest.fixture(scope="session")
def probe_node(ros_env: dict[str, str]) -> Iterator[object]:
    """An rclpy node in the test process, to look at the ROS graph."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("test_probe", namespace="/test", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
