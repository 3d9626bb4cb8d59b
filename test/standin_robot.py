"""A stand-in robot for tests: speaks only nav_msgs/Odometry (out) and geometry_msgs/Twist (in).

A unicycle in ROS's conventions (REP 103: x forward, yaw counter-clockwise from +x), integrated
exactly at ``--rate`` Hz in real time with the latest command held, as a mobile base does; a
command older than 0.5 s stops it (a base's own cmd_vel timeout). It knows nothing of SALT.
SIGUSR1 mutes its odometry (it keeps moving on what it was told): a robot whose odometry is
lost, for the test that the graph stops it.

    python test/standin_robot.py --x -3 --y 0 --yaw 0
"""

from __future__ import annotations

import argparse
import math
import signal
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node


class StandIn(Node):
    """The robot: a pose, the latest twist, odometry at a fixed rate."""

    def __init__(self, args):
        super().__init__("standin_robot", namespace=args.namespace)
        self.x, self.y, self.yaw = args.x, args.y, args.yaw
        self.v = self.w = 0.0
        self.cmd_wall = -math.inf
        self.dt = 1.0 / args.rate
        self.frame = args.frame
        self.muted = False
        self.pub = self.create_publisher(Odometry, "odom", 10)
        self.create_subscription(Twist, "cmd_vel", self.on_cmd, 10)
        self.create_timer(self.dt, self.tick)

    def on_cmd(self, msg: Twist) -> None:
        self.v, self.w, self.cmd_wall = msg.linear.x, msg.angular.z, time.monotonic()

    def tick(self) -> None:
        if time.monotonic() - self.cmd_wall > 0.5:
            self.v = self.w = 0.0
        v, w, t = self.v, self.w, self.dt
        if abs(w) < 1e-9:
            self.x += v * t * math.cos(self.yaw)
            self.y += v * t * math.sin(self.yaw)
        else:
            self.x += v / w * (math.sin(self.yaw + w * t) - math.sin(self.yaw))
            self.y -= v / w * (math.cos(self.yaw + w * t) - math.cos(self.yaw))
        self.yaw = math.atan2(math.sin(self.yaw + w * t), math.cos(self.yaw + w * t))
        if self.muted:
            return
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.x, self.y
        msg.pose.pose.orientation.z = math.sin(self.yaw / 2)
        msg.pose.pose.orientation.w = math.cos(self.yaw / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self.pub.publish(msg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--x", type=float, default=0.0)
    ap.add_argument("--y", type=float, default=0.0)
    ap.add_argument("--yaw", type=float, default=0.0, help="rad, counter-clockwise from +x")
    ap.add_argument("--rate", type=float, default=10.0, help="odometry Hz")
    ap.add_argument("--frame", default="world", help="odometry's frame_id")
    ap.add_argument("--namespace", default="/salt")
    args = ap.parse_args()
    rclpy.init()
    node = StandIn(args)
    signal.signal(signal.SIGUSR1, lambda *_: setattr(node, "muted", True))
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
