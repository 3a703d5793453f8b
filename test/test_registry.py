"""The node registry is the one list of nodes: setup.py, the launch file, the launcher,
the single-process runner and the recorder all follow it."""

from __future__ import annotations

import runpy
import sys
import types
from pathlib import Path

import pytest

from piezo_openloop import registry
from piezo_openloop.graph.launcher import MANAGER, start_names, stop_names
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.signals import SIGNAL_FIELDS, SIGNALS

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / "launch" / "openloop.launch.py"


def setup_kwargs(monkeypatch) -> dict:
    """What setup.py passes to setuptools.setup (as colcon and pip run it)."""
    import setuptools

    captured: dict = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kw: captured.update(kw))
    monkeypatch.chdir(REPO)
    runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    return captured


def test_setup_py_installs_one_executable_per_registry_node(monkeypatch):
    scripts = setup_kwargs(monkeypatch)["entry_points"]["console_scripts"]
    installed = dict(s.replace(" ", "").split("=") for s in scripts)
    assert installed.pop("piezo-openloop") == "piezo_openloop.cli.main:main"
    assert installed == registry.executables()


def test_every_node_has_a_schema_and_known_topics():
    for info in registry.NODE_TABLE:
        assert info.params, info.name
        assert {"channels", "sample_rate_hz"} <= {s.name for s in info.params}
        assert set(info.subscribes) <= set(SIGNALS) and set(info.publishes) <= set(SIGNALS)
        assert set(info.graphs) <= set(registry.GRAPHS)


def test_each_graph_has_one_publisher_per_signal_and_every_input_is_published():
    for graph in registry.GRAPHS:
        nodes = [registry.NODES[n] for n in registry.graph_nodes(graph)]
        published = [t for n in nodes for t in n.publishes]
        assert len(published) == len(set(published)), graph  # never two controllers
        for n in nodes:
            if n.name != "recorder":  # records whatever of the signals a graph has
                assert set(n.subscribes) <= set(published), (graph, n.name)


def test_graph_orders():
    assert registry.graph_nodes(registry.OPEN_LOOP) == (
        "reference_generator",
        "input_shaper",
        "creep_compensator",
        "hysteresis_inverse",
        "actuator_driver",
        "plant_simulator",
        "recorder",
    )
    assert registry.graph_nodes(registry.CLOSED_LOOP) == (
        "reference_generator",
        "pi_controller",
        "actuator_driver",
        "plant_simulator",
        "recorder",
    )
    for graph in registry.GRAPHS:
        order = registry.start_order(graph)
        assert order[0] == "recorder" and order[-1] == "reference_generator"
        assert registry.stop_order(list(order))[-1] == "recorder"
    assert registry.STAGES == ("input_shaper", "creep_compensator", "hysteresis_inverse")
    with pytest.raises(ValueError, match="graph"):
        registry.graph_nodes("both")


def test_the_launcher_starts_the_resolved_graph_in_registry_order():
    assert start_names(resolve_run()) == list(registry.start_order(registry.OPEN_LOOP))
    closed = resolve_run("closed_loop_pi")
    assert start_names(closed) == list(registry.start_order(registry.CLOSED_LOOP))


def test_the_lifecycle_manager_stops_right_after_the_generator():
    """`run`: once the generator has drained, the manager deactivates and shuts down the
    driver, before the driver and the nodes downstream are stopped."""
    names = [*start_names(resolve_run()), MANAGER]
    order = stop_names(names)
    assert order[:2] == ["reference_generator", MANAGER]
    assert [n for n in order if n != MANAGER] == registry.stop_order(names[:-1])
    assert stop_names(names[:-1]) == registry.stop_order(names[:-1])


def test_stage_io_follows_the_signal_table():
    for name in registry.STAGES:
        src, src_field, dst, dst_field = registry.stage_io(name)
        assert SIGNAL_FIELDS[src][1] == src_field and SIGNAL_FIELDS[dst][1] == dst_field
    assert registry.stage_io("hysteresis_inverse")[3] == "effort"
    with pytest.raises(ValueError, match="not a compensator stage"):
        registry.stage_io("recorder")


def test_recorder_records_every_signal_by_default():
    topics = next(s for s in registry.NODES["recorder"].params if s.name == "topics")
    assert tuple(topics.default) == SIGNALS == registry.NODES["recorder"].subscribes


def test_event_topics_are_the_registry_s_and_no_signals():
    """The driver's events are listed where it is (published, not a signal); the recorder
    records every registry event topic (test/ros: the topic is in every bag)."""
    assert registry.NODES["actuator_driver"].events == ("driver_event",)
    assert registry.event_topics() == {"driver_event": "std_msgs/msg/String"}
    assert not set(registry.event_topics()) & set(SIGNALS)
    assert all(not n.events for n in registry.NODE_TABLE if n.name != "actuator_driver")


