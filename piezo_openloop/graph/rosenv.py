"""DDS environment for every process this package starts: loopback only, and a
ROS_DOMAIN_ID of its own.  No rclpy import (set the environment before rclpy.init).

:func:`reserve_domain_id` takes a domain id that no other cooperating process on this
machine holds (an advisory lock file per id), so two test sessions or two demo runs
never see each other's nodes.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

LOCALHOST_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
# Fast DDS maps domain ids to UDP ports; 0..101 are safe on Linux.  Stay clear of 0.
DOMAIN_RANGE = (10, 101)


@dataclass
class DomainLease:
    """A reserved domain id; the lock is held until :meth:`release` (or process exit)."""

    domain_id: int
    _file: IO[str] | None = field(default=None, repr=False)

    def release(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """``base`` (default os.environ) with loopback discovery and this domain id."""
        env = dict(os.environ if base is None else base)
        env.update(LOCALHOST_ENV)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        return env


def _lock_dir() -> Path:
    d = Path(tempfile.gettempdir()) / "piezo_openloop_domains"
    d.mkdir(mode=0o777, exist_ok=True)
    return d


def reserve_domain_id(rng: random.Random | None = None) -> DomainLease:
    """Reserve a free ROS_DOMAIN_ID in DOMAIN_RANGE (RuntimeError if all are taken)."""
    ids = list(range(*DOMAIN_RANGE))
    (rng or random.Random(os.getpid())).shuffle(ids)
    for domain in ids:
        f = open(_lock_dir() / f"{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return DomainLease(domain, f)
    raise RuntimeError("no free ROS_DOMAIN_ID: every id in 10..100 is held by another process")


def apply_to_environ(lease: DomainLease) -> None:
    """Set loopback discovery and the lease's domain id in this process's environment."""
    os.environ.update(lease.env({}))
