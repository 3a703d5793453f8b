"""Integration tests of a ROS 2 stack against this package's nodes: a pytest plugin.

Installed with the package and registered as the pytest plugin ``piezo_openloop``
(entry point ``pytest11``, setup.py), so a test in any project that has this package
installed gets its fixtures without a conftest (``-p no:piezo_openloop`` turns it off):

``ros_env`` (session)
    Loopback discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) and a ROS_DOMAIN_ID
    reserved for this test session (:mod:`piezo_openloop.graph.rosenv`), set in
    ``os.environ`` for the test process and every process it starts; the environment
    is yielded.
``piezo_graph``
    :class:`~piezo_openloop.testing.graph.PiezoGraphs`: ``start(...)`` starts a run's
    node graph, or the nodes of it a test names (e.g. every node but
    ``plant_simulator``, for the user's own hardware stand-in), each a real process in
    the session's domain, and returns a :class:`~piezo_openloop.testing.graph.GraphRun`
    (wait, stop, the run's bag as :class:`~piezo_openloop.io.RunData`, the offline
    chain's run of the same configuration, ``assert_matches_offline``); ``run(...)``
    starts and waits.  Every process it started is stopped when the test ends, passed
    or failed (a failing assertion, an exception, KeyboardInterrupt: pytest tears the
    fixture down at the end of the session then).
``ros_probe``
    :class:`~piezo_openloop.testing.ros.RosProbe`: an rclpy node in the test process,
    spun by a background thread, with ``publisher(signal)`` and ``reader(signal)`` for
    the signals of the signal table (:mod:`piezo_openloop.signals`) in the package's
    QoS and wire form (:mod:`piezo_openloop.nodes.blocks`).

Importing this package or the plugin imports no ROS module: rclpy is imported by the
fixtures that need it.  README "Testing your stack against these nodes" has an example.
"""

from __future__ import annotations

__all__ = ["GraphRun", "PiezoGraphs"]


def __getattr__(name: str) -> object:
    # lazily: pytest loads the plugin before any conftest, and numpy (which the graph
    # module imports) must not be imported before a conftest has set its environment
    if name in __all__:
        from piezo_openloop.testing import graph

        return getattr(graph, name)
    raise AttributeError(name)
