"""How a task runs its policy offline: the :class:`Rollouts` protocol and its two kinds.

A task names one kind (``Task.rollouts``) and the offline stages ask it, never which task
they are on:

- :class:`BatchedRollouts` (``BATCHED``): the environment's tensor dynamics, many rollouts at
  once in this process (navigation, the example point robot);
- :class:`PoolRollouts` (``POOL``): one simulator per worker process, episodes by seed through
  :class:`~salt_ros.rollouts.pool.RolloutPool`, opened and closed by :meth:`PoolRollouts.open`
  and nowhere else (the tabletop).

A stage that computes differently on the two kinds states both ways at once,
``task.rollouts.dispatch(batched=..., pool=...)``: the task's kind calls its own one, so a
stage that forgets a kind fails at its first call (a missing keyword), not on another task
months later, and no stage compares names.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, TypeVar, runtime_checkable

import torch

from salt_ros.core.batching import Policy
from salt_ros.envs.base import Environment
from salt_ros.rollouts.batched import (
    Outcomes,
    Trajectories,
    rollout_outcomes,
    rollout_trajectories,
)

if TYPE_CHECKING:  # the pool imports Ray: only where a simulator runs
    from salt_ros.rollouts.pool import RolloutPool

T = TypeVar("T")


@runtime_checkable
class Rollouts(Protocol):
    """A task's way of running its policy from starts to outcomes."""

    #: "batched" or "pool": recorded in results and docs, never branched on.
    name: str

    def dispatch(
        self,
        *,
        batched: Callable[[BatchedRollouts], T],
        pool: Callable[[PoolRollouts], T],
    ) -> T:
        """Call the way of a stage that belongs to this kind, with this object."""


@dataclass(frozen=True)
class BatchedRollouts:
    """Tensor dynamics: the policy rolled out over batches of (state, goal) in this process."""

    name: str = "batched"

    def dispatch(self, *, batched, pool):
        """``batched(self)``."""
        return batched(self)

    def outcomes(
        self, env: Environment, policy: Policy, states: torch.Tensor, goals: torch.Tensor, **kw
    ) -> Outcomes:
        """Ground truth of every (state, goal): :func:`rollout_outcomes`."""
        return rollout_outcomes(env, policy, states, goals, **kw)

    def trajectories(
        self, env: Environment, policy: Policy, states: torch.Tensor, goals: torch.Tensor, **kw
    ) -> Trajectories:
        """Every state the policy visits from each (state, goal): :func:`rollout_trajectories`."""
        return rollout_trajectories(env, policy, states, goals, **kw)


@dataclass(frozen=True)
class PoolRollouts:
    """A simulator per worker process: episodes by seed through a :class:`RolloutPool`."""

    name: str = "pool"

    def dispatch(self, *, batched, pool):
        """``pool(self)``."""
        return pool(self)

    def open(self, cfg: dict, workers: int | None = None) -> AbstractContextManager[RolloutPool]:
        """The pool of an offline config (``workers``, ``sim``): use it as ``with ... as pool``.

        The one place a stage starts simulator workers; the ``with`` block stops them (and a
        local Ray) whatever happens inside it.
        """
        from salt_ros.rollouts.pool import RolloutPool

        return RolloutPool.of_config(cfg, workers)


BATCHED = BatchedRollouts()
POOL = PoolRollouts()

__all__ = ["BATCHED", "POOL", "BatchedRollouts", "PoolRollouts", "Rollouts"]