def test_unknown_node_is_named():
    with pytest.raises(ValueError, match="unknown node 'shaper'.*input_shaper"):
        registry.validate("shaper", {})


# ---- the launch file, checked without ROS 2 `launch` installed -----------------------


class _Recorded:
    """Stands in for a launch action class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch_modules(monkeypatch, share: Path) -> None:
    names = {
        "launch": ["LaunchDescription"],
        "launch.actions": [
            "DeclareLaunchArgument",
            "OpaqueFunction",
            "SetEnvironmentVariable",
            "EmitEvent",
            "RegisterEventHandler",
        ],
        "launch.event_handlers": ["OnProcessExit"],
        "launch.events": ["Shutdown", "matches_action"],
        "launch_ros.actions": ["Node", "LifecycleNode"],
        "launch_ros.event_handlers": ["OnStateTransition"],
        "launch_ros.events.lifecycle": ["ChangeState"],
    }
    for module, classes in names.items():
        mod = types.ModuleType(module)
        for cls in classes:
            setattr(mod, cls, type(cls, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, module, mod)
    ament = types.ModuleType("ament_index_python.packages")
    ament.get_package_share_directory = lambda package: str(share)
    monkeypatch.setitem(sys.modules, "ament_index_python", types.ModuleType("ament_index_python"))
    monkeypatch.setitem(sys.modules, "ament_index_python.packages", ament)


def _launched(monkeypatch, tmp_path, **arguments) -> list:
    """The actions the launch file's OpaqueFunction returns for ``arguments``."""
    _fake_launch_modules(monkeypatch, tmp_path)
    description = runpy.run_path(str(LAUNCH))["generate_launch_description"]()
    (entities,) = description.args
    declared = {
        a.args[0]: a.kwargs["default_value"]
        for a in entities
        if type(a).__name__ == "DeclareLaunchArgument"
    }
    assert set(declared) == {"graph", "config", "scenario", "bag", "namespace", "lifecycle"}
    assert declared["lifecycle"] == "autostart"
    assert declared["config"] == declared["graph"] == ""  # chosen together (graph_and_config)
    (opaque,) = [a for a in entities if type(a).__name__ == "OpaqueFunction"]
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    return opaque.kwargs["function"](context)


def test_launch_file_starts_exactly_the_open_loop_graph_by_default(monkeypatch, tmp_path):
    actions = _launched(monkeypatch, tmp_path)
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    assert [n.kwargs["executable"] for n in nodes] == list(registry.start_order("open_loop"))
    assert "pi_controller" not in [n.kwargs["name"] for n in nodes]
    assert {n.kwargs["namespace"] for n in nodes} == {"/piezo"}
    # the run's end shuts the launch down
    (handler,) = [a for a in actions if type(a).__name__ == "RegisterEventHandler"]
    on_exit = handler.args[0]
    assert on_exit.kwargs["target_action"] is nodes[-1]
    assert nodes[-1].kwargs["executable"] == "reference_generator"


def test_launch_file_closed_loop_namespace_and_bag(monkeypatch, tmp_path):
    actions = _launched(
        monkeypatch, tmp_path, graph="closed_loop", namespace="/lab", bag=str(tmp_path / "b")
    )
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    names = [n.kwargs["executable"] for n in nodes]
    assert names == list(registry.start_order("closed_loop"))
    assert not set(registry.STAGES) & set(names)
    assert {n.kwargs["namespace"] for n in nodes} == {"/lab"}
    recorder = nodes[names.index("recorder")]
    assert {"bag_path": str(tmp_path / "b")} in recorder.kwargs["parameters"]


