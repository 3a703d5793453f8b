"""Test-session fixtures.  Every test that touches DDS depends on ``ros_env``: loopback
discovery and a ROS_DOMAIN_ID private to this test session, for this process and every
child process it starts (they inherit os.environ).  ``ros_env``, ``piezo_graph`` and
``ros_probe`` come from the package's pytest plugin (piezo_openloop/testing, registered
by the editable install), the fixtures users get.  BLAS runs one thread (below)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# One BLAS thread for the tests and every process they start (they inherit os.environ),
# set before numpy is first imported (nothing above imports it): on a loaded machine with
# two cores, OpenBLAS's worker threads spin waiting for a core, and the least-squares
# fits of identify took 4.5 times the CPU time (28 s against 6 s for test_preset_targets'
# model, 3 times the wall time).  A value the caller set is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Test files that start node processes run first (a stable sort: the order within a
    file, and among the other files, is kept).  Under pytest-xdist (``make test``: a file
    per worker, handed out in this order) the long files then start first and the short
    in-process ones fill the end, instead of one worker running a graph file alone while
    the other has finished."""
    ros_files = {item.path for item in items if item.get_closest_marker("ros")}
    items.sort(key=lambda item: item.path not in ros_files)


@pytest.fixture(scope="session")
def staircase_graph(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory):
    """One node-graph run shared by the tests that look at such a run from different
    sides, in test/ros and test/diagnose (a graph run costs seconds of process start-up,
    discovery and shutdown): the default configuration (every stage on, the bimorph
    models), the staircase scenario at 0.5 s per level (20, 60, 100, 40 um: 2100
    samples), lockstep pacing, one sample per message, every node its own process, a
    sqlite3 bag.
    Returns (resolved run, GraphResult)."""
    from piezo_openloop.graph.launcher import run_graph
    from piezo_openloop.graph.runconfig import resolve_run

    gen = {"pacing": "lockstep", "scenario": {"dwell_s": 0.5, "duration_s": 2.1}}
    run = resolve_run("default", "staircase", {"reference_generator": gen})
    bag = tmp_path_factory.mktemp("staircase_graph") / "bag"
    return run, run_graph(run, bag, scenario_name="staircase", storage="sqlite3")


def _yan9a_candidates() -> list[Path]:
    """Where the measured records are looked for: ``$PIEZO_OPENLOOP_SHARED_DATA/yan9a``
    when that is set, else ``../shared/data/yan9a`` beside the repository (where CI
    places them)."""
    env = os.environ.get("PIEZO_OPENLOOP_SHARED_DATA")
    if env:
        return [Path(env) / "yan9a"]
    return [Path(__file__).resolve().parents[1].parent / "shared" / "data" / "yan9a"]


@pytest.fixture(scope="session")
def yan9a_dir() -> Path:
    """The folder of the measured records (yan9a/DiscreteBacklashOperator, MIT:
    ``model.csv``, ``test.csv``).  Missing, the test is skipped, except in CI
    (``CI=true``, which has ``../shared``): there it fails, so that a CI run never passes
    without the real-data tests."""
    for folder in _yan9a_candidates():
        if (folder / "model.csv").is_file() and (folder / "test.csv").is_file():
            return folder
    where = ", ".join(str(p) for p in _yan9a_candidates())
    message = f"measured data (yan9a model.csv, test.csv) not found at {where}"
    if os.environ.get("CI", "").strip().lower() == "true":
        pytest.fail(f"CI=true: {message}")
    pytest.skip(message)
