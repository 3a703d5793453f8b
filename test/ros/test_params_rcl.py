"""Issue 25: a node's parameters are what rcl made of its command line, and the offline
loader reads a params file as rcl does.  Real node processes, their parameters read back
over the parameter services."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.params.files import flatten, load_params
from piezo_openloop.params.resources import config_dir
from piezo_openloop.registry import validate

pytestmark = pytest.mark.ros

NODE = [sys.executable, "-m", "piezo_openloop.nodes"]

# Scalars rcl types differently from PyYAML's YAML 1.1 resolver, as extra parameters of
# the driver (declared from the overrides as given), and schema parameters written in
# the same forms (the node checks them against its schema).
AWKWARD = """\
/**:
  ros__parameters:
    order_probe: 1
    watchdog_timeout_s: .5
/**/actuator_driver:
  ros__parameters:
    order_probe: 2
    sample_rate_hz: 1000
    limits: {v_max: 1.5e2, v_min: -3e1, slew_rate_v_per_s: 1.0e7}
    extra:
      a: 30e-6
      b: 1.0e7
      c: 1e3
      d: .5
      e: -.5e-3
      f: +1.5
      g: 0x10
      h: 010
      i: 08
      j: TRUE
      k: yes
      l: on
      m: Off
      n: null
      o: ~
      p: "1.5"
      q: !!str 12
      r: 1_000
      s: 1e400
      t: [1, 2, 3]
      u: [1.0, 2e-3]
      v: [yes, false]
      w: .inf
      x: 9223372036854775808
piezo:
  actuator_driver:
    ros__parameters:
      extra: {nested: 5}
actuator_driver:
  ros__parameters:
    extra: {root_namespace_only: 6}
/**/actuator_drivr:
  ros__parameters:
    limits: {safe_voltage: 7.0}
/**/camera_driver:
  ros__parameters:
    exposure_us: 300
"""


def _value(msg) -> object:
    """rcl_interfaces/ParameterValue -> a Python value of its type."""
    field = {
        1: "bool_value",
        2: "integer_value",
        3: "double_value",
        4: "string_value",
        6: "bool_array_value",
        7: "integer_array_value",
        8: "double_array_value",
        9: "string_array_value",
    }[msg.type]
    value = getattr(msg, field)
    return list(value) if field.endswith("array_value") else value


def _call(executor, request, log: Path, attempts: int = 6, each_s: float = 20.0):
    """The response of ``request()`` (a service call's future), asked again when none
    came: a client's request can go out before the server's response writer has matched
    the client's reader (DDS discovery is not symmetric), and that response is lost (a
    CI run at load waited 120 s for a list_parameters that never came back)."""
    for _ in range(attempts):
        future = request()
        executor.spin_until_future_complete(future, timeout_sec=each_s)
        if future.done():
            return future.result()
        future.cancel()
    raise AssertionError(f"no response in {attempts} requests: {log.read_text()}")


def _node_parameters(probe_node, fqn: str, log: Path) -> tuple[dict[str, object], object, object]:
    """Every parameter of the node ``fqn``, read over its parameter services; the client
    and the executor (to remove the probe from, and destroy the client)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(probe_node, fqn)
    executor = SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    try:
        assert wait_until(client.services_are_ready, 120.0), log.read_text()
        names = list(_call(executor, client.list_parameters, log).result.names)
        got = _call(executor, lambda: client.get_parameters(names), log)
        values = dict(zip(names, (_value(v) for v in got.values), strict=True))
        return values, client, executor
    except BaseException:
        executor.remove_node(probe_node)
        _destroy(probe_node, client)
        raise


def _started_node_parameters(cmd: list[str], fqn: str, ros_env, probe_node, log: Path):
    """Start the node process ``cmd``, read every parameter of ``fqn`` over its services
    (:func:`_node_parameters`), stop it; the parameters."""
    proc = start_process(cmd, ros_env, log)
    try:
        node, client, executor = _node_parameters(probe_node, fqn, log)
        executor.remove_node(probe_node)
        _destroy(probe_node, client)
    finally:
        stop_process(proc)
    return node


def _destroy(probe_node, client) -> None:
    """Destroy the service clients of an AsyncParameterClient (Jazzy's has no destroy)."""
    for name, value in vars(client).items():
        if name.endswith("_client"):
            probe_node.destroy_client(value)


