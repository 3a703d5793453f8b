"""Fixtures for tests over real DDS: a probe node in the test process (after ros_env)."""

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


@pytest.fixture(scope="session")
def staircase_graph(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One node-graph run shared by the tests that look at such a run from different
    sides (a graph run costs seconds of process start-up, discovery and shutdown): the
    default configuration (every stage on, the bimorph models), the staircase scenario
    at 0.5 s per level (20, 60, 100, 40 um: 2100 samples), lockstep pacing, one sample
    per message, every node its own process, a sqlite3 bag.
    Returns (resolved run, GraphResult)."""
    from piezo_openloop.graph.launcher import run_graph
    from piezo_openloop.graph.runconfig import resolve_run

    gen = {"pacing": "lockstep", "scenario": {"dwell_s": 0.5, "duration_s": 2.1}}
    run = resolve_run("default", "staircase", {"reference_generator": gen})
    bag = tmp_path_factory.mktemp("staircase_graph") / "bag"
    return run, run_graph(run, bag, scenario_name="staircase", storage="sqlite3")
