"""The graph's wiring in one place: node names, topic, service and action names, QoS.

Names are relative: each node resolves them under its namespace, which the graph launcher and
the launch files set to ``NAMESPACE`` by default, so ``--ros-args -r __ns:=/robot1`` (or another
``namespace`` for the launcher) moves the whole graph. ``/diagnostics`` stays absolute: it is
the ROS-wide topic that diagnostic aggregators read.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

#: The graph's default namespace.
NAMESPACE = "/salt"

#: The nodes of a graph, in start order; the recorder is optional.
NODES = ("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter", "human_interface")
RECORDER = "bag_recorder"
#: The viewers' scene (markers), started with the graph, the sessions and the launch.
VIEWER = "scene_markers"
#: What stands in for sim_bridge in front of a real robot (Odometry in, Twist out).
ADAPTER = "robot_adapter"
#: The nodes that share the hand-over secret (parameter ``handover_secret_file``).
SIGNED = ("goal_filter", "policy_executor")
#: Executables that run several of the graph's nodes in one process, and those nodes.
COMPOSED = {"filter_with_monitor": ("goal_filter", "reach_avoid_monitor")}


def composed(nodes: tuple[str, ...]) -> tuple[str, ...]:
    """``nodes`` with the goal filter and its monitor as one process (filter_with_monitor)."""
    pair = COMPOSED["filter_with_monitor"]
    if not set(pair) <= set(nodes):
        return nodes
    return tuple(
        "filter_with_monitor" if n == "goal_filter" else n for n in nodes if n not in pair[1:]
    )


# Frames (REP 103 / REP 105): states, goals and outcomes are in the world frame; a command is
# in the robot's body frame. Diagnostics are not spatial and keep an empty frame_id.
WORLD_FRAME = "world"
BODY_FRAME = "base_link"


def status_name(node: str, namespace: str = NAMESPACE) -> str:
    """The /diagnostics status name of a graph's node: its fully qualified name."""
    return f"{namespace.rstrip('/')}/{node}"


# Topics.
STATE = "state"  # salt_msgs/StateStamped, sim_bridge -> everyone, at the control rate
ACTION = "action"  # salt_msgs/ActionStamped, policy_executor -> sim_bridge
GOAL_REQUEST = "goal_request"  # salt_msgs/GoalRequest, anyone -> goal_filter
GOAL_POSE = "goal_pose"  # geometry_msgs/PoseStamped, a viewer's goal tool -> goal_filter
SUGGESTION = "suggestion"  # salt_msgs/GoalSuggestion, goal_filter -> anyone
ACTIVE_GOAL = "active_goal"  # salt_msgs/GoalRequest, latched, policy_executor -> monitor
RELEASE_GOAL = "release_goal"  # salt_msgs/GoalRelease, goal_filter -> policy_executor (held)
OUTCOME = "outcome"  # salt_msgs/ExecutionOutcome, policy_executor -> anyone
MONITOR = "monitor"  # salt_msgs/MonitorStatus, reach_avoid_monitor -> anyone
SCENE = "scene"  # visualization_msgs/MarkerArray, scene_markers -> RViz, Foxglove, bags
ODOM = "odom"  # nav_msgs/Odometry, a robot -> robot_adapter (in place of sim_bridge)
CMD_VEL = "cmd_vel"  # geometry_msgs/Twist, robot_adapter -> the robot's base
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, absolute on purpose

# Services and the action.
EVALUATE_GOALS = "evaluate_goals"  # salt_msgs/EvaluateGoals, served by reach_avoid_monitor
EVALUATE_STATES = "evaluate_states"  # salt_msgs/EvaluateStates, reach_avoid_monitor (viewers)
RESET = "reset"  # salt_msgs/ResetState, served by sim_bridge
RESPOND = "respond"  # salt_msgs/RespondToSuggestion, served by goal_filter
EXECUTE_GOAL = "execute_goal"  # salt_msgs/ExecuteGoal action, served by policy_executor

#: Latched: a late subscriber still gets the last message (the active goal, or none).
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Goal requests: reliable and keep-all, so DDS never overwrites a request that the filter has
#: not taken yet (a keep-last history silently drops the oldest when a burst outruns the
#: reader): a sender that outruns the filter is slowed down by the transport instead, and the
#: filter's own bounded queue (``queue_size``) answers what it cannot take with "busy".
REQUESTS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000)
#: Decisions: reliable and keep-all for the same reason, towards the clients.
SUGGESTIONS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000)
#: The hand-over (the action's send_goal service, both ends): reliable and keep-all, because the
#: filter sends a batch's approvals back to back and a service's default history (keep-last
#: 10) would silently drop all but the last ten.
HANDOVER = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000)
#: Releases of held goals: reliable and keep-all, as a batch's releases go back to back.
RELEASES = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000)
LATCHED_TOPICS = (ACTIVE_GOAL,)
