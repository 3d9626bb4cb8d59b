"""The salt_msgs interfaces: the user-facing contract field by field, and a real DDS round trip.

Protects the salt_msgs contract a ROS user codes against, field by field, and a DDS round
trip.
"""

import os
import subprocess
import sys
import textwrap

import pytest
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import GoalRequest, GoalSuggestion, StateStamped
from salt_msgs.srv import EvaluateGoals, RespondToSuggestion


def _fields(cls):
    return dict(cls.get_fields_and_field_types())


def test_goal_request_contract():
    assert _fields(GoalRequest) == {
        "header": "std_msgs/Header",
        "request_id": "string",
        "kind": "uint8",
        "position": "geometry_msgs/Point",
        "object_id": "string",
        "intent": "string",
    }
    assert (GoalRequest.CONTINUOUS, GoalRequest.DISCRETE) == (0, 1)


def test_goal_suggestion_contract():
    assert _fields(GoalSuggestion) == {
        "header": "std_msgs/Header",
        "request_id": "string",
        "status": "uint8",
        "requested": "salt_msgs/GoalRequest",
        "proposed": "salt_msgs/GoalRequest",
        "requested_value": "double",
        "proposed_value": "double",
        "distance": "double",
        "candidates_evaluated": "uint32",
        "reason": "string",
    }
    statuses = ("APPROVED", "ALTERNATIVE", "NO_SAFE_GOAL", "INVALID", "UNAVAILABLE")
    assert [getattr(GoalSuggestion, s) for s in statuses] == [0, 1, 2, 3, 4]


def test_respond_service_contract():
    assert _fields(RespondToSuggestion.Request) == {"request_id": "string", "accept": "boolean"}
    assert _fields(RespondToSuggestion.Response) == {"ok": "boolean", "message": "string"}


def test_own_interfaces_exist_with_their_constants():
    assert "state" in _fields(StateStamped)
    assert "values" in _fields(EvaluateGoals.Response)
    r = ExecuteGoal.Result
    assert [r.REACHED, r.FAILED, r.TIMED_OUT, r.PREEMPTED, r.STOPPED] == [0, 1, 2, 3, 4]


SUB = textwrap.dedent(
    """
    import time, rclpy
    from rclpy.node import Node
    from salt_msgs.msg import GoalRequest
    rclpy.init()
    node = Node("salt_test_listener")
    got = []
    node.create_subscription(GoalRequest, "/salt/goal_request", got.append, 10)
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    m = got[0]
    print(m.request_id, m.kind, m.position.x, m.position.y, m.intent, flush=True)
    rclpy.shutdown()
    """
)


@pytest.mark.graph
def test_goal_request_crosses_processes_over_dds():
    import rclpy
    from rclpy.node import Node

    env = {**os.environ, "ROS_DOMAIN_ID": str(60 + os.getpid() % 40)}
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    listener = subprocess.Popen(
        [sys.executable, "-c", SUB], env=env, stdout=subprocess.PIPE, text=True
    )
    rclpy.init()
    try:
        node = Node("salt_test_talker")
        pub = node.create_publisher(GoalRequest, "/salt/goal_request", 10)
        msg = GoalRequest(request_id="r-1", kind=GoalRequest.CONTINUOUS, intent="reach")
        msg.position.x, msg.position.y = 3.0, 2.0
        while listener.poll() is None:
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.05)
        out, _ = listener.communicate(timeout=5)
    finally:
        rclpy.shutdown()
        if listener.poll() is None:
            listener.kill()
    assert listener.returncode == 0
    assert out.split() == ["r-1", "0", "3.0", "2.0", "reach"]


@pytest.mark.parametrize("name", ["GoalRequest", "GoalSuggestion", "StateStamped"])
def test_every_field_is_commented(name):
    from pathlib import Path

    text = (Path(__file__).parents[1] / "msg_defs" / "msg" / f"{name}.msg").read_text()
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line and not line.startswith("#") and "=" not in line:
            assert lines[i - 1].startswith("#") or "#" in line, f"{name}: {line!r} has no comment"
