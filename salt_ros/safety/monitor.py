"""Monitors: the value of (state, goal) pairs, behind one interface.

A monitor answers "can the policy, asked for goal g from state s, reach it without failing?"
through a value with the SALT sign convention: ``V <= threshold`` means safe and live. SALT's
learned value is one implementation; the baselines of later work plug in beside it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path

import torch

from salt_ros.core.batching import batched_forward
from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import load_model
from salt_ros.envs.base import Environment
from salt_ros.tasks import get_task


class MonitorError(RuntimeError):
    """The monitor could not produce a trustworthy value (the goal must be treated as unsafe)."""


class Monitor(ABC):
    """Scores (state, goal) pairs; lower is safer, ``<= 0`` is predicted safe and live."""

    name: str = ""

    def __init__(self, env: Environment):
        self.env = env

    @abstractmethod
    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        """Values for validated augmented states [N, aug_dim] -> [N]."""

    def values(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """V for N states and N goals, after validating both (InvalidInputError if bad)."""
        states = self.env.check_states(states).to(torch.float32)
        goals = self.env.check_goals(goals).to(torch.float32)
        if states.shape[0] != goals.shape[0]:
            raise InvalidInputError(
                f"{states.shape[0]} states but {goals.shape[0]} goals: pass one goal per state"
            )
        return self._values(self.env.augment(states, goals))

    def values_at(self, state: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """V of M candidate goals at one state ([state_dim] or [1, state_dim]) -> [M]."""
        state = state.reshape(1, -1)
        return self.values(state.expand(goals.shape[0], -1), goals)


class LearnedValueMonitor(Monitor):
    """SALT's monitor: a TorchScript reach-avoid value network verified against its manifest."""

    name = "salt"

    def __init__(self, env: Environment, module: torch.nn.Module, info: dict | None = None):
        super().__init__(env)
        self.module = module
        self.info = info or {}
        expected = self.info.get("input_dim", env.aug_dim)
        if expected != env.aug_dim:
            raise InvalidInputError(
                f"value model takes {expected}-D inputs but environment {env.name!r} has "
                f"{env.aug_dim}-D augmented states"
            )

    @classmethod
    def from_folder(
        cls, env: Environment, folder: Path | None = None, filename: str = "value.pt"
    ) -> LearnedValueMonitor:
        """Load ``filename`` from ``folder`` (default: the models shipped for ``env``)."""
        folder = Path(folder) if folder is not None else get_task(env.name).model_dir
        module, entry = load_model(folder, filename, kind="value", env_description=env.describe())
        return cls(env, module, entry)

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        out = batched_forward(self.module, aug)
        if not bool(torch.isfinite(out).all()):
            # Never let a NaN value read as "not > 0": the caller must treat it as unknown.
            raise MonitorError("value model returned non-finite values for finite input")
        return out


class EnsembleMonitor:
    """The Ensemble baseline: an open-loop check of M policies' disagreement, step by step.

    It cannot look ahead: it flags a (state, goal) once, at any step of the execution, the
    variance of the members' actions (population variance over members, summed over action
    dimensions: the trace of their covariance) exceeds ``epsilon``.
    """

    name = "ensemble"

    def __init__(self, env: Environment, members: list[torch.nn.Module], epsilon: float):
        if len(members) < 2:
            raise InvalidInputError(f"an ensemble needs at least 2 members, got {len(members)}")
        if not epsilon >= 0:
            raise InvalidInputError(f"epsilon must be >= 0, got {epsilon}")
        self.env = env
        self.members = members
        self.epsilon = float(epsilon)

    @classmethod
    def from_folder(
        cls, env: Environment, epsilon: float, folder: Path | None = None, members: int = 5
    ) -> EnsembleMonitor:
        """Load ``ensemble_1.pt`` ... ``ensemble_<members>.pt``, each checked by its manifest."""
        folder = Path(folder) if folder is not None else get_task(env.name).model_dir
        nets = [
            load_model(
                folder, f"ensemble_{k}.pt", kind="ensemble_member", env_description=env.describe()
            )[0]
            for k in range(1, members + 1)
        ]
        return cls(env, nets, epsilon)

    def variance(self, aug: torch.Tensor) -> torch.Tensor:
        """Disagreement of the members at augmented states [N, aug_dim] -> [N]."""
        actions = torch.stack([batched_forward(m, aug) for m in self.members])
        out = actions.reshape(len(self.members), aug.shape[0], -1).var(dim=0, unbiased=False)
        return out.sum(dim=1)

    def step_flags(self, aug: torch.Tensor) -> torch.Tensor:
        """The per-step check: True where the members disagree by more than epsilon."""
        return self.variance(aug) > self.epsilon
