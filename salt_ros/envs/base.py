"""The environment interface every other module of salt_ros talks to.

An environment is batched: every call takes N states and N goals as torch tensors and
returns N results. States and goals are plain float tensors whose layout the environment
documents; the goal of a problem is a *virtual state* with zero dynamics, so learning code
concatenates the two into one augmented state when it needs to.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import torch

from salt_ros.core.errors import InvalidInputError


@dataclass(frozen=True)
class Box:
    """Axis-aligned bounds of a vector quantity (inclusive), one entry per dimension."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    names: tuple[str, ...]

    @property
    def dim(self) -> int:
        """Number of dimensions."""
        return len(self.low)

    def low_tensor(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """Lower bounds as a tensor of shape [dim]."""
        return torch.tensor(self.low, dtype=dtype)

    def high_tensor(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """Upper bounds as a tensor of shape [dim]."""
        return torch.tensor(self.high, dtype=dtype)

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Draw n points uniformly inside the box, shape [n, dim]."""
        u = torch.rand(n, self.dim, generator=generator)
        return self.low_tensor() + u * (self.high_tensor() - self.low_tensor())


#: Batches of at most this many elements are checked in Python floats, with the same results
#: as the tensor ops (``test/test_margins.py`` compares both): a request's one goal then takes a
#: few microseconds instead of 30-70 us, and the decision path checks it four times.
SMALL_BATCH = 64


@functools.lru_cache(maxsize=64)
def _slack_bounds(box: Box, dtype: torch.dtype) -> tuple[list[float], list[float]]:
    """``box``'s bounds widened by 1e-6, computed in ``dtype`` as the tensor check does."""
    return (box.low_tensor(dtype) - 1e-6).tolist(), (box.high_tensor(dtype) + 1e-6).tolist()


def check_batch(name: str, x: torch.Tensor, dim: int) -> torch.Tensor:
    """Validate that ``x`` is a finite float tensor of shape [N, dim] and return it.

    Raises InvalidInputError with a message that names the offending argument.
    """
    if not isinstance(x, torch.Tensor):
        raise InvalidInputError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if x.ndim != 2 or x.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape [N, {dim}], got {list(x.shape)}")
    if not torch.is_floating_point(x):
        raise InvalidInputError(f"{name} must be a floating-point tensor, got {x.dtype}")
    if x.numel() <= SMALL_BATCH:
        rows = [i for i, row in enumerate(x.tolist()) if not all(map(math.isfinite, row))]
        if rows:
            raise InvalidInputError(
                f"{name} holds {len(rows)} non-finite row(s) (NaN or inf), first at index "
                f"{rows[0]}"
            )
        return x
    bad = ~torch.isfinite(x).all(dim=1)
    if bool(bad.any()):
        first = int(torch.nonzero(bad)[0, 0])
        raise InvalidInputError(
            f"{name} holds {int(bad.sum())} non-finite row(s) (NaN or inf), first at index {first}"
        )
    return x


class Environment(ABC):
    """A batched, deterministic, goal-conditioned environment with reach-avoid margins.

    Conventions (shared with the value learning code): the target set is ``l(s, g) <= 0`` and
    the failure set is ``h(s, g) > 0``. A rollout succeeds when some step tau has ``l <= 0``
    while ``h <= 0`` at every step up to and including tau.
    """

    #: Short identifier used in configs, manifests and model folders.
    name: str = ""
    state_space: Box
    goal_space: Box
    action_space: Box
    dt: float
    horizon: int

    @abstractmethod
    def step(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Advance N states by one control step under N actions; returns [N, state_dim]."""

    @abstractmethod
    def target_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Margin l(s, g) of the target set, [N]; the target is reached where l <= 0."""

    @abstractmethod
    def failure_margin(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Margin h(s, g) of the failure set, [N]; the state has failed where h > 0.

        An environment the bridge steps with :class:`~salt_ros.envs.simulators.VectorSimulator`
        is asked ``failure_margin(states)`` alone (the bridge knows no goal): its failure set
        must not depend on the goal, and ``goals`` defaults to None.
        """

    def margin_pair(
        self, states: torch.Tensor, goals: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Both margins (l, h), each [N]; an environment may compute them in one pass."""
        return self.target_margin(states, goals), self.failure_margin(states, goals)

    @abstractmethod
    def features(self) -> torch.nn.Module:
        """A scriptable module mapping augmented states [N, state_dim + goal_dim] to features."""

    @abstractmethod
    def margin_module(self) -> torch.nn.Module:
        """A scriptable module mapping augmented states to the margins (l, h), each [N]."""

    @property
    def aug_dim(self) -> int:
        """Size of the augmented state (state then goal)."""
        return self.state_space.dim + self.goal_space.dim

    def sample_states(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Uniform states over the state space, [n, state_dim]."""
        return self.state_space.sample(n, generator)

    def sample_goals(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Uniform goals over the goal space, [n, goal_dim]."""
        return self.goal_space.sample(n, generator)

    def sample_free_states(
        self, n: int, generator: torch.Generator | None = None, clearance: float = 0.0
    ) -> torch.Tensor:
        """Uniform states at least ``clearance`` outside the failure set (h <= -clearance).

        Rejection sampling from :meth:`sample_states`, asking ``failure_margin(states)`` alone
        (as the bridge's simulator does): an environment whose failure set depends on the goal
        overrides this. The starts of calibration and Table II.
        """
        out: list[torch.Tensor] = []
        have = 0
        for _ in range(1000):
            if have >= n:
                break
            s = self.sample_states(2 * (n - have) + 16, generator)
            s = s[self.failure_margin(s) <= -clearance]
            out.append(s)
            have += s.shape[0]
        if have < n:
            raise ValueError(f"could not sample {n} states with {clearance} m clearance")
        return torch.cat(out)[:n]

    def check_states(self, states: torch.Tensor) -> torch.Tensor:
        """Raise InvalidInputError unless ``states`` is a finite [N, state_dim] float tensor."""
        return check_batch("states", states, self.state_space.dim)

    def check_goals(self, goals: torch.Tensor) -> torch.Tensor:
        """Raise InvalidInputError unless goals are finite, [N, goal_dim] and inside bounds."""
        check_batch("goals", goals, self.goal_space.dim)
        row = None  # the first goal outside the space
        if goals.numel() <= SMALL_BATCH:
            lo, hi = _slack_bounds(self.goal_space, goals.dtype)
            outside = (
                i
                for i, g in enumerate(goals.tolist())
                if any(v < a or v > b for v, a, b in zip(g, lo, hi, strict=True))
            )
            row = next(outside, None)
        else:
            low = self.goal_space.low_tensor(goals.dtype)
            high = self.goal_space.high_tensor(goals.dtype)
            out = (goals < low - 1e-6) | (goals > high + 1e-6)
            if bool(out.any()):
                row = int(torch.nonzero(out.any(dim=1))[0, 0])
        if row is not None:
            raise InvalidInputError(
                f"goal {goals[row].tolist()} at index {row} is outside the goal space "
                f"[{list(self.goal_space.low)}, {list(self.goal_space.high)}]"
            )
        return goals

    def goal_from_position(self, position: tuple[float, float, float]) -> torch.Tensor:
        """The goal [goal_dim] for a requested world position (m); InvalidInputError if none."""
        raise InvalidInputError(f"environment {self.name!r} takes no position goals")

    def position_of_goal(self, goal: torch.Tensor) -> tuple[float, float, float]:
        """World position (m) of a goal [goal_dim], for messages and displays."""
        raise InvalidInputError(f"environment {self.name!r} has no position goals")

    def object_ids(self) -> list[str]:
        """Ids of the discrete goals (objects) of this environment; empty if it has none."""
        return []

    def goal_from_object(self, object_id: str) -> torch.Tensor:
        """The goal [goal_dim] for a discrete object id; InvalidInputError if unknown."""
        ids = self.object_ids()
        if not ids:
            raise InvalidInputError(f"environment {self.name!r} takes no object goals")
        if object_id not in ids:
            raise InvalidInputError(f"unknown object {object_id!r}; known: {ids}")
        return torch.tensor([float(ids.index(object_id))])

    def augment(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Concatenate states and goals into the augmented state the value network sees."""
        return torch.cat([states, goals], dim=1)

    def split(self, augmented: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Inverse of :meth:`augment`."""
        d = self.state_space.dim
        return augmented[:, :d], augmented[:, d:]

    def describe(self) -> dict:
        """Parameters that define the environment, for manifests."""
        return {"name": self.name, "dt": self.dt, "horizon": self.horizon}

    def scene(self) -> dict:
        """What the operator page draws (``docs/web.md``): ``bounds``, ``screen`` and layers.

        The page draws what the scene declares (walls, a goal line, objects, a robot of a named
        shape, a trail), never by the environment's name.
        """
        raise NotImplementedError(f"{self.name}: no scene for the operator page")

    def value_map(self, state: torch.Tensor, n: int) -> dict | None:
        """The states of a value map for a viewer at ``state``, ``n`` points per side; or None.

        A dict with ``states`` [n * n, state_dim] (row j, column i: the j-th value of the map's
        vertical axis, the i-th of its horizontal one), ``x`` and ``y`` (the world extent of the
        two axes), ``at`` (the state the map holds fixed, as a list), ``key`` (what changes the
        map: a new key, a new map) and ``caption``. None: this environment draws no map.
        """
        return None

    # ----------------------------------------------------- the boundary with ROS (REP 103)
    # A task keeps its own conventions inside (the paper's heading, its action units); these
    # four are the only place where they meet ROS's standard messages: poses with yaw
    # counter-clockwise from +x, body-frame velocities (forward x, turn rate z, rad/s).
    def pose_of_state(self, state: torch.Tensor) -> tuple[float, float, float, float]:
        """A state's robot pose in the world frame as ROS has it: (x, y, z, yaw)."""
        raise NotImplementedError(f"{self.name}: its state is no mobile robot's planar pose")

    def state_of_pose(
        self, x: float, y: float, yaw: float, speed: float | None = None
    ) -> torch.Tensor:
        """The state [state_dim] of a robot at (x, y) with ROS yaw; ``speed`` (m/s) if known."""
        raise NotImplementedError(f"{self.name}: its state is no mobile robot's planar pose")

    def twist_of_action(self, action: torch.Tensor) -> tuple[float, float]:
        """The body-frame command of an action: (forward m/s, turn rate rad/s, REP 103)."""
        raise NotImplementedError(f"{self.name}: its actions are no mobile robot's velocities")

    def action_of_twist(self, forward: float, turn_rate: float) -> torch.Tensor:
        """The action [action_dim] of a body-frame command (the inverse of twist_of_action)."""
        raise NotImplementedError(f"{self.name}: its actions are no mobile robot's velocities")

    def evaluation_grid(self, shape: tuple[int, ...]) -> torch.Tensor:
        """Table I's dense grid of augmented states, ``shape`` points per axis (the env's axes)."""
        raise NotImplementedError(f"{self.name}: no dense evaluation grid (Table I)")
