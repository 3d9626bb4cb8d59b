"""Dubins car in a walled 10 m x 10 m world with one narrow passage (SALT's navigation task).

State ``s = (x, y, phi)``: position in metres and heading in radians, with the heading
measured from the +y axis towards +x (so ``x' = v sin(phi)``, ``y' = v cos(phi)``) and wrapped
to [0, 2 pi). Action: turn rate ``omega`` in rad/s, clipped to [-2, 2] and held constant over a
0.1 s step, integrated exactly. Goal ``g = (3, g_y)``, g_y in [-3, 3]; only ``g_y`` is a goal
coordinate (the goal tensor is [N, 1]) because g_x is fixed.

Obstacles: 0.5 m thick walls inside the border of [-5, 5]^2 and a wall at x in [-0.5, 0.5]
split by a gap at |y| < 0.5, i.e. two blocks y in [0.5, 5] and y in [-5, -0.5].
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Box, Environment

TWO_PI = 2.0 * math.pi


def _wrap_pi(a: float) -> float:
    """An angle in (-pi, pi]."""
    a = math.fmod(a, TWO_PI)
    if a <= -math.pi:
        a += TWO_PI
    elif a > math.pi:
        a -= TWO_PI
    return a


@dataclass(frozen=True)
class DubinsParams:
    """Every constant that defines the navigation task."""

    speed: float = 1.0
    omega_max: float = 2.0
    dt: float = 0.1
    horizon: int = 400
    world_half: float = 5.0
    border: float = 0.5
    wall_half_width: float = 0.5
    gap_half: float = 0.5
    goal_x: float = 3.0
    goal_y_min: float = -3.0
    goal_y_max: float = 3.0
    goal_radius: float = 0.5


class DubinsFeatures(torch.nn.Module):
    """Network input encoding of the augmented state (x, y, phi, g_y), scriptable.

    Returns (x, y, sin phi, cos phi, g_x, g_y) with positions divided by the half-width of
    the world, so every feature lies in about [-1, 1]. The BC policy and the value network
    share it, and it travels inside their TorchScript files.
    """

    def __init__(self, goal_x: float = 3.0, scale: float = 5.0):
        super().__init__()
        self.goal_x = goal_x
        self.scale = scale
        self.out_dim = 6

    def forward(self, aug: torch.Tensor) -> torch.Tensor:
        """Encode [N, 4] raw augmented states as [N, 6] features."""
        phi = aug[:, 2]
        gx = torch.full_like(phi, self.goal_x)
        return torch.stack(
            [
                aug[:, 0] / self.scale,
                aug[:, 1] / self.scale,
                torch.sin(phi),
                torch.cos(phi),
                gx / self.scale,
                aug[:, 3] / self.scale,
            ],
            dim=1,
        )


def _box_sdf(px: torch.Tensor, py: torch.Tensor, cx: float, cy: float, hx: float, hy: float):
    """Exact signed distance to an axis-aligned box (negative inside)."""
    qx = (px - cx).abs() - hx
    qy = (py - cy).abs() - hy
    outside = torch.hypot(qx.clamp(min=0.0), qy.clamp(min=0.0))
    inside = torch.maximum(qx, qy).clamp(max=0.0)
    return outside + inside


class DubinsMargins(torch.nn.Module):
    """The task's margins l and h as a scriptable module: the one definition of both.

    The environment calls it, and a value network may carry it (see ValueNet) so that the
    structure V = max{h, min{l, .}} holds exactly.
    """

    def __init__(self, p: DubinsParams):
        super().__init__()
        w = p.world_half
        self.inner_half = w - p.border
        # The two blocks of the middle wall as (centre y, half height); both centred at x = 0.
        self.block_half_x = p.wall_half_width
        self.block_half_y = (w - p.gap_half) / 2.0
        self.block_cy = p.gap_half + self.block_half_y
        self.goal_x = p.goal_x
        self.radius2 = p.goal_radius**2

    @torch.jit.export
    def target(self, px: torch.Tensor, py: torch.Tensor, gy: torch.Tensor) -> torch.Tensor:
        """L = squared distance to (goal_x, gy) minus radius^2."""
        dx = px - self.goal_x
        dy = py - gy
        return dx * dx + dy * dy - self.radius2

    @torch.jit.export
    def walls(self, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
        """Signed distance to the union of walls, positive inside."""
        # Outside the free square is a wall: the box SDF of the free square, sign kept.
        h = _box_sdf(px, py, 0.0, 0.0, self.inner_half, self.inner_half)
        hx, hy, cy = self.block_half_x, self.block_half_y, self.block_cy
        h = torch.maximum(h, -_box_sdf(px, py, 0.0, cy, hx, hy))
        return torch.maximum(h, -_box_sdf(px, py, 0.0, -cy, hx, hy))

    def forward(self, aug: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(l, h) at augmented states [N, 4] (x, y, phi, g_y)."""
        return self.target(aug[:, 0], aug[:, 1], aug[:, 3]), self.walls(aug[:, 0], aug[:, 1])


