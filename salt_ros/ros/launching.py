"""The launch description both launch files share (ROS 2 installs; ``launch`` is not on PyPI)."""

from __future__ import annotations

from pathlib import Path

from salt_ros.ros.interfaces import NAMESPACE, NODES, SIGNED


def graph_launch_description(params_file: str):
    """The graph's nodes in the default namespace, with ``params`` as a launch argument.

    The goal filter and the executor share a hand-over secret: the file named by the
    ``handover_secret_file`` launch argument, or a fresh one (mode 0600) made for this launch.
    """
    import os
    import tempfile

    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    from salt_ros.safety.handover import make_secret_file

    share = get_package_share_directory("salt_ros")
    default = os.path.join(share, "params", params_file)
    params = LaunchConfiguration("params")
    fresh = make_secret_file(Path(tempfile.mkdtemp(prefix="salt_launch_")) / "handover.secret")
    secret = LaunchConfiguration("handover_secret_file")
    nodes = [
        Node(
            package="salt_ros",
            executable=name,
            name=name,
            namespace=NAMESPACE.strip("/"),
            parameters=[params, *([{"handover_secret_file": secret}] if name in SIGNED else [])],
            output="screen",
            emulate_tty=name == "human_interface",
        )
        for name in NODES
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument("params", default_value=default),
            DeclareLaunchArgument("handover_secret_file", default_value=str(fresh)),
            *nodes,
        ]
    )
