"""scene_markers: the world, the robot, the goals and the executed path for RViz and Foxglove.

Publishes ``scene`` (visualization_msgs/MarkerArray, frame ``world``) at ``rate_hz``: the
environment's scene (walls, discs, the goal line, the tabletop's objects), the robot at its
latest state, the latest request (orange) and proposal (green), the path of the goal being
executed (blue), and, for tasks whose environment draws one, the value map of that goal at the
current state (green where V <= the monitor's approve threshold), computed by the
reach_avoid_monitor itself (``evaluate_states``), never by a copy of the value. The graph's
bags record it. It only watches: nothing here can move the robot.
"""

from __future__ import annotations

import torch
from salt_msgs.msg import GoalRequest, GoalSuggestion, StateStamped
from salt_msgs.srv import EvaluateStates
from visualization_msgs.msg import MarkerArray

from salt_ros.core.errors import InvalidInputError
from salt_ros.ros import interfaces as names
from salt_ros.ros import markers
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import Needs, declare, declare_env, non_negative, positive, run
from salt_ros.ros.conversions import request_from_msg
from salt_ros.safety.goal_filter import goal_tensor


class SceneMarkers(SaltNode):
    """Turns the graph's topics into markers; holds plumbing only (markers.py draws)."""

    def __init__(self):
        super().__init__("scene_markers", namespace=names.NAMESPACE)
        self.env = declare_env(self)
        self.scene = self.env.scene()
        rate = declare(self, "rate_hz", 5.0, "Hz of the MarkerArray", positive, bounds=(0.1, 100))
        self.trail_length = declare(
            self, "trail_length", 2000, "points of the executed path kept", positive
        )
        self.map_size = declare(
            self,
            "value_map_size",
            31,
            "points per side of the value map (0: none)",
            non_negative,
            bounds=(0, 201),
        )
        map_period = declare(
            self, "value_map_period", 2.0, "s between value maps", positive, bounds=(0.1, 3600)
        )
        self.state: StateStamped | None = None
        self.requested = self.proposed = None  # (ns, position, radius)
        self.active = ""
        self.active_goal: torch.Tensor | None = None
        self.trail: list[tuple[float, float, float]] = []
        self.value_map = None
        self.pending = None
        self.pub = self.create_publisher(MarkerArray, names.SCENE, 10)
        state_sub = self.create_subscription(StateStamped, names.STATE, self.on_state, 10)
        self.create_subscription(
            GoalSuggestion, names.SUGGESTION, self.on_suggestion, names.SUGGESTIONS
        )
        self.create_subscription(
            GoalRequest, names.ACTIVE_GOAL, self.on_active_goal, names.LATCHED
        )
        self.map_cli = self.create_client(EvaluateStates, names.EVALUATE_STATES)
        self.create_timer(1.0 / rate, self.publish)
        if self.map_size > 0 and self.env.value_map(self.env.sample_states(1)[0], 2):
            self.create_timer(map_period, self.request_map)
        Needs(
            self,
            {
                f"a bridge (publishing {state_sub.topic_name})": lambda: (
                    state_sub.get_publisher_count() > 0
                )
            },
            f"the static scene is published on {self.pub.topic_name}",
        )

    # ------------------------------------------------------------------------- inputs
    def on_state(self, msg: StateStamped) -> None:
        """Keep the latest state; extend the running goal's path."""
        if len(msg.state) != self.env.state_space.dim:
            return
        self.state = msg
        if self.active:
            robot = self.scene.get("robot", {})
            if "index" in robot:
                self.trail.append(markers.point_at(list(msg.state), robot["index"]))
                del self.trail[: -self.trail_length]

    def _goal_place(self, req: GoalRequest):
        """Where a request's goal is drawn: its position, or its object's current place."""
        if req.kind == GoalRequest.DISCRETE:
            for o in self.scene.get("objects", []):
                if o["id"] == req.object_id and self.state is not None:
                    return markers.point_at(list(self.state.state), o["index"]), 1.3 * o["radius"]
            return None
        p = req.position
        return (p.x, p.y, p.z), float(self.scene.get("goal_radius", markers.GOAL_RADIUS))

    def on_suggestion(self, msg: GoalSuggestion) -> None:
        """The latest decision's requested and proposed goals, drawn at once.

        An accepted alternative is answered again (APPROVED, with the proposal it executes):
        the proposal stays drawn.
        """
        self.requested = self._goal_place(msg.requested) if msg.requested.request_id else None
        shown = msg.status in (GoalSuggestion.ALTERNATIVE, GoalSuggestion.APPROVED)
        has_proposal = shown and msg.proposed.request_id
        self.proposed = self._goal_place(msg.proposed) if has_proposal else None
        self.publish()  # a decision is never missed between two periodic arrays

    def on_active_goal(self, msg: GoalRequest) -> None:
        """A new running goal starts a new path; idle keeps the last one on screen."""
        if msg.request_id and msg.request_id != self.active:
            self.trail = []
            try:
                self.active_goal = goal_tensor(self.env, request_from_msg(msg))
            except InvalidInputError:
                self.active_goal = None
        self.active = msg.request_id

    # ------------------------------------------------------------------------ outputs
    def request_map(self) -> None:
        """Ask the monitor for V over the environment's grid, for the goal being executed."""
        if self.state is None or self.active_goal is None or self.pending is not None:
            return
        if not self.map_cli.service_is_ready():
            return
        s = torch.tensor(list(self.state.state), dtype=torch.float32)
        grid = self.env.value_map(s, self.map_size)
        n = grid["states"].shape[0]
        goals = self.active_goal.reshape(1, -1).expand(n, -1)
        req = EvaluateStates.Request(
            states=grid["states"].reshape(-1).tolist(),
            state_dim=int(grid["states"].shape[1]),
            goals=goals.reshape(-1).tolist(),
            goal_dim=int(goals.shape[1]),
        )
        self.pending = self.map_cli.call_async(req)
        self.pending.add_done_callback(lambda f, g=grid: self.on_map(f, g))

    def on_map(self, future, grid: dict) -> None:
        """Keep the monitor's map (or drop it, and say why, if it could not make one)."""
        self.pending = None
        resp = future.result()
        if resp is None or not resp.ok:
            why = resp.message if resp is not None else "no answer"
            self.get_logger().warn(f"value map: {why}", throttle_duration_sec=10.0)
            return
        self.value_map = (grid, list(resp.values), float(resp.approve_threshold))

    def publish(self) -> None:
        """The whole scene, every marker in one array (a late viewer sees everything)."""
        stamp = self.get_clock().now().to_msg()
        out = markers.world_markers(self.scene, stamp)
        if self.state is not None:
            out += markers.robot_markers(self.env, self.scene, list(self.state.state), stamp)
        for ns, goal, rgba in (
            ("requested", self.requested, markers.REQUESTED),
            ("proposed", self.proposed, markers.PROPOSED),
        ):
            if goal is not None:
                out.append(markers.goal_marker(ns, goal[0], rgba, goal[1], stamp))
        if len(self.trail) > 1:
            out.append(markers.trail_marker(self.trail, stamp))
        if self.value_map is not None:
            grid, values, tau = self.value_map
            tau = tau if tau == tau else 0.0  # NaN: uncalibrated, the sign
            out.append(markers.value_map_marker(grid, values, tau, stamp))
        self.pub.publish(markers.scene_array(out))


def main() -> None:
    """Entry point: ``ros2 run salt_ros scene_markers``."""
    run(SceneMarkers, threads=1)


if __name__ == "__main__":
    main()