class DubinsCorridor(Environment):
    """Batched Dubins car through a narrow passage; see the module docstring for the layout."""

    name = "dubins"

    def __init__(self, params: DubinsParams | None = None):
        self.params = p = params or DubinsParams()
        w = p.world_half
        self.state_space = Box((-w, -w, 0.0), (w, w, TWO_PI), ("x", "y", "phi"))
        self.goal_space = Box((p.goal_y_min,), (p.goal_y_max,), ("g_y",))
        self.action_space = Box((-p.omega_max,), (p.omega_max,), ("omega",))
        self.dt = p.dt
        self.horizon = p.horizon
        self.margins = DubinsMargins(p)

    # ------------------------------------------------------------------ dynamics
    def step(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Exact integration over one step with omega held constant.

        Uses x(t) - x0 = v t sinc(w t / 2) sin(phi0 + w t / 2) (and cos for y), which is the
        closed form for w != 0 and tends to the straight line as w -> 0 with no branch.
        """
        p = self.params
        omega = actions.reshape(-1).clamp(-p.omega_max, p.omega_max)
        x, y, phi = states[:, 0], states[:, 1], states[:, 2]
        half = 0.5 * omega * p.dt
        # torch.sinc is the normalised sinc sin(pi u) / (pi u).
        chord = p.speed * p.dt * torch.sinc(half / math.pi)
        mid = phi + half
        out = torch.empty_like(states)
        out[:, 0] = x + chord * torch.sin(mid)
        out[:, 1] = y + chord * torch.cos(mid)
        heading = torch.remainder(phi + omega * p.dt, TWO_PI)
        # In float32 a tiny negative heading wraps to exactly 2 pi: fold it back to 0.
        out[:, 2] = torch.where(heading >= TWO_PI, heading - TWO_PI, heading)
        return out

    # ------------------------------------------------------------------ margins
    def goal_positions(self, goals: torch.Tensor) -> torch.Tensor:
        """Goal positions (g_x, g_y) in metres, [N, 2], from goal tensors [N, 1]."""
        gy = goals.reshape(-1)
        return torch.stack([torch.full_like(gy, self.params.goal_x), gy], dim=1)

    def target_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """L = ||(x, y) - g||^2 - eps^2 (m^2); the car is at the goal where l <= 0."""
        return self.margins.target(states[:, 0], states[:, 1], goals.reshape(-1))

    def failure_margin(self, states: torch.Tensor, goals: torch.Tensor | None = None):
        """H = signed distance to the walls (m), positive inside a wall or outside the world."""
        return self.margins.walls(states[:, 0], states[:, 1])

    # ------------------------------------------------------------------ helpers
    def goal_from_position(self, position: tuple[float, float, float]) -> torch.Tensor:
        """Goal g_y [1] of a requested position, which must be (3, y) with y in [-3, 3]."""
        x, y, _ = (float(v) for v in position)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InvalidInputError(f"goal position ({x}, {y}) is not finite")
        if abs(x - self.params.goal_x) > 1e-6:
            raise InvalidInputError(
                f"goal x must be {self.params.goal_x} m in this task (goals are (3, y)), got {x}"
            )
        low, high = self.goal_space.low[0], self.goal_space.high[0]
        if not low - 1e-6 <= y <= high + 1e-6:  # in float64: 1e308 is out of range, not inf
            raise InvalidInputError(f"goal y = {y} m is outside the goal space [{low}, {high}] m")
        goal = torch.tensor([y], dtype=torch.float32)
        self.check_goals(goal.reshape(1, 1))
        return goal

    def position_of_goal(self, goal: torch.Tensor) -> tuple[float, float, float]:
        """(3, g_y, 0) in metres."""
        return (self.params.goal_x, float(goal.reshape(-1)[0]), 0.0)

    def margin_module(self) -> DubinsMargins:
        """The scriptable (l, h) module of this task."""
        return self.margins

    def features(self) -> DubinsFeatures:
        """The network input encoding for this task's augmented state."""
        return DubinsFeatures(goal_x=self.params.goal_x, scale=self.params.world_half)

    def describe(self) -> dict:
        """Parameters that define the environment, for manifests."""
        return {"name": self.name, **asdict(self.params)}

    def evaluation_grid(self, shape: tuple[int, ...]) -> torch.Tensor:
        """The paper's dense grid as augmented states [prod(shape), 4]: (x, y, phi, g_y)."""
        w = self.params.world_half
        nx, ny, nphi, ng = shape
        xs = torch.linspace(-w, w, nx)
        ys = torch.linspace(-w, w, ny)
        phis = torch.arange(nphi, dtype=torch.float32) * (2 * math.pi / nphi)
        gs = torch.linspace(self.goal_space.low[0], self.goal_space.high[0], ng)
        mesh = torch.meshgrid(xs, ys, phis, gs, indexing="ij")
        return torch.stack([m.reshape(-1) for m in mesh], dim=1)

    def scene(self) -> dict:
        """The corridor for the operator page: world bounds, wall rectangles, the goal line."""
        p, m = self.params, self.margins
        w, ih = p.world_half, m.inner_half
        hx, hy, cy = m.block_half_x, m.block_half_y, m.block_cy
        walls = [
            [-w, -w, w, -ih],  # the border, inside the world's edge
            [-w, ih, w, w],
            [-w, -ih, -ih, ih],
            [ih, -ih, w, ih],
            [-hx, cy - hy, hx, cy + hy],  # the middle wall's two blocks, the gap between them
            [-hx, -cy - hy, hx, -cy + hy],
        ]
        labels = list(self.state_space.names)
        index = {k: labels.index(k) for k in ("x", "y", "phi")}
        return {
            "kind": "dubins",
            "bounds": [-w, -w, w, w],
            "screen": {"right": "x", "up": "y"},
            "background": "free",
            "grid": 1.0,
            "walls": walls,
            "goal_x": p.goal_x,
            "goal_y": [p.goal_y_min, p.goal_y_max],
            # goals are (goal_x, y): a click's height sets y
            "goal_line": {"x": p.goal_x, "y": [p.goal_y_min, p.goal_y_max]},
            "goal_radius": p.goal_radius,
            "index": index,
            "heading": "phi from +y towards +x",
            "robot": {"shape": "car", "index": index, "size": 0.32},
            "trail": {"x": index["x"], "y": index["y"]},
        }

    # ----------------------------------------------------- the boundary with ROS (REP 103)
    # The paper's heading phi runs from +y towards +x (clockwise seen from above), ROS's yaw
    # from +x towards +y: yaw = pi/2 - phi, and a positive turn rate omega (phi growing) is a
    # clockwise turn, angular.z = -omega.
    def pose_of_state(self, state: torch.Tensor) -> tuple[float, float, float, float]:
        """(x, y, 0, yaw) with yaw in (-pi, pi], counter-clockwise from +x (REP 103)."""
        x, y, phi = (float(v) for v in state.reshape(-1)[:3])
        return x, y, 0.0, _wrap_pi(math.pi / 2 - phi)

    def state_of_pose(
        self, x: float, y: float, yaw: float, speed: float | None = None
    ) -> torch.Tensor:
        """The car's state at (x, y) with ROS yaw; its speed is fixed, so ``speed`` is unused."""
        phi = math.fmod(math.pi / 2 - float(yaw), TWO_PI)
        if phi < 0:
            phi += TWO_PI
        if phi >= TWO_PI:  # fmod of a value a hair below 0 plus 2 pi, in float
            phi = 0.0
        return torch.tensor([float(x), float(y), phi], dtype=torch.float32)

    def twist_of_action(self, action: torch.Tensor) -> tuple[float, float]:
        """(speed, -omega): the car always drives forward; omega > 0 turns it clockwise."""
        omega = float(action.reshape(-1)[0])
        omega = max(-self.params.omega_max, min(self.params.omega_max, omega))
        return self.params.speed, -omega

    def action_of_twist(self, forward: float, turn_rate: float) -> torch.Tensor:
        """The action (omega = -turn_rate, clipped as step() clips); ``forward`` is the speed."""
        if not math.isfinite(forward) or not math.isfinite(turn_rate):
            raise InvalidInputError(f"twist ({forward}, {turn_rate}) is not finite")
        if abs(forward - self.params.speed) > 1e-6:
            raise InvalidInputError(
                f"the car drives at {self.params.speed:g} m/s; a twist of {forward:g} m/s "
                "is not one of its actions"
            )
        w = max(-self.params.omega_max, min(self.params.omega_max, -float(turn_rate)))
        return torch.tensor([w], dtype=torch.float32)

    def value_map(self, state: torch.Tensor, n: int) -> dict | None:
        """V over the (x, y) plane at the car's heading: the map the operator page draws."""
        lo, hi = self.state_space.low, self.state_space.high
        phi = float(state.reshape(-1)[2])
        xs = torch.linspace(lo[0], hi[0], n)
        ys = torch.linspace(lo[1], hi[1], n)
        gy, gx = torch.meshgrid(ys, xs, indexing="ij")
        states = torch.stack([gx.reshape(-1), gy.reshape(-1), torch.full((n * n,), phi)], dim=1)
        return {
            "states": states,
            "x": [lo[0], hi[0]],
            "y": [lo[1], hi[1]],
            "at": [float(v) for v in state.reshape(-1)],
            "key": round(phi, 2),
            "caption": f"at \u03c6 = {math.degrees(phi):.1f}\u00b0",
        }
