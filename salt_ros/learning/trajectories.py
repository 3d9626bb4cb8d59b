"""One trajectory-batch type for value learning, from batched rollouts or recorded episodes.

A :class:`TrajectoryBatch` holds every kept state of a set of trajectories as flat rows:
the augmented state (s, g), its margins l and h, its exact undiscounted reach-avoid label along
its own trajectory (:func:`salt_ros.core.backup.trajectory_values`), the row of its next state
and which rows start or end a trajectory. Both value solvers read only this type:

- ``rollout`` regresses the labels of start rows and of ``pool`` rows;
- ``rarl`` bootstraps through ``next_index`` (max(l, h) at a ``final`` row).

Navigation fills it from tensor rollouts of the policy (:meth:`TrajectoryBatch.from_rollouts`),
the tabletop from robosuite episodes recorded in the simulator pool
(:meth:`TrajectoryBatch.from_episodes`). :class:`ValidationSet` scores a network's sign on
held-out trajectories' starts against their true outcome, for either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from salt_ros.core.backup import trajectory_values
from salt_ros.core.batching import Policy, batched_forward
from salt_ros.core.metrics import value_confusion
from salt_ros.core.seeds import block
from salt_ros.envs.base import Environment
from salt_ros.rollouts.batched import Trajectories, rollout_outcomes
from salt_ros.rollouts.pool import EpisodeResult


@dataclass
class TrajectoryBatch:
    """Trajectories as flat rows, M in all."""

    x: torch.Tensor  # [M, aug_dim] augmented states (s, g)
    l: torch.Tensor  # noqa: E741  [M] target margin (<= 0: in the target)
    h: torch.Tensor  # [M] failure margin (> 0: failed)
    value: torch.Tensor  # [M] exact undiscounted value along the row's own trajectory
    next_index: torch.Tensor  # [M] row of the next state (the row itself at a final row)
    final: torch.Tensor  # [M] bool: last kept state of its trajectory
    start: torch.Tensor  # [M] bool: first state of its trajectory
    pool: torch.Tensor  # [M] bool: rows the non-start part of a training batch draws from
    trajectory: torch.Tensor  # [M] trajectory number

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @classmethod
    def from_rollouts(cls, traj: Trajectories, truncate: bool = True) -> TrajectoryBatch:
        """Rows of batched rollouts (``rollout_trajectories``), time-major.

        ``truncate`` keeps each trajectory only up to its outcome step (first failure or first
        reach): from those states the outcome happens within the horizon, so their labels are
        exact; the pool is then every kept row but the starts (which training draws
        separately). Without it every state is kept (the transitions of a replay buffer) and
        the pool is every row that has a next state.
        """
        steps1, n = traj.l.shape
        values = trajectory_values(traj.l, traj.h)
        keep = torch.ones(steps1, n, dtype=torch.bool)
        if truncate:
            ended = (traj.h > 0) | (traj.l <= 0)
            first = torch.where(ended.any(0), ended.float().argmax(0), torch.tensor(steps1 - 1))
            keep = torch.arange(steps1).unsqueeze(1) <= first.unsqueeze(0)
        goals = traj.goals.unsqueeze(0).expand(steps1, -1, -1)
        x = torch.cat([traj.states[keep], goals[keep]], dim=1)
        m = x.shape[0]
        rows = torch.full((steps1, n), -1, dtype=torch.long)
        rows[keep] = torch.arange(m)
        after = torch.full_like(rows, -1)
        after[:-1] = rows[1:]
        nxt = after[keep]
        final = nxt < 0
        start = torch.zeros(steps1, n, dtype=torch.bool)
        start[0] = True
        start = start[keep]
        return cls(
            x=x,
            l=traj.l[keep],
            h=traj.h[keep],
            value=values[keep],
            next_index=torch.where(final, torch.arange(m), nxt),
            final=final,
            start=start,
            pool=~start if truncate else ~final,
            trajectory=torch.arange(n).expand(steps1, -1)[keep],
        )

    @classmethod
    def from_episodes(cls, env, results: list[EpisodeResult], final_scenes) -> TrajectoryBatch:
        """Rows of recorded episodes (``final_scenes[i]``: the scene after the last action).

        An episode of the pool stops at its outcome, so every row's label is exact; the pool is
        every row.
        """
        margins = env.margin_module()
        parts: dict[str, list[torch.Tensor]] = {k: [] for k in ("x", "v", "n", "t")}
        offset = 0
        with_joints = env.state_space.dim > 30  # a state that adds the arm's joints
        for k, (r, last) in enumerate(zip(results, final_scenes, strict=True)):
            scenes = np.concatenate([r.scenes.reshape(-1, 30), np.asarray(last).reshape(1, 30)])
            if with_joints:
                if r.joints is None or r.final_joints is None:
                    raise ValueError(f"episode seed {r.seed} was recorded without its joints")
                joints = np.concatenate([r.joints, np.asarray(r.final_joints).reshape(1, -1)])
                scenes = np.concatenate([scenes, joints], axis=1)
            s = torch.as_tensor(scenes, dtype=torch.float32)
            x = env.augment(s, torch.full((s.shape[0], 1), float(r.goal)))
            lm, h = margins(x)  # per episode for its labels (as recorded)
            rows = s.shape[0]
            idx = torch.arange(offset, offset + rows)
            parts["x"].append(x)
            parts["v"].append(trajectory_values(lm.unsqueeze(1), h.unsqueeze(1))[:, 0])
            parts["n"].append(torch.cat([idx[1:], idx[-1:]]))
            parts["t"].append(torch.full((rows,), k))
            offset += rows
        nxt = torch.cat(parts["n"])
        rows = torch.arange(nxt.shape[0])
        final = nxt == rows
        start = torch.ones_like(final)
        start[1:] = final[:-1]
        x = torch.cat(parts["x"])
        lm, h = margins(x)
        return cls(
            x=x,
            l=lm,
            h=h,
            value=torch.cat(parts["v"]),
            next_index=nxt,
            final=final,
            start=start,
            pool=torch.ones_like(final),
            trajectory=torch.cat(parts["t"]),
        )


@dataclass
class ValidationSet:
    """Held-out starts (s, g) with their true outcome, to score a value network's sign."""

    aug: torch.Tensor  # [N, aug_dim]
    success: torch.Tensor  # [N] bool

    @classmethod
    def make(cls, env: Environment, policy: Policy, n: int, seed: int) -> ValidationSet:
        """Sample ``n`` uniform points (seeded apart from training) and roll each out."""
        gen = torch.Generator().manual_seed(block("validation_sets").at(0, seed))
        s, g = env.sample_states(n, gen), env.sample_goals(n, gen)
        out = rollout_outcomes(env, policy, s, g)
        return cls(aug=torch.cat([s, g], dim=1), success=out.success)

    @classmethod
    def from_starts(cls, batch: TrajectoryBatch) -> ValidationSet:
        """The starts of held-out trajectories, their outcome given by their exact label."""
        return cls(aug=batch.x[batch.start], success=batch.value[batch.start] <= 0)

    def score(self, net) -> dict:
        """Confusion rates (percent) and F1 of the net's sign on this set."""
        v = batched_forward(net.squashed, self.aug)
        return value_confusion(v, self.success).as_dict()


__all__ = ["TrajectoryBatch", "ValidationSet"]
