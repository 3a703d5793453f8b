"""Issue 15 item 5: a run never mixes with another graph on its domain.  Two launchers
on one user-set ROS_DOMAIN_ID: the second refuses (the domain lock); a publisher the run
did not start on one of its topics: the run refuses to start, or stops once discovery
finds the publisher (status 2 either way), naming it."""

from __future__ import annotations

import subprocess

import pytest
from fault_procs import CLI

from piezo_openloop.graph.rosenv import LEASED_ENV, reserve_domain_id
from piezo_openloop.nodes.common import SAMPLE_QOS

pytestmark = pytest.mark.ros

SHORT_RUN = ["--set", "*:sample_rate_hz=100"]
# Discovery of the stray publisher takes 1-4 s here, the default scenario 2 s: the run
# is refused at the start or stopped at the check once a second when the publisher
# appears, so a run long enough to outlast discovery ends there, at the same cost.
OUTLASTS_DISCOVERY = [*SHORT_RUN, "--set", "reference_generator:scenario.duration_s=60"]


def test_second_launcher_on_a_taken_domain_refuses(tmp_path, own_domain_env):
    lease = reserve_domain_id()  # as a first run on this id would hold it
    env = {**own_domain_env, "ROS_DOMAIN_ID": str(lease.domain_id)}
    try:
        out = subprocess.run(
            [*CLI, "run", "--bag", str(tmp_path / "bag"), *SHORT_RUN],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        lease.release()
    assert out.returncode == 2, out.stderr
    assert f"ROS_DOMAIN_ID={lease.domain_id} is in use" in out.stderr
    assert not (tmp_path / "bag").exists()


def test_run_refuses_a_foreign_publisher_on_its_topics(probe, ros_env, tmp_path):
    from sensor_msgs.msg import JointState

    node, _ = probe
    assert ros_env.get(LEASED_ENV) == ros_env["ROS_DOMAIN_ID"]  # the session's domain
    stray = node.create_publisher(JointState, "/piezo/displacement", SAMPLE_QOS)
    try:
        out = subprocess.run(
            [*CLI, "run", "--bag", str(tmp_path / "bag"), *OUTLASTS_DISCOVERY],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=600,  # hang guard
        )
    finally:
        node.destroy_publisher(stray)
    assert out.returncode == 2, out.stderr
    assert "publishers this graph did not start" in out.stderr, out.stderr
    assert "/test/fault_probe" in out.stderr  # named
