"""Issue 15 item 2: what the recorder has flushed (every BagRecorder.FLUSH_PERIOD_S)
survives a SIGKILL; every command that meets the unfinalized bag says to run
``piezo-openloop reindex``, which makes it a bag that rosbags and every command read."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from fault_procs import CLI, NODE
from rosbags.rosbag2 import Reader

from piezo_openloop.graph.procs import start_process, wait_until
from piezo_openloop.io import load_run
from piezo_openloop.io.reindex import read_mcap_records, read_sqlite_records
from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp

pytestmark = pytest.mark.ros

N = 200  # samples per topic


def recovered(bag, topic):
    files = list(bag.glob("*.mcap")) + list(bag.glob("*.db3"))
    if not files:
        return 0
    read = read_mcap_records if files[0].suffix == ".mcap" else read_sqlite_records
    try:
        return sum(1 for t, _, _ in read(files[0]).messages if t == topic)
    except Exception:  # the file is being written
        return 0


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_killed_recorder_loses_nothing_flushed_and_reindex_repairs(
    storage, probe, ros_env, tmp_path
):
    from sensor_msgs.msg import JointState

    node, _ = probe
    bag = tmp_path / "bag"
    cmd = [*NODE, "recorder", "--ros-args", "-p", f"bag_path:={bag}", "-p", f"storage:={storage}"]
    cmd += ["-p", "samples_per_message:=1"]  # JointState per sample
    log = tmp_path / "recorder.log"
    proc = start_process(cmd, ros_env, log)
    pubs = {
        s: node.create_publisher(JointState, f"/piezo/{s}", SAMPLE_QOS)
        for s in ("reference", "displacement")
    }
    try:
        assert wait_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 120)
        msg = JointState()
        msg.name = ["tip"]
        for k in range(N):
            set_stamp(msg.header.stamp, 10**9 + k * 10**6)
            msg.position = [k * 1e-7]
            for pub in pubs.values():
                pub.publish(msg)
        # no timing: wait (hang guard only) until the flush put every sample on disk
        assert wait_until(lambda: recovered(bag, "/piezo/displacement") == N, 120), log.read_text()
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        for pub in pubs.values():
            node.destroy_publisher(pub)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert not (bag / "metadata.yaml").exists()
    if storage == "mcap":  # unfinalized: refused with the way out, one line, exit 2
        out = subprocess.run(
            [*CLI, "compare", str(bag), "--baseline", str(bag)],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 2 and "Traceback" not in out.stderr
        assert f"piezo-openloop reindex {bag}" in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1
    out = subprocess.run(
        [*CLI, "reindex", str(bag)], env=ros_env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    with Reader(bag) as reader:  # rosbags reads it as a bag
        counts = {t: i.msgcount for t, i in reader.topics.items()}
    assert counts["/piezo/displacement"] == N and counts["/piezo/reference"] == N
    run = load_run(bag)
    assert run.time.size == N and run.run_info  # the run-information record survived
    assert run.displacement[-1] == pytest.approx((N - 1) * 1e-7)
