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
    from piezo_openloop.testing.ros import ros_context

    with ros_context("fault_probe") as pair:
        yield pair
