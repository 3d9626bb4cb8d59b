"""ROS 2 launch file: the tabletop graph (`ros2 launch salt_ros salt_manip.launch.py`)."""

from salt_ros.ros.launching import graph_launch_description


def generate_launch_description():
    """The five nodes with params/manip_graph.yaml."""
    return graph_launch_description("manip_graph.yaml")
