"""The pytest plugin (entry point ``pytest11``: ``piezo_openloop``): fixtures
``ros_env``, ``piezo_graph`` and ``ros_probe`` (documented in
:mod:`piezo_openloop.testing`).  pytest loads it before any conftest: it imports
neither ROS nor numpy at import time (a conftest may set OPENBLAS_NUM_THREADS first)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

from piezo_openloop.graph.rosenv import LEASED_ENV, apply_to_environ, reserve_domain_id

if TYPE_CHECKING:
    from piezo_openloop.testing.graph import PiezoGraphs

_SAVED = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", LEASED_ENV)


@pytest.fixture(scope="session")
def ros_env() -> Iterator[dict[str, str]]:
    """Reserve a private domain id for the session, loopback discovery; yield the
    environment for child processes (os.environ is restored afterwards)."""
    lease = reserve_domain_id()
    saved = {k: os.environ.get(k) for k in _SAVED}
    apply_to_environ(lease)
    try:
        yield dict(os.environ)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        lease.release()


@pytest.fixture
def piezo_graph(
    ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[PiezoGraphs]:
    """Start node graphs (``piezo_graph.start(...)``, ``piezo_graph.run(...)``); every
    process is stopped at teardown, however the test ended."""
    from piezo_openloop.testing.graph import PiezoGraphs

    graphs = PiezoGraphs(tmp_path_factory.mktemp("piezo_graph"))
    try:
        yield graphs
    finally:
        graphs.stop_all()


@pytest.fixture
def ros_probe(ros_env: dict[str, str]) -> Iterator[object]:
    """An rclpy node in the test process on a background executor thread, with
    publishers and readers for the signals; destroyed at teardown."""
    from piezo_openloop.testing.ros import RosProbe

    with RosProbe("piezo_test_probe") as probe:
        yield probe


@pytest.fixture(scope="session")
def piezo_ament_prefix(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The ament prefix that holds piezo_openloop, on AMENT_PREFIX_PATH for the session
    (``ros2 launch``, launch_ros ``Node(package="piezo_openloop")``): the install space
    it is found in, or for an editable install (``make install``) a prefix made for it
    (:func:`piezo_openloop.testing.ament.make_ament_prefix`); yields the prefix."""
    from piezo_openloop.testing.ament import (
        installed_prefix,
        make_ament_prefix,
        prepend_ament_prefix,
    )

    found = installed_prefix()
    if found is not None:
        yield found
        return
    saved = os.environ.get("AMENT_PREFIX_PATH")
    prefix = make_ament_prefix(tmp_path_factory.mktemp("ament_prefix"))
    prepend_ament_prefix(prefix)
    try:
        yield str(prefix)
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
