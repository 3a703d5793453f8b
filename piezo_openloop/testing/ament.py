"""An ament prefix for a package installed with ``pip install -e`` (``make install``):
the editable install puts neither the package's ament index entry, its share/ folder
nor ``lib/piezo_openloop/<executable>`` anywhere, so ``ros2 launch`` and launch_ros's
``Node(package="piezo_openloop", ...)`` fail with PackageNotFoundError.  A prefix with
those three, pointing at the source tree and at this interpreter, on AMENT_PREFIX_PATH
stands in for a colcon install space.  No ROS import."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from piezo_openloop.params.resources import PACKAGE, _source_root
from piezo_openloop.registry import NODES


def make_ament_prefix(prefix: str | Path) -> Path:
    """Write the prefix (idempotent) and return it: ``share/ament_index/resource_index/
    packages/piezo_openloop``, ``share/piezo_openloop`` (a link to the source tree:
    package.xml, config/, launch/, msg_defs/) and, per node of the registry,
    ``lib/piezo_openloop/<node>`` (``python -m piezo_openloop.nodes <node>`` with this
    interpreter).  RuntimeError when the package does not run from a source tree."""
    root = _source_root()
    if root is None:
        raise RuntimeError(f"{PACKAGE} is not running from a source tree (an editable install)")
    prefix = Path(prefix)
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True, exist_ok=True)
    (index / PACKAGE).touch()
    share = prefix / "share" / PACKAGE
    if not share.exists():
        share.symlink_to(root, target_is_directory=True)
    lib = prefix / "lib" / PACKAGE
    lib.mkdir(parents=True, exist_ok=True)
    for name in NODES:
        exe = lib / name
        exe.write_text(
            f'#!/bin/sh\nexec "{sys.executable}" -m {PACKAGE}.nodes {name} "$@"\n',
            encoding="utf-8",
        )
        exe.chmod(exe.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return prefix


def prepend_ament_prefix(prefix: Path, environ: dict[str, str] | None = None) -> None:
    """Put ``prefix`` first on AMENT_PREFIX_PATH in ``environ`` (default os.environ)."""
    env = os.environ if environ is None else environ
    rest = env.get("AMENT_PREFIX_PATH", "")
    env["AMENT_PREFIX_PATH"] = str(prefix) + (os.pathsep + rest if rest else "")


def installed_prefix() -> str | None:
    """The prefix on AMENT_PREFIX_PATH whose ament index holds this package with its
    executables (a colcon install space), else None."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        base = Path(prefix)
        marker = base / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        if marker.is_file() and (base / "lib" / PACKAGE).is_dir():
            return prefix
    return None
