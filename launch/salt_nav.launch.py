"""ROS 2 launch file: the navigation graph (`ros2 launch salt_ros salt_nav.launch.py`)."""

from salt_ros.ros.launching import graph_launch_description


def generate_launch_description():
    """The graph with params/nav_graph.yaml (robot:=odometry: robot_adapter, no simulator)."""
    return graph_launch_description("nav_graph.yaml")
