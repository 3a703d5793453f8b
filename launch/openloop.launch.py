"""ros2 launch piezo_openloop openloop.launch.py [graph:=open_loop|closed_loop]
    [config:=FILE] [scenario:=FILE] [bag:=DIR] [namespace:=NS]
    [lifecycle:=autostart|launch|external]

The nodes of one graph of the registry (piezo_openloop/registry.py), in its start order:
by default the open-loop chain (reference_generator, input_shaper, creep_compensator,
hysteresis_inverse, actuator_driver, plant_simulator, recorder), or with
``graph:=closed_loop`` the thesis's PI baseline (pi_controller in place of the three
stages).  The two arguments default together, as ``piezo-openloop run`` does: no ``config``
gives ``config/default.yaml``, or for ``graph:=closed_loop`` the thesis's PI configuration
``config/closed_loop_pi.yaml`` (the open-loop configuration would run the PI's 10 kHz
gains on the 1 kHz bimorph, whose frequency guard then holds half the samples); no
``graph`` gives ``closed_loop`` when the config has a ``pi_controller`` section, else
``open_loop`` (:func:`graph_and_config`).  Every node reads the same
ROS 2 params files as ``piezo-openloop run`` (keyed ``/**/<node>``, so any namespace
works).  The launch shuts down when the reference generator has finished the run; the
recorder then finalizes the bag.  Each node gets ``sigterm_timeout`` = :data:`SIGTERM_TIMEOUT`
(launch's SIGINT, then SIGTERM after that many seconds): long enough for a node's drain
until the end-of-stream came through (40 s at most) and its flush (10 s at most).  The
recorder gets the run's configuration snapshot (RunInfo ``config_yaml``, ``scenario``,
``plant_preset``), resolved from the same files as ``piezo-openloop run`` does; the
generator gets ``graph``, so it waits for every node of that graph.

The actuator driver is a managed (lifecycle) node (docs/interfaces.md "Actuator driver:
lifecycle"); ``lifecycle`` says who brings it up: ``autostart`` (default) it configures
and activates itself; ``launch``: it is a launch_ros ``LifecycleNode`` started with
``autostart: false``, and this file asks ``configure`` at start and ``activate`` once
the transition event says it is ``inactive``; ``external``: ``autostart: false``, it
waits unconfigured for the user's lifecycle manager.  The generator starts only once
the driver is active.

Without a ROS 2 install (no ``launch``), ``piezo-openloop run`` starts the same
executables as separate processes.
"""

import os

from piezo_openloop.registry import CLOSED_LOOP, GRAPHS, OPEN_LOOP, start_order

PACKAGE = "piezo_openloop"
#: seconds between launch's SIGINT and SIGTERM to a node (covers drain and flush)
SIGTERM_TIMEOUT = "60"
#: values of the ``lifecycle`` argument: who drives the driver's transitions
LIFECYCLE = ("autostart", "launch", "external")
DRIVER = "actuator_driver"


#: the configuration of each graph when ``config`` is not given (config/NAME.yaml)
GRAPH_CONFIG = {OPEN_LOOP: "default.yaml", CLOSED_LOOP: "closed_loop_pi.yaml"}


def graph_and_config(graph: str, config: str, share: str) -> tuple[str, str]:
    """The graph and the configuration file a launch runs, from the ``graph`` and
    ``config`` arguments ('' = not given) and the package's share directory: a missing
    config is the graph's own (:data:`GRAPH_CONFIG`), a missing graph the config's (the
    closed loop when it has a ``pi_controller`` section, as ``piezo-openloop run``
    chooses; a file that does not read gives the open loop, and the nodes name it)."""
    if not graph and config:
        from pathlib import Path

        from piezo_openloop.errors import UserError
        from piezo_openloop.graph.runconfig import names_node

        try:
            graph = CLOSED_LOOP if names_node(Path(config), "pi_controller") else OPEN_LOOP
        except (UserError, OSError, ValueError):
            graph = OPEN_LOOP
    graph = graph or OPEN_LOOP
    if graph not in GRAPHS:
        raise ValueError(f"graph:='{graph}' is not one of {list(GRAPHS)}")
    return graph, config or os.path.join(share, "config", GRAPH_CONFIG[graph])


def node_plan(graph: str) -> list[str]:
    """The executables this launch file starts for ``graph``, in order."""
    if graph not in GRAPHS:
        raise ValueError(f"graph:='{graph}' is not one of {list(GRAPHS)}")
    return list(start_order(graph))


