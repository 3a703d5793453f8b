"""Build the package with real colcon, resolve every executable exactly as `ros2 run`
does (ament_index get_package_prefix + lib/piezo_openloop/<name>), start one node from
the install space as its own process and see it on the ROS graph."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piezo_openloop import registry
from piezo_openloop.graph.procs import start_process, stop_process, wait_until

REPO = Path(__file__).resolve().parents[2]
EXECUTABLES = [*registry.executables(), "piezo-openloop"]  # every node + the CLI
# What .gitignore lists: the venvs (.venv-jazzy, .venv-kilted: about 0.9 GB each) and the
# build output are not part of the package's source.
IGNORE = shutil.ignore_patterns(
    ".venv*",
    ".git",
    "build",
    "install",
    "log",
    "__pycache__",
    "*.egg-info",
    ".*_cache",
    "demo_output",
    "bags",
)

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory, ros_env: dict[str, str]) -> Path:
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / "piezo_openloop"
    shutil.copytree(REPO, src, ignore=IGNORE)
    assert not list(src.glob(".venv*")), "a venv was copied into the workspace"
    colcon = Path(sys.executable).with_name("colcon")
    env = dict(ros_env, AMENT_PREFIX_PATH=sys.prefix)
    result = subprocess.run(
        [
            str(colcon),
            "build",
            "--base-paths",
            "src",
            "--build-base",
            "build",
            "--install-base",
            "install",
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return ws


def install_env(ws: Path, base: dict[str, str]) -> dict[str, str]:
    """What `source install/setup.bash` gives: the package on AMENT_PREFIX_PATH and
    PYTHONPATH, the wheels' venv behind it."""
    prefix = ws / "install" / "piezo_openloop"
    site = prefix / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    env = dict(base)
    env["AMENT_PREFIX_PATH"] = f"{prefix}{os.pathsep}{sys.prefix}"
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    return env


RESOLVE = """
import os, sys
from ament_index_python.packages import get_package_prefix
prefix = get_package_prefix('piezo_openloop')
for name in sys.argv[1:]:
    path = os.path.join(prefix, 'lib', 'piezo_openloop', name)
    print(path if os.path.isfile(path) and os.access(path, os.X_OK) else 'MISSING ' + path)
"""


def resolve(ws: Path, env: dict[str, str], names: list[str]) -> list[str]:
    out = subprocess.run(
        [sys.executable, "-c", RESOLVE, *names],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return out.stdout.split("\n")[:-1]


def test_every_executable_resolves_like_ros2_run(workspace: Path, ros_env: dict[str, str]):
    env = install_env(workspace, ros_env)
    paths = resolve(workspace, env, EXECUTABLES)
    expected = [
        str(workspace / "install" / "piezo_openloop" / "lib" / "piezo_openloop" / n)
        for n in EXECUTABLES
    ]
    assert paths == expected
    share = workspace / "install" / "piezo_openloop" / "share" / "piezo_openloop"
    assert (share / "package.xml").is_file()
    assert list((share / "config").glob("*.yaml")), "config/ is not installed"


def test_node_from_install_space_appears_on_graph(
    workspace: Path, ros_env: dict[str, str], probe_node, tmp_path: Path
):
    env = install_env(workspace, ros_env)
    exe = resolve(workspace, env, ["reference_generator"])[0]
    # Waits for 99 subscribers: it stays up without publishing.
    proc = start_process(
        [exe, "--ros-args", "-p", "wait_for_subscribers:=99"], env, tmp_path / "node.log"
    )
    try:
        seen = wait_until(
            lambda: ("reference_generator", "/piezo") in probe_node.get_node_names_and_namespaces(),
            timeout=20.0,
        )
        assert proc.poll() is None, (tmp_path / "node.log").read_text()
        assert seen, "reference_generator from the install space never appeared on the graph"
    finally:
        status = stop_process(proc)
    assert status == 0, (tmp_path / "node.log").read_text()


def test_whole_graph_from_the_install_space_in_a_namespace(
    workspace: Path, ros_env: dict[str, str], tmp_path: Path
):
    """What a user does with `ros2 run`, node by node: the installed executables, the
    installed config files (model files as package:// URIs, the plant preset by name),
    from a folder outside the package, in namespace /lab; then the bag is complete and
    agrees sample for sample with the offline chain of the same configuration."""
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.graph.simulate import simulate_run
    from piezo_openloop.io import load_run
    from piezo_openloop.registry import OPEN_LOOP, start_order, stop_order

    env = install_env(workspace, ros_env)
    share = workspace / "install" / "piezo_openloop" / "share" / "piezo_openloop"
    config = share / "config" / "default.yaml"
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(
        "/**/reference_generator:\n  ros__parameters:\n    pacing: lockstep\n"
        "    wait_for_subscribers: 2\n    scenario:\n      type: step\n"
        "      duration_s: 0.5\n      amplitude_m: 3.0e-5\n      start_time_s: 0.05\n"
        # a stall of the loaded machine must not trip the wall-clock watchdog here
        "/**/actuator_driver:\n  ros__parameters:\n    watchdog_timeout_s: 60.0\n",
        encoding="utf-8",
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    bag = tmp_path / "bag"
    names = list(start_order(OPEN_LOOP))
    exe = dict(zip(names, resolve(workspace, env, names), strict=True))
    procs = {}
    try:
        for name in start_order(OPEN_LOOP):
            extra = ["-p", f"bag_path:={bag}"] if name == "recorder" else []
            cmd = [exe[name], "--ros-args", "-r", "__ns:=/lab", "--params-file", str(config)]
            cmd += ["--params-file", str(scenario), *extra]
            procs[name] = subprocess.Popen(
                cmd,
                cwd=elsewhere,
                env=env,
                stdout=(tmp_path / f"{name}.log").open("wb"),
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        status = procs["reference_generator"].wait(timeout=240)
        logs = {n: (tmp_path / f"{n}.log").read_text(errors="replace") for n in procs}
        assert status == 0, logs
        for name, proc in procs.items():
            assert proc.poll() is None or name == "reference_generator", (name, logs[name])
    finally:
        for name in stop_order(list(procs)):
            stop_process(procs[name])
    run = load_run(bag)
    offline = simulate_run(resolve_run(config, scenario))
    n = len(offline.reference)
    assert len(run.reference) >= n
    for signal in ("reference", "voltage_command", "drive_voltage", "displacement"):
        assert not np.isnan(getattr(run, signal)[:n]).any(), signal
    assert np.array_equal(run.reference[:n], offline.reference)
    assert np.allclose(run.drive_voltage[:n], offline.drive_voltage, rtol=0, atol=1e-12)
    assert np.allclose(run.displacement[:n], offline.displacement, rtol=0, atol=1e-15)
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        assert "/lab/displacement" in reader.topics and "/piezo/displacement" not in reader.topics
        # issue 25 items 2-3: RunInfo in the graph's namespace, filled from the nodes'
        # parameters (the recorder was given no snapshot)
        assert "/lab/run_info" in reader.topics and "/piezo/run_info" not in reader.topics
    info = run.run_info
    assert info["plant_preset"] == "bimorph" and info["scenario"] == "step"
    assert "/**/hysteresis_inverse" in info["config_yaml"]
    assert "duration_s: 0.5" in info["config_yaml"]
    assert info["stage_names"] == ["input_shaper", "creep_compensator", "hysteresis_inverse"]
