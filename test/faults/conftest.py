"""Fixtures of the fault tests (helpers in fault_procs.py)."""

from __future__ import annotations

import pytest

from piezo_openloop.graph.rosenv import LEASED_ENV


@pytest.fixture
def own_domain_env(ros_env: dict[str, str]) -> dict[str, str]:
    """Loopback, and no ROS_DOMAIN_ID: a launcher started with it reserves its own."""
    env = dict(ros_env)
    env.pop("ROS_DOMAIN_ID", None)
    env.pop(LEASED_ENV, None)
    return env


@pytest.fixture(scope="module")
def probe(ros_env: dict[str, str]):
    """An rclpy node in the test process, with its own executor, to talk to nodes."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("fault_probe", namespace="/test", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
