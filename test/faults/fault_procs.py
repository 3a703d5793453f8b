"""Helpers of the fault tests (``import fault_procs``): real processes (the CLI, nodes),
real signals, real bags.

Node processes are found through /proc by a marker in their command line (the run's
log folder), so a test can say that none is left."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from piezo_openloop.graph.procs import start_process

CLI = [sys.executable, "-m", "piezo_openloop.cli.main"]
NODE = [sys.executable, "-m", "piezo_openloop.nodes"]


def pids_with(marker: str) -> list[int]:
    """Live processes (not zombies) whose command line contains ``marker``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if marker in cmdline and state != "Z":
            found.append(int(entry.name))
    return found


def environ_of(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(item.decode().partition("=")[::2] for item in raw if b"=" in item)


def start_cli(args: Sequence[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    """``piezo-openloop ARGS`` in its own process group, output to ``log``."""
    return start_process([*CLI, *args], env, log)


def published_before_stop(log_text: str) -> int:
    """How many samples the generator published, from its ``stopped before the end: X
    of N samples published`` or ``X published`` line (-1 when neither is there)."""
    import re

    found = re.findall(r"(\d+) of \d+ samples published|(\d+) published\)", log_text)
    if not found:
        return -1
    a, b = found[-1]
    return int(a or b)


def assert_every_published_sample_recorded(bag: Path, published: int) -> None:
    """The bag holds every sample the generator published on every chain topic, and
    nothing of the run is missing (the end-of-run ramp aside)."""
    from piezo_openloop.io import load_run

    data = load_run(bag)
    assert published > 0
    assert data.time.size == published, (data.time.size, published)
    assert data.missing_samples == {}, data.missing_samples
    for name in ("reference", "shaped_reference", "creep_compensated_reference"):
        assert getattr(data, name) is not None, name
    assert data.displacement is not None and data.drive_voltage is not None
