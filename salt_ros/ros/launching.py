"""The launch description both launch files share (ROS 2 installs; ``launch`` is not on PyPI)."""

from __future__ import annotations

from salt_ros.ros.interfaces import ADAPTER, COMPOSED, NAMESPACE, NODES, SIGNED, VIEWER

#: How the launch serves the person: ``terminal`` starts no human_interface (a launched
#: process cannot read the terminal: run ``ros2 run salt_ros human_interface`` in one), ``web``
#: starts the operator web page, ``accept`` / ``reject`` a scripted human_interface.
OPERATORS = ("terminal", "web", "accept", "reject")
#: What the graph drives: ``sim`` the task's simulator (sim_bridge), ``odometry`` a robot of
#: one's own that speaks nav_msgs/Odometry and geometry_msgs/Twist (robot_adapter).
ROBOTS = ("sim", "odometry")


def graph_launch_description(params_file: str):
    """The graph's nodes in the default namespace, with ``params`` as a launch argument.

    The goal filter and the executor share a hand-over secret: the file named by the
    ``handover_secret_file`` launch argument, or by default the user's own
    (``$ROS_HOME/salt_ros/handover.secret``, made on first use), which a node started later
    with ``ros2 run`` shares too.
    The ``operator`` launch argument (one of :data:`OPERATORS`) says who answers suggestions,
    ``robot`` (one of :data:`ROBOTS`) whether the simulator or one's own robot is driven, and
    ``compose:=true`` runs goal_filter and reach_avoid_monitor as one process.
    """
    import os

    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, LogInfo
    from launch.conditions import IfCondition, UnlessCondition
    from launch.substitutions import EqualsSubstitution, LaunchConfiguration
    from launch_ros.actions import Node

    share = get_package_share_directory("salt_ros")
    default = os.path.join(share, "params", params_file)
    params = LaunchConfiguration("params")
    operator = LaunchConfiguration("operator")
    secret = LaunchConfiguration("handover_secret_file")
    ns = NAMESPACE.strip("/")

    def node(name: str, condition=None, extra: dict | None = None):
        hosted = COMPOSED.get(name, (name,))
        return Node(
            package="salt_ros",
            executable=name,
            # a composed process keeps each node's own name (a name given here renames all)
            name=None if name in COMPOSED else name,
            namespace=ns,
            parameters=[
                params,
                *([{"handover_secret_file": secret}] if set(hosted) & set(SIGNED) else []),
                *([extra] if extra else []),
            ],
            output="screen",
            condition=condition,
        )

    def when(value: str):
        return IfCondition(EqualsSubstitution(operator, value))

    robot = LaunchConfiguration("robot")

    def robot_is(value: str):
        return IfCondition(EqualsSubstitution(robot, value))

    compose = LaunchConfiguration("compose")
    pair = COMPOSED["filter_with_monitor"]

    def condition(name: str):
        if name == "sim_bridge":
            return robot_is("sim")
        return UnlessCondition(compose) if name in pair else None

    nodes = [node(name, condition(name)) for name in NODES if name != "human_interface"]
    nodes.append(node("filter_with_monitor", IfCondition(compose)))
    nodes.append(node(ADAPTER, robot_is("odometry")))
    nodes.append(node(VIEWER))  # markers for RViz and Foxglove: watches, never commands
    nodes += [
        node("web_interface", when("web")),
        node("human_interface", when("accept"), {"mode": "accept"}),
        node("human_interface", when("reject"), {"mode": "reject"}),
        LogInfo(
            condition=when("terminal"),
            msg=[
                "human_interface is not started by this launch (a launched process cannot "
                "read your terminal). In another terminal: ros2 run salt_ros human_interface "
                f"--ros-args -r __ns:=/{ns} --params-file ",
                params,
            ],
        ),
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument("params", default_value=default),
            DeclareLaunchArgument(
                "handover_secret_file",
                default_value="",
                description="the hand-over secret file (mode 0600); empty: the user's default",
            ),
            DeclareLaunchArgument(
                "operator",
                default_value="terminal",
                choices=list(OPERATORS),
                description="who answers suggestions: " + ", ".join(OPERATORS),
            ),
            DeclareLaunchArgument(
                "robot",
                default_value="sim",
                choices=list(ROBOTS),
                description="sim: the task's simulator (sim_bridge); odometry: your robot, "
                "through robot_adapter (odom in, cmd_vel out; docs/your_robot.md)",
            ),
            DeclareLaunchArgument(
                "compose",
                default_value="false",
                choices=["true", "false"],
                description="true: goal_filter and reach_avoid_monitor in one process "
                "(filter_with_monitor): one round trip fewer per decision, one fate for both",
            ),
            *nodes,
        ]
    )
