"""A holonomic point robot in a square room with one round obstacle; goals anywhere in it.

State (x, y) in metres, action a velocity (vx, vy) in [-1, 1]^2 m/s, 0.1 s steps. The target
set is the 0.2 m disc around the goal (g_x, g_y); the failure set is the obstacle (a disc of
0.6 m at the origin) and the room's walls. Batched torch, as every salt_ros environment.
"""

from __future__ import annotations

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Box, Environment

OBSTACLE_RADIUS = 0.6
GOAL_RADIUS = 0.2
ROOM_HALF = 2.5


class PointMargins(torch.nn.Module):
    """The margins (l, h) of augmented states (x, y, g_x, g_y), scriptable."""

    def __init__(self):
        super().__init__()
        self.goal_radius, self.obstacle_radius = GOAL_RADIUS, OBSTACLE_RADIUS
        self.room_half = ROOM_HALF

    def forward(self, aug: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """L <= 0 inside the goal disc; h > 0 inside the obstacle or past a wall."""
        s, g = aug[:, :2], aug[:, 2:]
        d = s - g
        target = torch.sqrt((d * d).sum(dim=1)) - self.goal_radius
        obstacle = self.obstacle_radius - torch.sqrt((s * s).sum(dim=1))
        wall = s.abs().max(dim=1).values - self.room_half
        return target, torch.maximum(obstacle, wall)


class PointFeatures(torch.nn.Module):
    """The network input: the augmented state over the room's half-width, and the offset."""

    def __init__(self):
        super().__init__()
        self.out_dim = 6
        self.scale = ROOM_HALF

    def forward(self, aug: torch.Tensor) -> torch.Tensor:
        """[N, 4] -> [N, 6]: (x, y, g_x, g_y, g_x - x, g_y - y) / ROOM_HALF."""
        d = aug[:, 2:] - aug[:, :2]
        return torch.cat([aug, d], dim=1) / self.scale


class PointRobot(Environment):
    """The environment (registered as ``point2d``)."""

    name = "point2d"
    state_space = Box((-ROOM_HALF, -ROOM_HALF), (ROOM_HALF, ROOM_HALF), ("x", "y"))
    goal_space = Box((-2.0, -2.0), (2.0, 2.0), ("g_x", "g_y"))
    action_space = Box((-1.0, -1.0), (1.0, 1.0), ("v_x", "v_y"))
    dt = 0.1
    horizon = 100

    def __init__(self):
        self.margins = PointMargins()

    def step(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Move at the commanded velocity (clipped to the action space) for one step."""
        return states + self.dt * actions.clamp(-1.0, 1.0)

    def target_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """l(s, g)."""
        return self.margins(self.augment(states, goals))[0]

    def failure_margin(self, states: torch.Tensor, goals: torch.Tensor | None = None):
        """h(s): it needs no goal (the bridge's simulator, which knows none, asks it alone)."""
        if goals is None:
            goals = torch.zeros(states.shape[0], 2, dtype=states.dtype)
        return self.margins(self.augment(states, goals))[1]

    def features(self) -> torch.nn.Module:
        """The network input encoding."""
        return PointFeatures()

    def margin_module(self) -> torch.nn.Module:
        """The scriptable (l, h) module."""
        return self.margins

    def goal_from_position(self, position: tuple[float, float, float]) -> torch.Tensor:
        """A requested world position (x, y, z): the goal (x, y), which must be in the room."""
        x, y = float(position[0]), float(position[1])
        goal = torch.tensor([[x, y]], dtype=torch.float32)
        if not bool(torch.isfinite(goal).all()):
            raise InvalidInputError(f"goal position ({x}, {y}) is not finite")
        return self.check_goals(goal)[0]

    def position_of_goal(self, goal: torch.Tensor) -> tuple[float, float, float]:
        """(g_x, g_y, 0) in metres."""
        g = goal.reshape(-1)
        return (float(g[0]), float(g[1]), 0.0)

    def evaluation_grid(self, shape: tuple[int, ...]) -> torch.Tensor:
        """Table I's dense grid: (x, y) over the room times (g_x, g_y) over the goals."""
        nx, ny, ngx, ngy = shape
        lo, hi = self.goal_space.low, self.goal_space.high
        axes = (
            torch.linspace(-ROOM_HALF, ROOM_HALF, nx),
            torch.linspace(-ROOM_HALF, ROOM_HALF, ny),
            torch.linspace(lo[0], hi[0], ngx),
            torch.linspace(lo[1], hi[1], ngy),
        )
        mesh = torch.meshgrid(*axes, indexing="ij")
        return torch.stack([m.reshape(-1) for m in mesh], dim=1)

    def scene(self) -> dict:
        """The room for salt_ros's operator page, in its scene vocabulary (docs/web.md)."""
        w = ROOM_HALF
        return {
            "kind": self.name,
            "bounds": [-w, -w, w, w],
            "screen": {"right": "x", "up": "y"},
            "background": "free",
            "grid": 0.5,
            "discs": [{"x": 0.0, "y": 0.0, "radius": OBSTACLE_RADIUS}],
            "goal_radius": GOAL_RADIUS,
            "robot": {"shape": "dot", "index": {"x": 0, "y": 1}},
            "trail": {"x": 0, "y": 1},
        }

    def value_map(self, state: torch.Tensor, n: int) -> dict:
        """V over the room: the state is the position, so the map holds nothing fixed."""
        xs = torch.linspace(-ROOM_HALF, ROOM_HALF, n)
        gy, gx = torch.meshgrid(xs, xs, indexing="ij")
        return {
            "states": torch.stack([gx.reshape(-1), gy.reshape(-1)], dim=1),
            "x": [-ROOM_HALF, ROOM_HALF],
            "y": [-ROOM_HALF, ROOM_HALF],
            "at": [float(v) for v in state.reshape(-1)],
            "key": "room",
            "caption": "over the room",
        }


def make(cfg: dict, strict: bool = True) -> PointRobot:
    """The ``salt_ros.envs`` factory: this environment takes no parameters."""
    extra = sorted(set(cfg) - {"dt", "horizon"} if not strict else set(cfg))
    if extra:
        raise ValueError(f"point2d takes no parameters, got {extra}")
    return PointRobot()
