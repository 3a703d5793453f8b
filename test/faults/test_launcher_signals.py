"""Issue 15 item 1: SIGTERM and SIGHUP to ``piezo-openloop run`` stop the graph like
Ctrl-C (upstream first, bag finalized, a message, status 128 + N, and since issue 26
item 4 every sample the generator published is in the bag on every chain topic); when
the launcher is killed outright its nodes die with it, and its domain stays reserved
until the last of them is gone."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from fault_procs import (
    assert_every_published_sample_recorded,
    environ_of,
    pids_with,
    published_before_stop,
    start_cli,
)
from rosbags.rosbag2 import Reader

from piezo_openloop.graph.procs import wait_until
from piezo_openloop.graph.rosenv import lock_domain_id

pytestmark = pytest.mark.ros

N_NODES = 7
# A long realtime run at a low rate: still running when the signal comes.
LONG_RUN = ["--pacing", "realtime", "--set", "*:sample_rate_hz=100"]
LONG_RUN += ["--set", "reference_generator:scenario.duration_s=300"]


def start_long_run(tmp_path, env, single_process=False):
    bag = tmp_path / "bag"
    logs = tmp_path / "bag_logs"
    args = ["run", "--bag", str(bag), *LONG_RUN] + (["--single-process"] if single_process else [])
    proc = start_cli(args, env, tmp_path / "cli.log")
    marker = str(logs)
    n_procs = 1 if single_process else N_NODES
    ok = wait_until(lambda: len(pids_with(marker)) == n_procs or proc.poll() is not None, 120)
    assert ok and proc.poll() is None, (tmp_path / "cli.log").read_text()
    # the reference generator publishes once its subscribers match
    generator_log = logs / ("graph.log" if single_process else "reference_generator.log")
    assert wait_until(lambda: "publishing from" in generator_log.read_text(), 120)
    return proc, bag, marker


@pytest.mark.parametrize(
    "sig, single_process", [(signal.SIGTERM, False), (signal.SIGHUP, True)], ids=["TERM", "HUP"]
)
def test_sigterm_and_sighup_stop_the_graph_like_ctrl_c(
    sig, single_process, tmp_path, own_domain_env
):
    proc, bag, marker = start_long_run(tmp_path, own_domain_env, single_process)
    domain = int(environ_of(pids_with(marker)[0])["ROS_DOMAIN_ID"])
    wait_until(lambda: False, 1.0)  # let some samples through
    os.kill(proc.pid, sig)
    try:
        status = proc.wait(timeout=180)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    out = (tmp_path / "cli.log").read_text()
    assert status == 128 + sig, out
    assert f"interrupted ({sig.name})" in out and "Traceback" not in out
    assert pids_with(marker) == [], "node processes outlived the launcher"
    assert (bag / "metadata.yaml").is_file(), "bag not finalized"
    with Reader(bag) as reader:
        counts = {t: i.msgcount for t, i in reader.topics.items()}
    assert counts["/piezo/reference"] > 0
    # issue 26 item 4: the stop drains, no sample in flight is lost on any chain topic
    log = tmp_path / "bag_logs" / ("graph.log" if single_process else "reference_generator.log")
    assert_every_published_sample_recorded(bag, published_before_stop(log.read_text()))
    lease = lock_domain_id(domain)  # released once everything is gone
    assert lease is not None
    lease.release()


def test_killed_launcher_takes_its_nodes_and_holds_the_domain_until_they_are_gone(
    tmp_path, own_domain_env
):
    proc, _, marker = start_long_run(tmp_path, own_domain_env)
    domain = int(environ_of(pids_with(marker)[0])["ROS_DOMAIN_ID"])
    assert lock_domain_id(domain) is None  # reserved while the run lives
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    while True:  # hang guard below; the order of the checks makes this race-free
        lease = lock_domain_id(domain)
        if lease is not None:
            # the lock came free: then no node may still be running
            assert pids_with(marker) == [], "domain released while a node still runs"
            lease.release()
            break
        assert wait_until(lambda: False, 0.2) is False
        assert proc.returncode is not None
        if not pids_with(marker):
            continue  # the last node is gone: the next attempt must get the lock
        # hang guard: nodes must die with the launcher (SIGTERM, SIGALRM after 30 s)
        assert wait_until(lambda: not pids_with(marker), 120), "nodes outlived the launcher"
