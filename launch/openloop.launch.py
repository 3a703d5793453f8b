"""ros2 launch piezo_openloop openloop.launch.py [config:=FILE] [scenario:=FILE]

The seven nodes of the open-loop chain in namespace /piezo, every node reading the same
ROS 2 params files as `piezo-openloop run` (config/default.yaml and a scenario file).
For machines with a ROS 2 install (launch, launch_ros); elsewhere use
`piezo-openloop run`, which starts the same executables as separate processes.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from piezo_openloop.graph.launcher import START_ORDER  # recorder first, generator last


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory("piezo_openloop")
    config = LaunchConfiguration("config")
    scenario = LaunchConfiguration("scenario")
    actions = [
        # DDS stays on loopback unless the user set otherwise.
        SetEnvironmentVariable(
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ),
        DeclareLaunchArgument(
            "config", default_value=os.path.join(share, "config", "default.yaml")
        ),
        DeclareLaunchArgument(
            "scenario", default_value=os.path.join(share, "config", "scenarios", "default.yaml")
        ),
    ]
    for name in START_ORDER:
        actions.append(
            Node(
                package="piezo_openloop",
                executable=name,
                namespace="piezo",
                name=name,
                parameters=[config, scenario],
                output="screen",
            )
        )
    return LaunchDescription(actions)