def run_info_params(graph: str, config: str, scenario: str) -> dict[str, str]:
    """The recorder's RunInfo parameters for a launched run: the configuration snapshot
    (as ``piezo-openloop run`` writes it), the scenario's name, the plant preset.  Empty
    values where the files do not resolve (the nodes then refuse them by name)."""
    from pathlib import Path

    from piezo_openloop.errors import UserError
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml

    try:
        run = resolve_run(config, scenario, graph=graph)
    except (UserError, ValueError, OSError):
        return {}
    out = {"scenario_name": Path(scenario).stem, "config_snapshot": ""}
    out["plant_preset"] = run["plant_simulator"]["preset"]
    rec = dict(run["recorder"], **out)
    out["config_snapshot"] = run_params_yaml({**run, "recorder": rec})
    return out


def managed_driver(driver) -> list:
    """``lifecycle:=launch``: ask ``configure`` now, ``activate`` once the driver's
    transition event says configuring -> inactive (a later deactivate is not undone)."""
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.events import matches_action
    from launch_ros.event_handlers import OnStateTransition
    from launch_ros.events.lifecycle import ChangeState
    from lifecycle_msgs.msg import Transition

    def change(transition_id: int):
        return EmitEvent(
            event=ChangeState(
                lifecycle_node_matcher=matches_action(driver), transition_id=transition_id
            )
        )

    activate = OnStateTransition(
        target_lifecycle_node=driver,
        start_state="configuring",
        goal_state="inactive",
        entities=[change(Transition.TRANSITION_ACTIVATE)],
    )
    return [RegisterEventHandler(activate), change(Transition.TRANSITION_CONFIGURE)]


def _nodes(context, *args, **kwargs):
    from ament_index_python.packages import get_package_share_directory
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch_ros.actions import Node

    config = dict(context.launch_configurations)
    share = get_package_share_directory(PACKAGE)
    config["graph"], config["config"] = graph_and_config(
        config.get("graph", ""), config.get("config", ""), share
    )
    params = [config["config"], config["scenario"]]
    bag = config.get("bag", "")
    lifecycle = config.get("lifecycle", "autostart")
    if lifecycle not in LIFECYCLE:
        raise ValueError(f"lifecycle:='{lifecycle}' is not one of {list(LIFECYCLE)}")
    actions = []
    for name in node_plan(config["graph"]):
        extra = []
        node_class = Node
        if name == "recorder":
            extra = [run_info_params(config["graph"], *params)]
            extra += [{"bag_path": bag}] if bag else []
        if name == "reference_generator":
            extra = [{"graph": config["graph"]}]
        if name == DRIVER and lifecycle != "autostart":
            extra = [{"autostart": False}]
            if lifecycle == "launch":
                from launch_ros.actions import LifecycleNode as node_class
        node = node_class(
            package=PACKAGE,
            executable=name,
            name=name,
            namespace=config["namespace"],
            parameters=[*params, *extra],
            output="screen",
            sigterm_timeout=SIGTERM_TIMEOUT,
        )
        actions.append(node)
        if name == DRIVER and lifecycle == "launch":
            actions += managed_driver(node)
        if name == "reference_generator":
            # The run is over when the generator exits: shut the launch down (SIGINT to
            # every node; the recorder drains and finalizes its bag).
            actions.append(
                RegisterEventHandler(
                    OnProcessExit(
                        target_action=node,
                        on_exit=[EmitEvent(event=Shutdown(reason="the run is over"))],
                    )
                )
            )
    return actions


def generate_launch_description():
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable

    share = get_package_share_directory(PACKAGE)
    return LaunchDescription(
        [
            # DDS stays on loopback unless the user set otherwise.
            SetEnvironmentVariable(
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
            ),
            DeclareLaunchArgument(
                "graph",
                default_value="",
                description=f"one of {list(GRAPHS)}; '' = closed_loop when the config has a "
                "pi_controller section, else open_loop",
            ),
            DeclareLaunchArgument(
                "config",
                default_value="",
                description="run configuration (ROS 2 params file); '' = config/"
                f"{GRAPH_CONFIG[OPEN_LOOP]}, or config/{GRAPH_CONFIG[CLOSED_LOOP]} for "
                "graph:=closed_loop",
            ),
            DeclareLaunchArgument(
                "scenario",
                default_value=os.path.join(share, "config", "scenarios", "default.yaml"),
                description="scenario (ROS 2 params file)",
            ),
            DeclareLaunchArgument(
                "bag", default_value="", description="output bag folder ('' = bags/run_<time>)"
            ),
            DeclareLaunchArgument(
                "namespace", default_value="/piezo", description="namespace of every node"
            ),
            DeclareLaunchArgument(
                "lifecycle",
                default_value="autostart",
                description="who configures and activates actuator_driver: autostart (it "
                "does), launch (this file, over its lifecycle services) or external (a "
                "lifecycle manager of yours)",
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