def _same(a: object, b: object) -> bool:
    """Equal in type and value (a NaN equals a NaN)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def test_a_node_on_awkward_scalars_has_the_offline_loaders_parameters(
    ros_env, probe_node, tmp_path
):
    """The same file, read by rcl for a node and by the offline loader: the same names,
    types and values; -p joins the /** entry (rcl), so the node's own section, which
    comes after /** here, beats it, while a -p of a name that section leaves alone wins;
    a near-miss section is warned about, another package's node's section is not; and
    `ros2 param set` is refused with the documented text."""
    from rclpy.parameter import Parameter

    params = tmp_path / "awkward.yaml"
    params.write_text(AWKWARD)
    log = tmp_path / "driver.log"
    cmd = [*NODE, "actuator_driver", "--ros-args", "--params-file", str(params)]
    cmd += ["-p", "order_probe:=3", "-p", "watchdog_timeout_s:=2.5"]
    proc = start_process(cmd, ros_env, log)
    try:
        node, client, executor = _node_parameters(probe_node, "/piezo/actuator_driver", log)
        try:
            asked = [Parameter("limits.v_max", value=10.0), Parameter("use_sim_time", value=True)]
            results = _call(executor, lambda: client.set_parameters(asked), log).results
        finally:
            executor.remove_node(probe_node)
            _destroy(probe_node, client)
    finally:
        stop_process(proc)
    offline = flatten(load_params(params, "actuator_driver"))
    extras = {k: v for k, v in offline.items() if k.startswith("extra.")}
    assert len(extras) == 25
    for name, value in extras.items():
        assert _same(node[name], value), (name, node[name], value)
    assert "extra.root_namespace_only" not in node  # `actuator_driver:` is /actuator_driver
    schema = {k: v for k, v in offline.items() if k not in extras and k != "order_probe"}
    checked = validate("actuator_driver", schema)
    assert checked["sample_rate_hz"] == 1000.0 and checked["limits.v_max"] == 150.0
    checked["watchdog_timeout_s"] = 2.5  # the -p
    for name, value in checked.items():
        assert _same(node[name], value), (name, node[name], value)
    assert node["order_probe"] == 2 and node["watchdog_timeout_s"] == 2.5
    assert node["use_sim_time"] is False
    assert [r.successful for r in results] == [False, False]
    assert [r.reason for r in results] == [
        "parameter 'limits.v_max' is fixed for the run",
        "parameter 'use_sim_time' is fixed for the run",
    ]
    text = log.read_text()
    assert "section '/**/actuator_drivr' does not apply to this node" in text, text
    assert "camera_driver" not in text
    assert "parameter 'extra.a' is not a parameter of this node" in text
    assert "start_type_description_service" not in text  # rclpy's own: no warning


def test_a_p_after_the_default_params_file_wins(ros_env, probe_node, tmp_path):
    """`ros2 run ... --ros-args --params-file default.yaml -p model_file:=X`: the node
    runs on X (config/default.yaml puts its /** section last, so the -p entry is
    applied after every section of the file)."""
    other = "package://piezo_openloop/config/models/bimorph_shaped_pi.yaml"
    log = tmp_path / "inverse.log"
    cmd = [*NODE, "hysteresis_inverse", "--ros-args"]
    cmd += ["--params-file", str(config_dir() / "default.yaml"), "-p", f"model_file:={other}"]
    cmd += ["-p", "sample_rate_hz:=250.0"]
    node = _started_node_parameters(cmd, "/piezo/hysteresis_inverse", ros_env, probe_node, log)
    assert node["model_file"] == other
    assert node["sample_rate_hz"] == 250.0
    assert load_params(config_dir() / "default.yaml", "hysteresis_inverse")["model_file"] != other


def test_use_sim_time_true_is_refused_at_start_up(ros_env, tmp_path):
    """use_sim_time is fixed false: given true, the node exits with status 2 naming it."""
    log = tmp_path / "driver.log"
    cmd = [*NODE, "actuator_driver", "--ros-args", "-p", "use_sim_time:=true"]
    proc = start_process(cmd, ros_env, log)
    try:
        status = proc.wait(timeout=120)
    finally:
        stop_process(proc)
    assert status == 2, log.read_text()
    assert "error: parameter 'use_sim_time': True is not supported, only false" in log.read_text()


def test_run_merges_config_and_scenario_as_rcl_merges_two_params_files(
    ros_env, probe_node, tmp_path
):
    """`run --config C --scenario S` gives a node what `--params-file C --params-file S`
    gives it (ros2 launch passes both): one entry per section name where it first
    appears, so C's own node sections, after C's /**, beat S's /**; S's driver section
    joins C's and wins inside it."""
    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.registry import graph_nodes

    config, scenario = tmp_path / "c.yaml", tmp_path / "s.yaml"
    own = "".join(
        f"/**/{n}:\n  ros__parameters:\n    samples_per_message: 2\n"
        for n in graph_nodes("open_loop")
    )
    config.write_text(
        "/**:\n  ros__parameters:\n    sample_rate_hz: 500.0\n"
        + own
        + "/**/actuator_driver:\n  ros__parameters:\n    limits: {v_max: 120.0}\n"
    )
    scenario.write_text(
        "/**:\n  ros__parameters:\n    samples_per_message: 3\n    sample_rate_hz: 250.0\n"
        "/**/actuator_driver:\n  ros__parameters:\n    limits: {v_max: 100.0}\n"
    )
    offline = resolve_run(config, scenario)["actuator_driver"]
    assert (offline["samples_per_message"], offline["limits.v_max"]) == (2, 100.0)
    assert offline["sample_rate_hz"] == 250.0
    log = tmp_path / "driver.log"
    cmd = [*NODE, "actuator_driver", "--ros-args"]
    cmd += ["--params-file", str(config), "--params-file", str(scenario)]
    node = _started_node_parameters(cmd, "/piezo/actuator_driver", ros_env, probe_node, log)
    for name in ("samples_per_message", "limits.v_max", "sample_rate_hz"):
        assert _same(node[name], offline[name]), (name, node[name], offline[name])
