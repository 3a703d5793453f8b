"""DDS environment for every process this package starts: loopback only, and a
ROS_DOMAIN_ID of its own.  No rclpy import (set the environment before rclpy.init).

:func:`reserve_domain_id` takes a domain id that no other cooperating process on this
machine holds (an advisory lock file per id), so two test sessions or two demo runs
never see each other's nodes.  A ``ROS_DOMAIN_ID`` set by the user is locked the same
way (:func:`lock_domain_id`), so two runs on one id refuse rather than mix.  A lease
passed to child processes (:meth:`DomainLease.fileno`) stays held until the last of
them is gone, even when the launcher itself is killed.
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
# Set by :func:`apply_to_environ`: the domain id a parent process holds the lease of.
LEASED_ENV = "PIEZO_OPENLOOP_LEASED_DOMAIN"
# Fast DDS maps domain ids to UDP ports; 0..101 are safe on Linux.  Stay clear of 0.
DOMAIN_RANGE = (10, 101)


@dataclass
class DomainLease:
    """A reserved domain id; the lock is held until :meth:`release` (or process exit)."""

    domain_id: int
    _file: IO[str] | None = field(default=None, repr=False)

    def fileno(self) -> int | None:
        """The lock file's descriptor (None once released): children that inherit it
        keep the reservation."""
        return None if self._file is None else self._file.fileno()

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
        lease = lock_domain_id(domain)
        if lease is not None:
            return lease
    raise RuntimeError("no free ROS_DOMAIN_ID: every id in 10..100 is held by another process")


def lock_domain_id(domain: int) -> DomainLease | None:
    """Lock ``domain`` (any id, also one the user chose); None when another process holds
    it."""
    f = open(_lock_dir() / f"{int(domain)}.lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return DomainLease(int(domain), f)


def lease_for_environment() -> DomainLease | None:
    """The lease a launcher needs for the environment's domain: a new one when
    ``ROS_DOMAIN_ID`` is unset; when it is set, the lock of that id (None when an
    ancestor holds it, :data:`LEASED_ENV`).  RuntimeError when another process holds it."""
    given = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not given:
        return reserve_domain_id()
    if os.environ.get(LEASED_ENV) == given:
        return None
    try:
        domain = int(given)
    except ValueError:
        raise RuntimeError(f"ROS_DOMAIN_ID={given!r} is not an integer") from None
    lease = lock_domain_id(domain)
    if lease is None:
        raise RuntimeError(
            f"ROS_DOMAIN_ID={domain} is in use by another piezo-openloop run or test "
            "session on this machine; unset ROS_DOMAIN_ID (a free id is then reserved) "
            "or choose another"
        )
    return lease


def apply_to_environ(lease: DomainLease) -> None:
    """Set loopback discovery and the lease's domain id in this process's environment."""
    os.environ.update(lease.env({}))
    os.environ[LEASED_ENV] = str(lease.domain_id)
