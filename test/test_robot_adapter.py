"""A robot in the loop: the graph without sim_bridge, in front of a robot that speaks ROS only.

The stand-in robot (test/standin_robot.py, its own process) publishes nav_msgs/Odometry and
obeys geometry_msgs/Twist, in REP 103 conventions, and knows nothing of SALT; robot_adapter
takes sim_bridge's place. The filter must approve and bring it to a safe goal, propose an
alternative for an unsafe one and bring it there once accepted, and stop it when its odometry
is lost or in the wrong frame; between runs the robot is sent the zero twist.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import Twist
from salt_msgs.msg import GoalSuggestion

from salt_ros.core.outcome import Outcome
from salt_ros.ros import interfaces
from salt_ros.ros.client import GraphClient
from salt_ros.ros.graph import Graph

pytestmark = pytest.mark.graph

ROBOT = Path(__file__).with_name("standin_robot.py")
NODES = ("robot_adapter", "reach_avoid_monitor", "policy_executor", "goal_filter")
# The car's SAFE_START and OOD_START of test_graph_e2e, as ROS poses: yaw = pi/2 - phi.
SAFE = (-3.0, 0.0, 0.0)
OOD = (1.391, 2.514, math.pi / 2 - 0.506)


class Client(GraphClient):
    """The test's node: the graph's client, and a listener on the robot's cmd_vel."""

    def __init__(self):
        super().__init__("salt_robot_test")
        self.twists: list[Twist] = []
        self.node.create_subscription(Twist, interfaces.CMD_VEL, self.twists.append, 50)


@contextlib.contextmanager
def robot(pose, domain_env, frame="world"):
    """The stand-in robot at a pose, as its own process."""
    x, y, yaw = pose
    proc = subprocess.Popen(
        [sys.executable, str(ROBOT), f"--x={x}", f"--y={y}", f"--yaw={yaw}", f"--frame={frame}"],
        env=domain_env,
    )
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="module")
def graph():
    domain = str(40 + os.getpid() % 30)
    env = {**os.environ, "ROS_DOMAIN_ID": domain}
    os.environ["ROS_DOMAIN_ID"] = domain
    g = Graph("params/nav_graph.yaml", nodes=NODES, env=env)
    rclpy.init()
    c = Client()
    try:
        yield g, c, env
    finally:
        c.node.destroy_node()
        rclpy.shutdown()
        codes = g.stop(timeout=15.0)
        assert all(code in (0, -2, 130) for code in codes.values()), codes


def fresh_states(c, n=5, timeout=30.0):
    """Wait for n states newer than now (the robot's odometry, through the adapter)."""
    k = len(c.states)
    return c.spin_until(lambda: len(c.states) >= k + n, timeout)


def test_a_safe_goal_is_approved_and_the_robot_driven_there_then_held_still(graph):
    g, c, env = graph
    with robot(SAFE, env):
        assert c.wait_ready(60), g.alive()
        s = c.request("robot-safe", (3.0, 0.0))
        assert s is not None and s.status == GoalSuggestion.APPROVED, s and s.reason
        out = c.outcome("robot-safe", 40)
        assert out is not None and out.outcome == Outcome.REACHED, out
        # It moved through the gap on the commands it was sent, turning neither way much...
        # (states of its last steps first: the outcome can overtake them on another topic)
        assert fresh_states(c)
        xs = [m.state[0] for m in c.states[-200:]]
        assert max(xs) > 2.5 and min(xs) < -2.0
        moving = [t for t in c.twists if t.linear.x > 0]
        assert moving and all(t.linear.x == pytest.approx(1.0) for t in moving)
        # ...and once the run is over it is sent the zero twist and stands still.
        k = len(c.twists)
        assert c.spin_until(lambda: len(c.twists) > k + 10, 5)
        assert all(t.linear.x == 0.0 and t.angular.z == 0.0 for t in c.twists[k + 2 :])
        assert fresh_states(c)
        still = {tuple(round(v, 6) for v in m.state) for m in c.states[-3:]}
        assert len(still) == 1, still


def test_an_unsafe_goal_gets_an_alternative_and_the_robot_is_driven_there_once_accepted(graph):
    g, c, env = graph
    with robot(OOD, env):
        assert fresh_states(c) and c.wait_ready(60), g.alive()
        s = c.request("robot-ood", (3.0, 2.0))
        assert s is not None and s.status == GoalSuggestion.ALTERNATIVE, s and s.reason
        assert s.requested_value > 0 and s.proposed_value <= 0
        # the state the filter judged is the robot's own pose, in the task's heading
        assert c.states[-1].state[0] == pytest.approx(OOD[0], abs=1e-3)
        assert c.states[-1].state[2] == pytest.approx(0.506, abs=1e-3)
        assert c.respond("robot-ood", True).ok
        out = c.outcome("robot-ood", 40)
        assert out is not None and out.outcome == Outcome.REACHED, out


def test_lost_odometry_stops_the_run_and_the_robot(graph):
    g, c, env = graph
    with robot(SAFE, env) as proc:
        assert fresh_states(c) and c.wait_ready(60), g.alive()
        s = c.request("robot-lost", (3.0, 0.0))
        assert s is not None and s.status == GoalSuggestion.APPROVED, s and s.reason
        assert c.spin_until(lambda: any(t.linear.x > 0 for t in c.twists[-5:]), 10)
        proc.send_signal(signal.SIGUSR1)  # the odometry goes silent; the robot still listens
        out = c.outcome("robot-lost", 20)
        assert out is not None and out.outcome == Outcome.STOPPED, out
        assert "state" in out.reason, out.reason
        k = len(c.twists)
        assert c.spin_until(lambda: len(c.twists) > k + 10, 5)
        assert all(t.linear.x == 0.0 and t.angular.z == 0.0 for t in c.twists[k:])


def test_odometry_in_another_frame_is_refused_so_no_goal_is_approved(graph):
    g, c, env = graph
    with robot(SAFE, env, frame="odom"):
        k = len(c.twists)
        assert c.spin_until(lambda: len(c.twists) > k + 20, 10)  # the adapter is alive...
        s = c.request("robot-frame", (3.0, 0.0))
        assert s is not None and s.status != GoalSuggestion.APPROVED, s and s.reason
        assert "state" in s.reason, s.reason  # ...but gives no state: nothing can be checked
        assert all(t.linear.x == 0.0 for t in c.twists[k:])
