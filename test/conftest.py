"""Shared fixtures for the salt_ros core-library tests.

Only 2 CPU cores are available and other jobs run beside the tests, so torch is pinned to one
thread at import and every fixture is kept small.
"""

from __future__ import annotations

import math
import os
import tempfile

import pytest
import torch

torch.set_num_threads(1)
# Nodes keep their per-user files (the default hand-over secret, logs) under $ROS_HOME: the
# tests, and every node process they start, use a folder of their own, never the user's ~/.ros.
os.environ["ROS_HOME"] = tempfile.mkdtemp(prefix="salt_test_ros_home_")

from salt_ros.core.errors import InvalidInputError  # noqa: E402
from salt_ros.envs.base import Box, Environment  # noqa: E402
from salt_ros.envs.dubins import DubinsCorridor  # noqa: E402
from salt_ros.experts.grid_reach_avoid import (  # noqa: E402
    ExpertConfig,
    build_expert,
    collect_demonstrations,
)
from salt_ros.safety.monitor import Monitor  # noqa: E402


@pytest.fixture(autouse=True)
def _one_thread():
    """Keep torch on one thread even if a test or library call changed it."""
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def env() -> DubinsCorridor:
    return DubinsCorridor()


def pursuit_policy(aug: torch.Tensor) -> torch.Tensor:
    """A simple hand-written controller: turn towards the goal (3, g_y) at up to 2 rad/s.

    Heading is measured from +y towards +x, so the bearing to the goal is atan2(dx, dy).
    """
    dx = 3.0 - aug[:, 0]
    dy = aug[:, 3] - aug[:, 1]
    err = torch.remainder(torch.atan2(dx, dy) - aug[:, 2] + math.pi, 2 * math.pi) - math.pi
    return (4.0 * err).clamp(-2.0, 2.0)


@pytest.fixture(scope="session")
def pursuit():
    return pursuit_policy


@pytest.fixture(scope="session")
def expert_config() -> ExpertConfig:
    # A coarse grid (0.25 m, 15 deg) so that the solve takes a couple of seconds.
    return ExpertConfig(grid=(41, 41, 24), train_goals=(0.0,), demos_per_goal=8, seed=0)


@pytest.fixture(scope="session")
def expert(env, expert_config):
    exp, info = build_expert(env, expert_config, progress=False)
    return exp, info


@pytest.fixture(scope="session")
def expert_demos(expert, expert_config):
    exp, _ = expert
    return collect_demonstrations(exp, expert_config, progress=False)


class AnalyticMonitor(Monitor):
    """A real Monitor whose value is analytic in the goal: V = |g_y - centre| - half_width.

    Feasible (V <= 0) exactly for g_y in [centre - half_width, centre + half_width]. It records
    every batch it is asked about, so tests can count monitor calls.
    """

    name = "analytic"

    def __init__(self, env, centre: float, half_width: float):
        super().__init__(env)
        self.centre = centre
        self.half_width = half_width
        self.calls: list[torch.Tensor] = []

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        self.calls.append(aug.clone())
        return (aug[:, 3] - self.centre).abs() - self.half_width


@pytest.fixture
def analytic_monitor(env):
    def make(centre: float, half_width: float) -> AnalyticMonitor:
        return AnalyticMonitor(env, centre, half_width)

    return make


@pytest.fixture
def tiny_store(tmp_path):
    """``--set`` items for a tiny tabletop episode store under tmp_path, with extra items.

    30 episodes of 15 steps in chunks of 10 (test 0 .. 9, validation the next 8), written and
    read beside a copy of the shipped manipulation models, so no test touches the package's.
    """
    import shutil

    from salt_ros.tasks import get_task

    models = tmp_path / "models"
    shutil.copytree(get_task("manip").model_dir, models)

    def sets(*extra: str) -> list[str]:
        return [
            f"paths.artifacts={tmp_path / 'art'}",
            f"paths.report={tmp_path / 'report'}",
            f"paths.models={models}",
            f"episodes.folder={tmp_path / 'episodes'}",
            "episodes.chunk=10",
            "episodes.count=30",
            "sim.horizon=15",
            "workers=1",
            "study.test=10",
            "study.validation=8",
            *extra,
        ]

    sets.models = models
    return sets


def pytest_configure(config):
    # TorchScript is what the package ships; its deprecation notice is noise here.
    config.addinivalue_line("filterwarnings", "ignore:`torch.jit.*deprecated:DeprecationWarning")


class PlaneRobot(Environment):
    """Goals of two dimensions, as a plugin task has them: a point (x, y) moving at (v_x, v_y).

    Every built-in goal space has one dimension (dubins g_y, the tabletop's object index), so
    without this a reshape that keeps only one coordinate passes every core test.
    """

    name = "plane_test"
    state_space = Box((-2.5, -2.5), (2.5, 2.5), ("x", "y"))
    goal_space = Box((-2.0, -2.0), (2.0, 2.0), ("g_x", "g_y"))
    action_space = Box((-1.0, -1.0), (1.0, 1.0), ("v_x", "v_y"))
    dt = 0.1
    horizon = 50

    def step(self, states, actions):
        return states + self.dt * actions

    def target_margin(self, states, goals):
        return (states - goals).norm(dim=1) - 0.2  # the 0.2 m disc around the goal

    def failure_margin(self, states, goals=None):
        return states.abs().max(dim=1).values - 2.0  # outside the 4 m square

    def features(self):
        return torch.nn.Identity()

    def margin_module(self):
        raise NotImplementedError("not needed by the tests that use this environment")

    def goal_from_position(self, position):
        goal = torch.tensor([[float(position[0]), float(position[1])]])
        if not bool(torch.isfinite(goal).all()):
            raise InvalidInputError(f"goal position {position} is not finite")
        return self.check_goals(goal)[0]

    def position_of_goal(self, goal):
        g = goal.reshape(-1)
        return (float(g[0]), float(g[1]), 0.0)


@pytest.fixture
def plane() -> PlaneRobot:
    """An environment with goals (g_x, g_y) in [-2, 2]^2."""
    return PlaneRobot()
