"""Starting and stopping node processes the way a launch file would (no ROS import).

Each node runs in its own process group (a SIGTERM to our parent would not reach it),
and is stopped with SIGINT, then SIGTERM, then SIGKILL after timeouts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path


def start_process(
    cmd: Sequence[str], env: Mapping[str, str], log_path: str | Path | None = None
) -> subprocess.Popen:
    """Start ``cmd`` in a new session (own process group); output to ``log_path``."""
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL
    try:
        return subprocess.Popen(
            list(cmd),
            env=dict(env),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    finally:
        if log_path:
            out.close()


def stop_process(proc: subprocess.Popen, sigint_s: float = 10.0, sigterm_s: float = 5.0) -> int:
    """SIGINT, wait; SIGTERM, wait; SIGKILL.  Returns the exit status."""
    for sig, wait in ((signal.SIGINT, sigint_s), (signal.SIGTERM, sigterm_s)):
        if proc.poll() is not None:
            return proc.returncode
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            return proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return proc.wait()


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.1) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` (s) passes; return its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())
