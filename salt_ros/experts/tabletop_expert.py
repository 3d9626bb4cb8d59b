"""A scripted expert for the tabletop: approach, align, descend, grasp, lift, with noise.

It stands in for the paper's human teleoperation. It reads only the 20D state of its goal
(plus the object's geometry from :mod:`salt_ros.envs.tabletop_spec`) and returns 7D actions
for robosuite's OSC pose controller: linear and angular end-effector deltas in [-1, 1]
(1 = 0.05 m and 0.5 rad per 0.1 s step) and the gripper command (-1 open, +1 close).

Grasps: the mug is taken around its body, fingers closing across the handle direction so that
the handle stays clear of them; the bowls are pinched at the near rim (the side facing the
robot), fingers closing radially across the wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from salt_ros.envs.tabletop_spec import OBJECTS

POS_SCALE = 0.05  # m per step at action 1
ROT_SCALE = 0.5  # rad per step at action 1
APPROACH, DESCEND, GRASP, LIFT = range(4)


@dataclass
class ScriptedExpertConfig:
    """Noise and gains of the scripted expert (the ``expert`` section of the config)."""

    action_noise: float = 0.05  # std of Gaussian noise added to every action component
    target_noise: float = 0.003  # m: std of a per-episode offset of the grasp point
    gain: float = 1.0
    hover: float = 0.1  # m above the grasp point before descending
    lift: float = 0.15  # m to rise after closing
    grasp_steps: int = 15  # the Panda's fingers close about 5 mm per step
    seed: int = 0


@dataclass
class _Episode:
    phase: int = APPROACH
    timer: int = 0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    closing_axis: np.ndarray | None = None
    grasp_point: np.ndarray | None = None


def _yaw_of(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quat_xyzw
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _axis_angle(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix."""
    c = max(-1.0, min(1.0, (np.trace(r) - 1) / 2))
    a = math.acos(c)
    if a < 1e-6:
        return np.zeros(3)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return a * v / (2 * math.sin(a))


def grasp_plan(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grasp point (m) and horizontal closing axis for the goal object of a 20D state."""
    spec = OBJECTS[int(round(state[19]))]
    centre = state[9:12]
    if spec.grasp == "body":
        yaw = _yaw_of(state[12:16])  # the handle points along the object's +x
        axis = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        # The fingers reach about 3 cm below the palm: hold the body 2.5 cm under the rim.
        point = centre + np.array([0.0, 0.0, spec.half_height - 0.025])
    else:
        toward_robot = np.array([-1.0, 0.0, 0.0])
        r_mid = spec.outer_radius - spec.wall / 2
        axis = toward_robot
        point = centre + r_mid * toward_robot + np.array([0.0, 0.0, spec.half_height - 0.015])
    return point, axis


class TabletopExpert:
    """Scripted expert policy; call :meth:`reset` at the start of each episode."""

    def __init__(self, config: ScriptedExpertConfig | None = None):
        self.config = config or ScriptedExpertConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.ep = _Episode()

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (a new grasp-point offset)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.ep = _Episode(offset=self.rng.normal(0.0, self.config.target_noise, 3))

    def orientation_action(self, state: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Angular command that points the gripper down with fingers closing along ``axis``."""
        r = _rotation(state[3:7])
        current = r[:, 0]
        if float(np.dot(current[:2], axis[:2])) < 0:  # the gripper is symmetric under pi
            axis = -axis
        down = np.array([0.0, 0.0, -1.0])
        desired = np.column_stack([axis, np.cross(down, axis), down])
        return np.clip(_axis_angle(desired @ r.T) / ROT_SCALE * self.config.gain, -1, 1)

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """The action for one 20D state."""
        cfg, ep = self.config, self.ep
        if ep.grasp_point is None or ep.phase == APPROACH:
            point, axis = grasp_plan(state)
            ep.grasp_point, ep.closing_axis = point + ep.offset, axis
        ee = state[0:3]
        grip = -1.0
        if ep.phase == APPROACH:
            target = ep.grasp_point + np.array([0.0, 0.0, cfg.hover])
            aligned = np.linalg.norm(self.orientation_action(state, ep.closing_axis)) < 0.08
            if np.linalg.norm(target - ee) < 0.01 and aligned:
                ep.phase = DESCEND
        elif ep.phase == DESCEND:
            target = ep.grasp_point
            if np.linalg.norm(target - ee) < 0.008:
                ep.phase, ep.timer = GRASP, 0
        elif ep.phase == GRASP:
            target, grip = ep.grasp_point, 1.0
            ep.timer += 1
            if ep.timer >= cfg.grasp_steps:
                ep.phase = LIFT
        else:
            target, grip = ep.grasp_point + np.array([0.0, 0.0, cfg.lift]), 1.0
        lin = np.clip((target - ee) / POS_SCALE * cfg.gain, -1, 1)
        rot = self.orientation_action(state, ep.closing_axis)
        action = np.concatenate([lin, rot, [grip]])
        action[:6] += self.rng.normal(0.0, cfg.action_noise, 6)
        return np.clip(action, -1.0, 1.0)
