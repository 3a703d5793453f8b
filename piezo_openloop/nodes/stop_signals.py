"""A node process's stop signals (no ROS import): :class:`StopFlag` while the node runs
(the first SIGINT/SIGTERM/SIGHUP lets it drain and flush), :func:`ignore_stop_signals`
once its status is decided (nodes/common.py ``run_nodes``)."""

from __future__ import annotations

import signal

from piezo_openloop.graph.procs import STOP_SIGNALS

#: after its first stop signal (drain, flush: nodes/common.py), and again after its
#: clean-up, how long a node process may take to exit at most (s; SIGALRM)
EXIT_DEADLINE_S = 70


class StopFlag:
    """Set by SIGINT/SIGTERM/SIGHUP in place of rclpy's handler, so that a node can finish
    its work (flush what it published, drain a bag) before the context goes down.  The
    first signal also arms an alarm: a node whose clean-up hangs is ended by SIGALRM
    ``deadline_s`` later (a node never outlives its launcher for long)."""

    def __init__(self, deadline_s: int = EXIT_DEADLINE_S) -> None:
        self.set = False
        self.signum = 0
        self.deadline_s = deadline_s
        for sig in STOP_SIGNALS:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, frame) -> None:
        if not self.set:
            signal.alarm(self.deadline_s)
        self.set = True
        self.signum = signum


def ignore_stop_signals(deadline_s: int = EXIT_DEADLINE_S) -> None:
    """The node's work is done and its status decided: a stop signal from now on is
    ignored, so that it cannot replace the status.  Python puts back the default
    handlers when it finalizes, and Fast DDS's teardown after that can take seconds
    under load: a second Ctrl-C, or launch's SIGINT at the run's end arriving after a
    first stop, killed three nodes of a launched run with -2 (measured with the real
    ``ros2 launch``).  A handler of SIG_IGN survives finalization; SIGALRM
    ``deadline_s`` later still ends an exit that hangs (and launch's SIGKILL)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    signal.alarm(deadline_s)


__all__ = ["EXIT_DEADLINE_S", "STOP_SIGNALS", "StopFlag", "ignore_stop_signals"]
