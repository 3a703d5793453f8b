"""Issue 15 item 7: a lockstep reference generator whose plant never answers stops after
``completion_timeout_s`` with a message and status 1; stopped by a signal before the end,
it says so and exits 1 too."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from fault_procs import NODE

from piezo_openloop.graph.procs import start_process, wait_until

pytestmark = pytest.mark.ros

GENERATOR = [*NODE, "reference_generator", "--ros-args", "-p", "pacing:=lockstep"]
GENERATOR += ["-p", "wait_for_subscribers:=0", "-p", "settle_s:=0.0"]


def test_lockstep_generator_without_displacement_times_out(ros_env):
    out = subprocess.run(
        [*GENERATOR, "-p", "completion_timeout_s:=1.0"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=300,  # hang guard
    )
    assert out.returncode == 1, out.stderr
    assert "no displacement for" in out.stderr and "completion_timeout_s" in out.stderr


def test_interrupted_generator_exits_non_zero(ros_env, tmp_path):
    log = tmp_path / "generator.log"
    proc = start_process([*GENERATOR, "-p", "completion_timeout_s:=600.0"], ros_env, log)
    assert wait_until(lambda: "publishing from" in log.read_text(), 120.0), log.read_text()
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=120) == 1
    assert "stopped before the end" in log.read_text()
