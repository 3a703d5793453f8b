"""A node process's exit status is its own, whatever stop signals come after the first
(issue 25, Ctrl-C of `ros2 launch`): with the real launch, a Ctrl-C the launch process
did not see, then launch's SIGINT at the run's end, killed three nodes with -2 while they
exited (Python restores the default handlers when it finalizes).  Once a node's status
is decided it ignores stop signals (nodes/stop_signals.py ``ignore_stop_signals``).
And a node stopped before its first sample still takes the samples in flight to it."""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until

pytestmark = pytest.mark.ros

AFTER_RUN_NODES = """
import signal
from piezo_openloop.nodes.common import run_nodes

def refused():
    raise ValueError("refused at start-up")

status = run_nodes([refused], ["node"])
ignored = [signal.getsignal(s) is signal.SIG_IGN for s in (signal.SIGINT, signal.SIGTERM,
           signal.SIGHUP)]
print(status, ignored, signal.alarm(0) > 0)
"""


def test_after_run_nodes_stop_signals_are_ignored_and_the_exit_is_bounded(ros_env):
    out = subprocess.run(
        [sys.executable, "-c", AFTER_RUN_NODES],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == "2 [True, True, True] True"


def test_a_stream_of_sigints_during_the_exit_leaves_status_0(ros_env, tmp_path):
    """SIGINT, then SIGINT again and again until the process is gone (a user's repeated
    Ctrl-C; launch's own SIGINT after the terminal's): the node still exits 0."""
    log = tmp_path / "plant.log"
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", "plant_simulator", "--ros-args"]
    proc = start_process([*cmd, "-p", "preset:=bimorph"], ros_env, log)
    try:
        assert wait_until(lambda: "plant preset" in log.read_text(errors="replace"), 120), (
            log.read_text(errors="replace")
        )
        while proc.poll() is None:
            try:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=0.005)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        assert proc.returncode == 0, log.read_text(errors="replace")
    finally:
        stop_process(proc)


def test_a_node_stopped_before_its_first_sample_takes_the_run_in_flight(
    ros_env, ros_probe, tmp_path
):
    """Ctrl-C of a launch at load reached hysteresis_inverse before the run's first
    sample: it exited at once and none of the 3870 samples in flight reached the bag.
    A stopped node whose input has a publisher waits for the end-of-stream (at most
    END_DRAIN_S): the samples that come after the SIGINT go through, then it exits 0."""
    log = tmp_path / "shaper.log"
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", "input_shaper", "--ros-args"]
    for p in ("enabled:=false", "samples_per_message:=1", "upstream_node:=/test/piezo_test_probe"):
        cmd += ["-p", p]
    reference = ros_probe.publisher("reference")
    shaped = ros_probe.reader("shaped_reference")
    fed: list[str] = []  # the shaper's own view: it sees the probe's publisher

    def on_diagnostics(msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith("input_shaper") and values.get("input_publishers"):
                fed.append(values["input_publishers"])

    from diagnostic_msgs.msg import DiagnosticArray

    diag = ros_probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    proc = start_process(cmd, ros_env, log)
    try:
        assert wait_until(lambda: reference.subscription_count() >= 1, 120), log.read_text()
        # discovery is not symmetric: under load the probe saw the shaper's subscription
        # while the shaper did not yet see the probe's publisher, and (rightly) exited
        # at once on the SIGINT, seeing nothing that could feed it
        assert wait_until(lambda: any(n != "0" for n in fed), 120), (fed, log.read_text())
        proc.send_signal(signal.SIGINT)  # before any sample of the run
        stopping = "stopping: waiting for the end of the stream"
        assert wait_until(lambda: stopping in log.read_text() or proc.poll() is not None, 120)
        assert proc.poll() is None, log.read_text()  # it waits for the run in flight
        stamps = 10**9 + 10**6 * np.arange(50, dtype=np.int64)
        reference.publish(stamps, ["tip"], 1e-6 * np.arange(50.0).reshape(-1, 1))
        reference.publish_end(int(stamps[-1]))
        assert proc.wait(timeout=120) == 0, log.read_text()
        assert shaped.wait_for_end(30)
        assert np.array_equal(shaped.stamps, stamps)
    finally:
        stop_process(proc)
        ros_probe.node.destroy_subscription(diag)
