"""What the sim_bridge steps: one simulated robot behind a small interface (no rclpy).

- :class:`VectorSimulator` steps an environment's own batched dynamics (the Dubins car); its
  state can be set, and an episode ends on failure or at the horizon.
- :class:`RobosuiteSimulator` steps robosuite (the tabletop); episodes are drawn by seed, and
  an episode ends at the horizon only, because failure depends on the goal, which the
  executor judges.
"""

from __future__ import annotations

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Environment


class VectorSimulator:
    """An environment with analytic dynamics, one robot."""

    settable = True

    def __init__(self, env: Environment, initial_state: list[float]):
        self.env = env
        self.initial = self._checked(initial_state)
        self.state = self.initial.clone()
        self.seed = 0

    def _checked(self, values) -> torch.Tensor:
        s = torch.tensor(list(values), dtype=torch.float32).reshape(1, -1)
        self.env.check_states(s)
        return s

    def reset(self, state: list[float] | None = None, seed: int = -1) -> torch.Tensor:
        """Start from ``state`` (or the initial state); InvalidInputError if it is bad."""
        self.state = self._checked(state) if state else self.initial.clone()
        return self.state

    def step(self, action: torch.Tensor) -> torch.Tensor:
        """One control step."""
        self.state = self.env.step(self.state, action)
        return self.state

    def ended(self, steps: int) -> bool:
        """Failure (h > 0 needs no goal here) or the horizon."""
        return bool(self.env.failure_margin(self.state)[0] > 0) or steps >= self.env.horizon

    def close(self) -> None:
        """Nothing to release."""


class RobosuiteSimulator:
    """The robosuite tabletop, one robot; episodes are drawn by seed."""

    settable = False

    def __init__(self, env: Environment, seed: int = 0, sim_config=None):
        from salt_ros.envs.robosuite_tabletop import TabletopSim

        self.env = env
        self.sim = TabletopSim(sim_config)
        # The first steps compile robosuite's numba kernels (seconds on a fresh install): do it
        # now, not in the control loop, where the executor would stop on a stale state.
        self.sim.reset(seed)
        for _ in range(2):
            self.sim.step([0.0] * 7)
        self.seed = seed
        self.state = self.reset(seed=seed)

    def reset(self, state: list[float] | None = None, seed: int = -1) -> torch.Tensor:
        """Start the episode of ``seed`` (-1: the next one); a given state is refused."""
        if state:
            raise InvalidInputError(
                "the robosuite tabletop cannot start from a given state; reset with a seed"
            )
        self.seed = self.seed + 1 if seed < 0 else int(seed)
        self.state = torch.as_tensor(self.sim.reset(self.seed), dtype=torch.float32)[None]
        return self.state

    def step(self, action: torch.Tensor) -> torch.Tensor:
        """One control step of 0.1 s."""
        scene = self.sim.step(action.reshape(-1).double().numpy())
        self.state = torch.as_tensor(scene, dtype=torch.float32)[None]
        return self.state

    def ended(self, steps: int) -> bool:
        """The horizon (the goal-dependent outcome is the executor's to judge)."""
        return steps >= self.env.horizon

    def close(self) -> None:
        """Release MuJoCo."""
        self.sim.close()
