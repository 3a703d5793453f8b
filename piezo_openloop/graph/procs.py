"""Starting and stopping node processes the way a launch file would (no ROS import).

Each node runs in its own process group (a SIGTERM to our parent would not reach it),
and is stopped with SIGINT, then SIGTERM, then SIGKILL after timeouts.  A node can never
outlive its launcher: on Linux each child asks the kernel for SIGTERM when its parent
dies (``prctl(PR_SET_PDEATHSIG)``), and exits at once if the parent is already gone.
:func:`signals_interrupt` turns SIGTERM and SIGHUP to the launcher into the same
:class:`~piezo_openloop.errors.Interrupted` as Ctrl-C, so every ``finally`` runs.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

from piezo_openloop.errors import Interrupted

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


# Looked up once in the parent: after fork() (in a process with threads, e.g. rclpy's)
# the child must not dlopen or import.
_PRCTL = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None


def _die_with_parent(parent_pid: int) -> Callable[[], None]:
    """preexec_fn: SIGTERM when the parent dies; exit if it died before we asked."""
    sigterm = int(signal.SIGTERM)

    def preexec() -> None:
        if _PRCTL is not None:
            _PRCTL(PR_SET_PDEATHSIG, sigterm, 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)

    return preexec


def start_process(
    cmd: Sequence[str],
    env: Mapping[str, str],
    log_path: str | Path | None = None,
    pass_fds: Sequence[int] = (),
) -> subprocess.Popen:
    """Start ``cmd`` in a new session (own process group); output to ``log_path``.

    The child gets SIGTERM when this process dies.  ``pass_fds`` stay open in the child
    (the domain lease: its lock then lasts until the last child is gone)."""
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL
    try:
        return subprocess.Popen(
            list(cmd),
            env=dict(env),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            pass_fds=tuple(pass_fds),
            preexec_fn=_die_with_parent(os.getpid()),
        )
    finally:
        if log_path:
            out.close()


#: how long a node may take after SIGINT: its drain until the end-of-stream came
#: through (nodes/common.py DRAIN_CAP_S, 40 s) and its flush (10 s), with margin
SIGINT_WAIT_S = 55.0


def stop_process(
    proc: subprocess.Popen, sigint_s: float = SIGINT_WAIT_S, sigterm_s: float = 5.0
) -> int:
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


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass


def stop_together(
    procs: Mapping[str, subprocess.Popen], sigint_s: float = SIGINT_WAIT_S, sigterm_s: float = 5.0
) -> dict[str, int]:
    """SIGINT to every process at once (in the given order), wait for all; SIGTERM to
    those left, wait; SIGKILL.  What :func:`stop_process` does to one, to a group whose
    members each drain and flush on their own (nodes/common.py): their exits overlap
    (Fast DDS takes about a second to leave under load; seven of them one after the
    other were most of a short run's stop)."""
    statuses: dict[str, int] = {}
    for sig, wait in ((signal.SIGINT, sigint_s), (signal.SIGTERM, sigterm_s)):
        for proc in procs.values():
            _signal_group(proc, sig)
        deadline = time.monotonic() + wait
        for name, proc in procs.items():
            if name in statuses:
                continue
            try:
                statuses[name] = proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        if len(statuses) == len(procs):
            return statuses
    for name, proc in procs.items():
        if name not in statuses:
            _signal_group(proc, signal.SIGKILL)
            statuses[name] = proc.wait()
    return statuses


def stop_all(
    procs: Mapping[str, subprocess.Popen] | Sequence[Mapping[str, subprocess.Popen]],
) -> dict[str, int]:
    """Stop every process in the given order (:func:`stop_process`), or a sequence of
    groups one after the other, each group's members together (:func:`stop_together`);
    also when a signal interrupts us meanwhile: the interruption is re-raised once all
    are gone."""
    groups = [{n: p} for n, p in procs.items()] if isinstance(procs, Mapping) else list(procs)
    statuses: dict[str, int] = {}
    pending: BaseException | None = None
    for group in groups:
        while not all(name in statuses for name in group):
            try:
                left = {n: p for n, p in group.items() if n not in statuses}
                if len(left) == 1:
                    ((name, proc),) = left.items()
                    statuses[name] = stop_process(proc)
                else:
                    statuses.update(stop_together(left))
            except KeyboardInterrupt as exc:
                pending = pending or exc
    if pending is not None:
        raise pending
    return statuses


@contextlib.contextmanager
def signals_interrupt() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in the main thread, once;
    later ones are ignored (the clean-up they interrupted finishes).  Outside the main
    thread this does nothing."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def on_signal(signum: int, frame: object) -> None:
        nonlocal raised
        if not raised:
            raised = True
            raise Interrupted(signum)

    saved = {sig: signal.signal(sig, on_signal) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.1) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` (s) passes; return its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())
