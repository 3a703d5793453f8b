"""The piezo_ament_prefix fixture (piezo_openloop/testing/ament.py): the editable install
in an ament index, as launch_ros looks a package up (ament_index_python is in the
wheels; `launch` is not: test/ros/test_launch_file.py, DEVELOPERS.md)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from piezo_openloop.registry import NODES

pytestmark = pytest.mark.ros


def test_the_package_is_found_with_its_share_folder_and_executables(piezo_ament_prefix):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)[0] == piezo_ament_prefix
    share = Path(get_package_share_directory("piezo_openloop"))
    assert (share / "launch" / "openloop.launch.py").is_file()
    assert (share / "config" / "default.yaml").is_file()
    lib = Path(get_package_prefix("piezo_openloop")) / "lib" / "piezo_openloop"
    assert sorted(p.name for p in lib.iterdir()) == sorted(NODES)
    assert all(os.access(lib / name, os.X_OK) for name in NODES)


def test_an_executable_of_the_prefix_starts_its_node(ros_env, piezo_ament_prefix):
    """As ``ros2 run`` would start it: the generator alone says what it misses, exit 1."""
    exe = Path(piezo_ament_prefix) / "lib" / "piezo_openloop" / "reference_generator"
    out = subprocess.run(
        [str(exe), "--ros-args", "-p", "start_timeout_s:=1.0"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=300,  # hang guard
    )
    assert out.returncode == 1, out.stderr
    assert "open_loop graph is incomplete" in out.stderr
