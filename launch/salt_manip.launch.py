"""ROS 2 launch file: the tabletop graph (`ros2 launch salt_ros salt_manip.launch.py`)."""

from salt_ros.ros.launching import graph_launch_description


def generate_launch_description():
    """The graph with params/manip_graph.yaml (the tabletop has no robot:=odometry path)."""
    return graph_launch_description("manip_graph.yaml")
