"""Build the package with real colcon, resolve every executable exactly as `ros2 run`
does (ament_index get_package_prefix + lib/piezo_openloop/<name>), start one node from
the install space as its own process and see it on the ROS graph.  colcon builds the
sibling interfaces package too (rosidl: RunInfo), found with a second base path as the
README says; its generated module imports from the install space and carries RunInfo
over DDS."""

from __future__ import annotations

import json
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

INTERFACES = "piezo_openloop_interfaces"
PY_SITE = Path("lib") / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"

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
            "--base-paths",  # colcon does not look inside a package: the nested one is named
            "src",
            f"src/piezo_openloop/{INTERFACES}",
            "--build-base",
            "build",
            "--install-base",
            "install",
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,  # measured: README "ROS 2 interfaces"
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return ws


def install_env(ws: Path, base: dict[str, str]) -> dict[str, str]:
    """What `source install/setup.bash` gives: both packages on AMENT_PREFIX_PATH and
    PYTHONPATH, the interfaces' libraries on LD_LIBRARY_PATH, the wheels' venv behind."""
    prefixes = [ws / "install" / "piezo_openloop", ws / "install" / INTERFACES]
    env = dict(base)

    def path(*parts: object) -> str:
        return os.pathsep.join(str(p) for p in parts if p)

    env["AMENT_PREFIX_PATH"] = path(*prefixes, sys.prefix)
    env["PYTHONPATH"] = path(*(p / PY_SITE for p in prefixes), env.get("PYTHONPATH"))
    env["LD_LIBRARY_PATH"] = path(prefixes[1] / "lib", env.get("LD_LIBRARY_PATH"))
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
        # the recorder publishes the bag's RunInfo (the interfaces package is built here)
        published = listen(env, "/lab/run_info")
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
    assert published["scenario"] == "step" and published["start_ns"] == run.t0_ns
    assert published["stage_names"] == info["stage_names"]


# -- piezo_openloop_interfaces: the generated RunInfo (issue 25, "What to build" item 5)

LISTEN = """
import json, sys, time
import rclpy
from piezo_openloop.nodes.run_info import RUN_INFO_QOS
from piezo_openloop_interfaces.msg import RunInfo
rclpy.init()
node = rclpy.create_node('run_info_listener', namespace='/test')
got = []
node.create_subscription(RunInfo, sys.argv[1], got.append, RUN_INFO_QOS)
deadline = time.monotonic() + float(sys.argv[2])
while not got and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.1)
if not got:
    sys.exit('no RunInfo on ' + sys.argv[1])
m = got[0]
print(json.dumps({'module': type(m).__module__, 'scenario': m.scenario,
    'stage_names': list(m.stage_names), 'stage_enabled': [bool(v) for v in m.stage_enabled],
    'start_ns': m.start_time.sec * 10**9 + m.start_time.nanosec}))
"""

TALK = """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from piezo_openloop.io.runinfo import RunInfo
from piezo_openloop.nodes.run_info import run_info_publisher
rclpy.init()
node = rclpy.create_node('run_info_talker', namespace='/lab')
publish = run_info_publisher(node)
if publish is None:
    sys.exit('piezo_openloop_interfaces is not importable')
publish(RunInfo(start_time_ns=1_700_000_000_123_456_789, scenario='staircase',
    stage_names=['input_shaper', 'hysteresis_inverse'], stage_enabled=[False, True]))
try:
    rclpy.spin(node)  # transient local: kept for late subscribers until stopped
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def listen(env: dict[str, str], topic: str, timeout_s: float = 60.0) -> dict:
    """One RunInfo received on ``topic`` by a process of the install space, as a dict."""
    out = subprocess.run(
        [sys.executable, "-c", LISTEN, topic, str(timeout_s)],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s + 60,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def test_interfaces_package_is_installed_with_index_and_idl(workspace: Path):
    from piezo_openloop.io.runinfo import RUN_INFO_MSGTYPE, typestore

    prefix = workspace / "install" / INTERFACES
    index = prefix / "share" / "ament_index" / "resource_index" / "rosidl_interfaces" / INTERFACES
    assert "msg/RunInfo.idl" in index.read_text().split()
    share = prefix / "share" / INTERFACES / "msg"
    assert (share / "RunInfo.idl").is_file()
    source = REPO / INTERFACES / "msg" / "RunInfo.msg"
    assert (share / "RunInfo.msg").read_text() == source.read_text()
    # the type hash rosidl computed is the one rosbags writes into every bag
    description = json.loads((share / "RunInfo.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in description["type_hashes"]}
    assert hashes[RUN_INFO_MSGTYPE] == typestore().hash_rihs01(RUN_INFO_MSGTYPE)


CROSS = """
import json
from rclpy.serialization import deserialize_message, serialize_message
from piezo_openloop.io.runinfo import RunInfo, deserialize_run_info, serialize_run_info
from piezo_openloop_interfaces.msg import RunInfo as Msg
info = RunInfo(start_time_ns=5 * 10**9 + 7, config_yaml='a: 1  # \\u00b5m', scenario='step',
    stage_names=['s'], stage_enabled=[True], channel_names=['x', 'y'], sample_rate_hz=1e4)
m = deserialize_message(serialize_run_info(info), Msg)   # rosbags' bytes -> rclpy
back = deserialize_run_info(serialize_message(m))         # rclpy's bytes -> rosbags
# what `ros2 interface list/show` read (rosidl_runtime_py: get_interfaces, get_interface_path)
from ament_index_python import get_package_share_directory, get_resource
listed = get_resource('rosidl_interfaces', 'piezo_openloop_interfaces')[0].split()
shown = get_package_share_directory('piezo_openloop_interfaces') + '/msg/RunInfo.msg'
print(json.dumps({'module': Msg.__module__, 'rclpy': [m.config_yaml, m.sample_rate_hz,
    list(m.channel_names), m.start_time.nanosec], 'same': back == info,
    'listed': listed, 'shown': open(shown).read()}))
"""


def test_generated_module_imports_and_speaks_the_bags_bytes(
    workspace: Path, ros_env: dict[str, str]
):
    """From the install space: the generated class and rosbags' type are one wire type."""
    out = subprocess.run(
        [sys.executable, "-c", CROSS],
        env=install_env(workspace, ros_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    got = json.loads(out.stdout.splitlines()[-1])
    assert got["module"].startswith(f"{INTERFACES}.msg")
    assert got["rclpy"] == ["a: 1  # µm", 1e4, ["x", "y"], 7]
    assert got["same"] is True
    assert "msg/RunInfo.msg" in got["listed"]
    assert got["shown"] == (REPO / INTERFACES / "msg" / "RunInfo.msg").read_text()


def test_run_info_over_dds_between_install_space_processes(
    workspace: Path, ros_env: dict[str, str], tmp_path: Path
):
    env = install_env(workspace, ros_env)
    talker = start_process([sys.executable, "-c", TALK], env, tmp_path / "talker.log")
    try:
        got = listen(env, "/lab/run_info")
    finally:
        stop_process(talker)
    assert got["module"].startswith(f"{INTERFACES}.msg"), got
    assert got["scenario"] == "staircase" and got["start_ns"] == 1_700_000_000_123_456_789
    assert got["stage_names"] == ["input_shaper", "hysteresis_inverse"]
    assert got["stage_enabled"] == [False, True]