def test_launch_file_lifecycle_argument_says_who_activates_the_driver(monkeypatch, tmp_path):
    """Issue 25 item 6: by default the driver activates itself (a plain Node, no
    transition actions); lifecycle:=launch makes it a LifecycleNode with autostart false
    that the file configures at start and activates on configuring -> inactive;
    lifecycle:=external leaves it unconfigured for the user's lifecycle manager."""
    from lifecycle_msgs.msg import Transition

    def driver_and_rest(actions):
        (driver,) = [a for a in actions if a.kwargs.get("executable") == "actuator_driver"]
        return driver, [a for a in actions if "executable" not in a.kwargs]

    driver, rest = driver_and_rest(_launched(monkeypatch, tmp_path))
    assert type(driver).__name__ == "Node"
    assert {"autostart": False} not in driver.kwargs["parameters"]
    assert [type(a).__name__ for a in rest] == ["RegisterEventHandler"]  # the run's end

    actions = _launched(monkeypatch, tmp_path, lifecycle="launch")
    driver, rest = driver_and_rest(actions)
    assert type(driver).__name__ == "LifecycleNode"
    assert driver.kwargs["parameters"][-1] == {"autostart": False}
    assert [n.kwargs["executable"] for n in actions if "executable" in n.kwargs] == list(
        registry.start_order("open_loop")
    )
    handlers = [a.args[0] for a in rest if type(a).__name__ == "RegisterEventHandler"]
    (on_inactive,) = [h for h in handlers if type(h).__name__ == "OnStateTransition"]
    assert on_inactive.kwargs["target_lifecycle_node"] is driver
    assert (on_inactive.kwargs["start_state"], on_inactive.kwargs["goal_state"]) == (
        "configuring",
        "inactive",
    )
    (activate,) = on_inactive.kwargs["entities"]
    assert activate.kwargs["event"].kwargs["transition_id"] == Transition.TRANSITION_ACTIVATE
    (configure,) = [a for a in rest if type(a).__name__ == "EmitEvent"]
    change = configure.kwargs["event"]
    assert change.kwargs["transition_id"] == Transition.TRANSITION_CONFIGURE
    assert change.kwargs["lifecycle_node_matcher"].args == (driver,)

    driver, rest = driver_and_rest(_launched(monkeypatch, tmp_path, lifecycle="external"))
    assert type(driver).__name__ == "Node"
    assert driver.kwargs["parameters"][-1] == {"autostart": False}
    assert [type(a).__name__ for a in rest] == ["RegisterEventHandler"]
    with pytest.raises(ValueError, match="lifecycle:='manual'"):
        _launched(monkeypatch, tmp_path, lifecycle="manual")


def test_launch_file_refuses_an_unknown_graph(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="graph:='both'"):
        _launched(monkeypatch, tmp_path, graph="both")


def test_launch_file_fills_run_info_waits_for_its_graph_and_covers_the_flush(monkeypatch, tmp_path):
    """Issue 25 item 2: the recorder of a launched run gets the configuration snapshot,
    the generator its graph, and every node a sigterm_timeout beyond drain and flush."""
    config = REPO / "config" / "closed_loop_pi.yaml"
    scenario = REPO / "config" / "scenarios" / "default.yaml"
    actions = _launched(
        monkeypatch, tmp_path, graph="closed_loop", config=str(config), scenario=str(scenario)
    )
    nodes = {n.kwargs["executable"]: n for n in actions if type(n).__name__ == "Node"}
    assert {n.kwargs["sigterm_timeout"] for n in nodes.values()} == {"60"}
    assert {"graph": "closed_loop"} in nodes["reference_generator"].kwargs["parameters"]
    (info,) = [p for p in nodes["recorder"].kwargs["parameters"] if isinstance(p, dict)]
    assert info["scenario_name"] == "default" and info["plant_preset"] == "thesis_phs"
    assert "/**/pi_controller" in info["config_snapshot"]
    assert "23164" in info["config_snapshot"]  # the config file's gain


def test_launch_file_chooses_graph_and_config_together(monkeypatch, tmp_path):
    """graph:=closed_loop alone runs the PI configuration (config/closed_loop_pi.yaml):
    with the open-loop default.yaml its 10 kHz gains drove the 1 kHz bimorph into the
    driver's frequency guard (949 of 2000 samples held, 44 trips, measured with the real
    ros2 launch); config:=<a PI configuration> alone runs the closed loop, as
    ``piezo-openloop run --config`` does; no argument runs the open loop on default.yaml."""

    def started(**arguments):
        actions = _launched(monkeypatch, tmp_path, **arguments)
        nodes = {n.kwargs["executable"]: n for n in actions if type(n).__name__ == "Node"}
        files = {p for n in nodes.values() for p in n.kwargs["parameters"] if isinstance(p, str)}
        return nodes, files

    default = tmp_path / "config" / "default.yaml"
    scenario = tmp_path / "config" / "scenarios" / "default.yaml"
    nodes, files = started()
    assert list(nodes) == list(registry.start_order("open_loop"))
    assert files == {str(default), str(scenario)}
    assert {"graph": "open_loop"} in nodes["reference_generator"].kwargs["parameters"]

    nodes, files = started(graph="closed_loop")
    assert list(nodes) == list(registry.start_order("closed_loop"))
    assert files == {str(tmp_path / "config" / "closed_loop_pi.yaml"), str(scenario)}

    pi_config = REPO / "config" / "closed_loop_pi.yaml"
    nodes, files = started(config=str(pi_config))
    assert list(nodes) == list(registry.start_order("closed_loop"))
    assert {"graph": "closed_loop"} in nodes["reference_generator"].kwargs["parameters"]
    assert str(pi_config) in files

    nodes, _ = started(config=str(REPO / "config" / "default.yaml"))
    assert list(nodes) == list(registry.start_order("open_loop"))
    nodes, files = started(graph="open_loop", config=str(pi_config))  # both given: as given
    assert list(nodes) == list(registry.start_order("open_loop")) and str(pi_config) in files
