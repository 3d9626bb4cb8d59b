"""The task's scene as visualization_msgs/MarkerArray: what RViz's and Foxglove's 3-D panels draw.

Built from the environment's own ``scene()`` (the layers the operator page draws too: walls,
discs, a goal line, objects, a robot of a named shape, a trail), so the viewers and the page
show one world. Poses follow REP 103 through the environment's ``pose_of_state`` (the car's
yaw); everything is in the graph's ``world`` frame, in metres. No math beyond picking a
state's coordinates: that stays in the environment.
"""

from __future__ import annotations

import math

import torch
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from salt_ros.ros.conversions import quaternion_of_yaw
from salt_ros.ros.interfaces import WORLD_FRAME

WALL_HEIGHT = 0.5  # m: how tall the walls are drawn (the task is planar)
GOAL_RADIUS = 0.15  # m: a goal marker's radius where the scene gives none
REQUESTED = (1.0, 0.55, 0.0, 0.9)  # orange: what the person asked for
PROPOSED = (0.1, 0.75, 0.2, 0.9)  # green: what the filter proposed
EXECUTING = (0.15, 0.35, 1.0, 1.0)  # blue: the path of the goal being executed


def _color(rgba) -> ColorRGBA:
    r, g, b, a = (float(v) for v in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _marker(ns: str, mid: int, kind: int, stamp, rgba) -> Marker:
    m = Marker()
    m.header.frame_id = WORLD_FRAME
    m.header.stamp = stamp
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = _color(rgba)
    return m


def point_at(state: list[float], index: dict) -> tuple[float, float, float]:
    """A point of the state by the scene's coordinate index (z 0 where it names none)."""
    return (
        float(state[index["x"]]),
        float(state[index["y"]]),
        float(state[index["z"]]) if "z" in index else 0.0,
    )


def world_markers(scene: dict, stamp) -> list[Marker]:
    """The static layers: walls (boxes), discs (cylinders) and the goal line."""
    out = []
    for k, (x0, y0, x1, y1) in enumerate(scene.get("walls", [])):
        m = _marker("walls", k, Marker.CUBE, stamp, (0.35, 0.35, 0.38, 1.0))
        m.pose.position.x, m.pose.position.y = (x0 + x1) / 2, (y0 + y1) / 2
        m.pose.position.z = WALL_HEIGHT / 2
        m.scale.x, m.scale.y, m.scale.z = abs(x1 - x0), abs(y1 - y0), WALL_HEIGHT
        out.append(m)
    for k, d in enumerate(scene.get("discs", [])):
        m = _marker("discs", k, Marker.CYLINDER, stamp, (0.35, 0.35, 0.38, 1.0))
        m.pose.position.x, m.pose.position.y = float(d["x"]), float(d["y"])
        m.pose.position.z = WALL_HEIGHT / 2
        m.scale.x = m.scale.y = 2 * float(d["radius"])
        m.scale.z = WALL_HEIGHT
        out.append(m)
    line = scene.get("goal_line")
    if line:
        m = _marker("goal_line", 0, Marker.LINE_STRIP, stamp, (0.2, 0.2, 0.2, 0.8))
        m.scale.x = 0.03
        m.points = [Point(x=float(line["x"]), y=float(y), z=0.01) for y in line["y"]]
        out.append(m)
    return out


def robot_markers(env, scene: dict, state: list[float], stamp) -> list[Marker]:
    """The robot at a state (car: an arrow along its REP 103 yaw) and the scene's objects."""
    out = []
    robot = scene.get("robot", {})
    shape = robot.get("shape")
    if shape == "car":
        x, y, z, yaw = env.pose_of_state(torch.tensor(state))
        m = _marker("robot", 0, Marker.ARROW, stamp, (0.1, 0.1, 0.1, 1.0))
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, 0.05
        _, _, m.pose.orientation.z, m.pose.orientation.w = quaternion_of_yaw(yaw)
        size = float(robot.get("size", 0.3))
        m.scale.x, m.scale.y, m.scale.z = 2 * size, 0.6 * size, 0.6 * size
        out.append(m)
    elif shape in ("gripper", "dot"):
        m = _marker("robot", 0, Marker.SPHERE, stamp, (0.1, 0.1, 0.1, 1.0))
        m.pose.position.x, m.pose.position.y, m.pose.position.z = point_at(state, robot["index"])
        m.scale.x = m.scale.y = m.scale.z = 0.04 if shape == "gripper" else 0.15
        out.append(m)
    for k, o in enumerate(scene.get("objects", [])):
        m = _marker("objects", k, Marker.CYLINDER, stamp, o["rgba"])
        m.text = o["id"]
        x, y, z = point_at(state, o["index"])
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
        m.scale.x = m.scale.y = 2 * float(o["radius"])
        m.scale.z = 2 * float(o.get("rest_z", 0.03))
        out.append(m)
    return out


def goal_marker(ns: str, position, rgba, radius: float, stamp) -> Marker:
    """A goal (requested or proposed) as a flat disc at its position."""
    m = _marker(ns, 0, Marker.CYLINDER, stamp, rgba)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    m.scale.x = m.scale.y = 2 * radius
    m.scale.z = 0.02
    return m


def trail_marker(points: list[tuple[float, float, float]], stamp) -> Marker:
    """The executed path of the running (or last) goal."""
    m = _marker("trail", 0, Marker.LINE_STRIP, stamp, EXECUTING)
    m.scale.x = 0.03
    m.points = [Point(x=x, y=y, z=z + 0.01) for x, y, z in points]
    return m


def value_map_marker(vmap: dict, values: list[float], threshold: float, stamp) -> Marker:
    """V over a viewer's grid as coloured squares under the scene: green safe, red not."""
    n = round(math.sqrt(len(values)))
    (x0, x1), (y0, y1) = vmap["x"], vmap["y"]
    dx, dy = (x1 - x0) / max(n - 1, 1), (y1 - y0) / max(n - 1, 1)
    m = _marker("value_map", 0, Marker.CUBE_LIST, stamp, (1.0, 1.0, 1.0, 0.5))
    m.scale.x, m.scale.y, m.scale.z = dx, dy, 0.005
    for j in range(n):
        for i in range(n):
            v = values[j * n + i]
            m.points.append(Point(x=x0 + i * dx, y=y0 + j * dy, z=-0.01))
            safe = v <= threshold
            m.colors.append(_color((0.2, 0.8, 0.3, 0.45) if safe else (0.9, 0.25, 0.2, 0.45)))
    return m


def scene_array(markers: list[Marker]) -> MarkerArray:
    """A MarkerArray of markers."""
    out = MarkerArray()
    out.markers = markers
    return out
