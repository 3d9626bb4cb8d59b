"""robot_adapter: puts SALT in front of a robot that speaks nav_msgs/Odometry and Twist.

Takes the place of sim_bridge (``ros2 launch salt_ros salt_nav.launch.py robot:=odometry``):
the robot's ``odom`` (nav_msgs/Odometry, REP 103) becomes the task's ``state``, and the
executor's ``action`` becomes ``cmd_vel`` (geometry_msgs/Twist, body frame). The conversions
are the task's own (``Environment.state_of_pose`` and ``twist_of_action``: the one place where
the task's conventions meet ROS's).

The executor's safe zero command (an all-zero action) is a stop: the zero twist. The robot
moves only while the executor runs a checked goal (``active_goal`` names one) and its
command is fresh (at most ``command_timeout`` old). Otherwise, and for any command it cannot
use, the adapter sends the zero twist at ``stop_rate_hz``: a robot whose executor went quiet,
finished or stopped stands still. Odometry in another frame than ``odom_frame``, or not finite,
is refused (and said, once per second): the state then goes stale and the executor stops the
run, so a wrong frame stops the robot instead of steering it.
"""

from __future__ import annotations

import math
import time

import torch
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from salt_msgs.msg import ActionStamped, GoalRequest, StateStamped

from salt_ros.core.errors import InvalidInputError
from salt_ros.ros import interfaces as names
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    positive,
    publisher_of,
    run,
)
from salt_ros.ros.conversions import state_to_msg, yaw_of_quaternion


class RobotAdapter(SaltNode):
    """Odometry in, Twist out, for a planar robot the task's environment describes."""

    def __init__(self):
        super().__init__("robot_adapter", namespace=names.NAMESPACE)
        self.env = declare_env(self)
        try:  # the task must have a planar robot (its state a pose, its actions velocities)
            self.env.pose_of_state(self.env.state_space.low_tensor())
        except NotImplementedError as exc:
            raise ParameterError(f"parameter 'env': {exc}") from exc
        self.frame = declare(
            self, "odom_frame", names.WORLD_FRAME, "the frame odometry must be in (the world's)"
        )
        self.command_timeout = declare(
            self,
            "command_timeout",
            0.35,
            "s a command is used before the robot is stopped",
            positive,
            bounds=(0.001, 60.0),
            live=lambda v: setattr(self, "command_timeout", v),
        )
        stop_rate = declare(
            self,
            "stop_rate_hz",
            20.0,
            "Hz of the zero twist while the robot must stand still",
            positive,
            bounds=(0.1, 1000.0),
        )
        self.active = ""  # the running goal's request id ('' idle)
        self.command: Twist | None = None
        self.command_wall = -math.inf
        self.steps = 0
        self.refused_wall = -math.inf
        self.state_pub = self.create_publisher(StateStamped, names.STATE, 10)
        self.cmd_pub = self.create_publisher(Twist, names.CMD_VEL, 10)
        odom_sub = self.create_subscription(Odometry, names.ODOM, self.on_odometry, 10)
        action_sub = self.create_subscription(ActionStamped, names.ACTION, self.on_action, 10)
        self.create_subscription(
            GoalRequest, names.ACTIVE_GOAL, self.on_active_goal, names.LATCHED
        )
        self.create_timer(1.0 / stop_rate, self.hold)
        Needs(
            self,
            dict(
                [
                    publisher_of(odom_sub, "the robot"),
                    publisher_of(action_sub, "policy_executor"),
                ]
            ),
            f"the robot is sent the zero twist on {self.cmd_pub.topic_name}",
        )

    def on_odometry(self, msg: Odometry) -> None:
        """Publish the task's state of the robot's pose, or refuse odometry it cannot use."""
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if msg.header.frame_id != self.frame:
            return self.refuse(f"odometry in frame {msg.header.frame_id!r}, not {self.frame!r}")
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values):
            return self.refuse(f"odometry that is not finite: {values}")
        yaw = yaw_of_quaternion(q.x, q.y, q.z, q.w)
        state = self.env.state_of_pose(p.x, p.y, yaw, msg.twist.twist.linear.x)
        stamp = msg.header.stamp
        if stamp.sec == 0 and stamp.nanosec == 0:  # an unstamped odometry: its arrival
            stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(state_to_msg(self.env, state, stamp, self.steps))
        self.steps += 1
        return None

    def refuse(self, why: str) -> None:
        """Say (at most once a second) why odometry is not used; the state then goes stale."""
        now = time.monotonic()
        if now - self.refused_wall >= 1.0:
            self.refused_wall = now
            self.get_logger().warn(f"refusing {why}: no state is published from it")

    def on_active_goal(self, msg: GoalRequest) -> None:
        """Track whether a checked goal runs (the executor's latched active goal)."""
        self.active = msg.request_id
        if not self.active:
            self.stop()

    def on_action(self, msg: ActionStamped) -> None:
        """Send the command of a running goal's action; stop for one it cannot use."""
        if not self.active:
            return self.stop()
        try:
            a = torch.tensor(list(msg.action), dtype=torch.float32)
            if a.numel() != self.env.action_space.dim or not bool(torch.isfinite(a).all()):
                raise InvalidInputError(f"malformed action {list(msg.action)}")
            if not bool(a.ne(0).any()):  # the executor's safe zero command: a stop, not a
                return self.stop()  # zero turn rate at the car's speed
            forward, turn = self.env.twist_of_action(a)
        except InvalidInputError as exc:
            self.get_logger().warn(f"{exc}: stopping the robot")
            return self.stop()
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = float(forward), float(turn)
        self.command, self.command_wall = cmd, time.monotonic()
        self.cmd_pub.publish(cmd)
        return None

    def stop(self) -> None:
        """Forget the command and send the zero twist."""
        self.command = None
        self.cmd_pub.publish(Twist())

    def hold(self) -> None:
        """The zero twist whenever no fresh command of a running goal is held."""
        stale = time.monotonic() - self.command_wall > self.command_timeout
        if self.command is None or stale or not self.active:
            self.stop()


def main() -> None:
    """Entry point: ``ros2 run salt_ros robot_adapter``."""
    run(RobotAdapter, threads=1)


if __name__ == "__main__":
    main()
