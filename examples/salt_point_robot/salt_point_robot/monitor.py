"""A monitor of this package's own: the straight line to the goal, against the obstacle.

salt_ros finds it through the entry point ``salt_ros.monitors: straight_line`` and runs it
wherever a monitor is named (the reach_avoid_monitor node's ``monitor`` parameter,
``salt_ros.safety.monitor.load_monitor``). It learns nothing: the cloned policy drives straight
at the goal, so it flags a goal whose segment from the robot passes through the obstacle. Its
score is the obstacle's radius minus the segment's distance from the obstacle's centre (m),
flagging above 0, uncalibrated (a Table II baseline's operating point).
"""

from __future__ import annotations

import torch

from salt_point_robot.env import OBSTACLE_RADIUS
from salt_ros.safety.monitor import Monitor, MonitorOptions


class StraightLineMonitor(Monitor):
    """Score = OBSTACLE_RADIUS - distance of the segment (s, g) from the obstacle's centre."""

    name = "straight_line"

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        s, d = aug[:, :2], aug[:, 2:] - aug[:, :2]
        t = (-(s * d).sum(dim=1) / (d * d).sum(dim=1).clamp_min(1e-12)).clamp(0.0, 1.0)
        closest = s + t.unsqueeze(1) * d
        return OBSTACLE_RADIUS - torch.linalg.vector_norm(closest, dim=1)


def make(env, folder, options: MonitorOptions) -> Monitor:
    """The factory salt_ros calls: no model files, so ``folder`` and ``options`` are unused."""
    return StraightLineMonitor(env)
