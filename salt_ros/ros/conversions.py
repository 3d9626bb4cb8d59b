"""The one place where salt_msgs messages meet core types (no math here)."""

from __future__ import annotations

import math

import torch
from geometry_msgs.msg import PoseStamped
from rclpy.time import Time
from salt_msgs.msg import GoalRequest, GoalSuggestion, StateStamped

from salt_ros.ros.interfaces import WORLD_FRAME
from salt_ros.safety.goal_filter import Decision, Request


def request_from_msg(msg: GoalRequest) -> Request:
    """Core request from a GoalRequest message."""
    p = msg.position
    return Request(
        msg.request_id,
        int(msg.kind),
        (p.x, p.y, p.z),
        msg.object_id,
        msg.intent,
        msg.header.frame_id,
    )


def request_to_msg(req: Request | None, stamp=None, frame_id: str = "world") -> GoalRequest:
    """GoalRequest message from a core request (an empty message for None)."""
    msg = GoalRequest()
    if req is None:
        return msg
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.request_id = req.request_id
    msg.kind = int(req.kind)
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in req.position)
    msg.object_id = req.object_id
    msg.intent = req.intent
    return msg


def request_from_pose(msg: PoseStamped, request_id: str) -> GoalRequest:
    """The continuous goal request at a PoseStamped's position (a viewer's goal tool).

    RViz's and Foxglove's "2D Goal Pose" publish a PoseStamped; its position is the goal, in the
    frame its header names (checked by the filter like any request). Its orientation is not:
    SALT's goals are places to reach, with no heading (a yaw is ignored, not refused).
    """
    out = GoalRequest()
    out.header = msg.header
    out.request_id = request_id
    out.kind = GoalRequest.CONTINUOUS
    p = msg.pose.position
    out.position.x, out.position.y, out.position.z = float(p.x), float(p.y), float(p.z)
    return out


def decision_to_msg(d: Decision, stamp, frame_id: str = "world") -> GoalSuggestion:
    """GoalSuggestion message from a core decision."""
    msg = GoalSuggestion()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.request_id = d.request_id
    msg.status = int(d.status)
    msg.requested = request_to_msg(d.requested, stamp, frame_id)
    msg.proposed = request_to_msg(d.proposed, stamp, frame_id)
    msg.requested_value = float(d.requested_value)
    msg.proposed_value = float(d.proposed_value)
    msg.distance = float(d.distance)
    msg.candidates_evaluated = int(d.candidates_evaluated)
    msg.reason = d.reason
    return msg


def state_to_msg(env, state, stamp, step: int, done: bool = False) -> StateStamped:
    """The StateStamped of a state [state_dim] of ``env`` (world frame, its layout's names)."""
    msg = StateStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.env = env.name
    msg.state = [float(v) for v in state]
    msg.names = list(env.state_space.names)
    msg.step = int(step)
    msg.done = bool(done)
    return msg


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation about +z of a unit quaternion (REP 103: counter-clockwise from +x)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_of_yaw(yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def state_tensor(values) -> torch.Tensor:
    """A state message's float64[] as a float32 tensor [state_dim]."""
    return torch.tensor(list(values), dtype=torch.float32)


def age_seconds(now: Time, stamp) -> float:
    """Seconds from a header stamp to now (inf for a zero stamp)."""
    t = Time.from_msg(stamp)
    if t.nanoseconds == 0:
        return math.inf
    return (now - t).nanoseconds * 1e-9
