"""The launch description both launch files share (ROS 2 installs; ``launch`` is not on PyPI)."""

from __future__ import annotations

from salt_ros.ros.interfaces import NAMESPACE, NODES


def graph_launch_description(params_file: str):
    """The graph's nodes in the default namespace, with ``params`` as a launch argument."""
    import os

    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    share = get_package_share_directory("salt_ros")
    default = os.path.join(share, "params", params_file)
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
