"""The live trackside graph for a full ROS 2 install: ``ros2 launch suspension_analysis trackside.launch.py``.

    ros2 launch suspension_analysis trackside.launch.py [bag:=PATH [rate:=1.0] [loop:=false]]
        [record:=DIR] [live_view:=true [port:=8765]] [vehicle_file:=FILE]

Starts ``imu_gps_fusion``, ``load_estimator`` and ``slip_inversion`` with their parameter files from the
package's ``config/`` (``<node>.yaml``) and one ``vehicle_file`` for all three (unset, the default: the
bundled vehicle; the nodes' optional-parameter rule, ``suspension_analysis.nodes.common``), and
optionally ``bag_replay`` (``bag:=``; without it the graph subscribes to the car's live topics),
``bag_record`` (``record:=``: the output topics into a new mcap bag) and the live view on
http://127.0.0.1:PORT/. Without ``ros2 launch`` the same graph is started by the ``trackside`` runner
(``suspension_analysis/trackside.py``). Keep DDS on loopback: source ``scripts/env.sh``
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the Fast DDS profile) first.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from launch import LaunchDescription

PACKAGE = "suspension_analysis"
GRAPH_NODES = ("imu_gps_fusion", "load_estimator", "slip_inversion")
OUTPUT_TOPICS = [
    "/fusion/odometry",
    "/fusion/racing_line",
    "/chassis/corner_loads",
    "/chassis/state",
    "/tyres/slip",
    "/diagnostics",
]


def _is_set(name: str) -> IfCondition:
    """True when the launch argument ``name`` is not empty."""
    return IfCondition(PythonExpression(["'", LaunchConfiguration(name), "' != ''"]))


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    args = [
        DeclareLaunchArgument("bag", default_value="", description="bag to replay ('' = live topics)"),
        DeclareLaunchArgument("rate", default_value="1.0", description="replay speed factor"),
        DeclareLaunchArgument("loop", default_value="false", description="replay in a loop"),
        DeclareLaunchArgument("record", default_value="", description="record the outputs to this new bag"),
        DeclareLaunchArgument("live_view", default_value="false", description="serve the live view"),
        DeclareLaunchArgument("port", default_value="8765", description="live view port on 127.0.0.1"),
        DeclareLaunchArgument(
            "vehicle_file",
            default_value="",
            description="vehicle YAML for every node ('' = unset: each node resolves the bundled vehicle)",
        ),
    ]
    vehicle = {"vehicle_file": LaunchConfiguration("vehicle_file")}
    nodes = [
        Node(
            package=PACKAGE,
            executable=name,
            name=name,
            output="screen",
            parameters=[os.path.join(config, f"{name}.yaml"), vehicle],
        )
        for name in GRAPH_NODES
    ]
    nodes.append(
        Node(
            package=PACKAGE,
            executable="bag_record",
            name="bag_record",
            output="screen",
            condition=_is_set("record"),
            parameters=[{"output": LaunchConfiguration("record"), "topics": OUTPUT_TOPICS}],
        )
    )
    nodes.append(
        Node(
            package=PACKAGE,
            executable="live_view",
            name="live_view",
            output="screen",
            condition=IfCondition(LaunchConfiguration("live_view")),
            arguments=[
                "--config",
                os.path.join(config, "live_view.yaml"),
                "--port",
                LaunchConfiguration("port"),
            ],
        )
    )
    nodes.append(
        Node(
            package=PACKAGE,
            executable="bag_replay",
            name="bag_replay",
            output="screen",
            condition=_is_set("bag"),
            parameters=[
                {
                    "bag": LaunchConfiguration("bag"),
                    "rate": LaunchConfiguration("rate"),
                    "loop": LaunchConfiguration("loop"),
                    "wait_for_subscribers": 1,
                }
            ],
        )
    )
    return LaunchDescription([*args, *nodes])
