"""ROS 2 launch file: the manipulation (robosuite tabletop) graph, as ``salt_nav.launch.py``."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from salt_ros.ros.interfaces import NAMESPACE, NODES


def generate_launch_description():
    """Five nodes, one params file."""
    default = os.path.join(get_package_share_directory("salt_ros"), "params", "manip_graph.yaml")
    params = LaunchConfiguration("params")
    nodes = [
        Node(
            package="salt_ros",
            executable=name,
            name=name,
            namespace=NAMESPACE.strip("/"),
            parameters=[params],
            output="screen",
            emulate_tty=name == "human_interface",
        )
        for name in NODES
    ]
    return LaunchDescription([DeclareLaunchArgument("params", default_value=default), *nodes])
