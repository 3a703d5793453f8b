"""Fixtures for tests over real DDS: a probe node in the test process (after ros_env).
The shared graph run, staircase_graph, is in test/conftest.py (diagnose reads it too)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest


@pytest.fixture(scope="session")
def probe_node(ros_env: dict[str, str]) -> Iterator[object]:
    """An rclpy node in the test process, to look at the ROS graph (not spun)."""
    from piezo_openloop.testing.ros import ros_context

    with ros_context("test_probe") as (node, _):
        yield node
