"""Batched policy rollouts: ground-truth outcomes and full trajectories.

Outcomes follow the one ground-truth rule, ``salt_ros.core.outcome.step_outcome``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tqdm import tqdm

from salt_ros.core.batching import Policy, batched_forward
from salt_ros.core.outcome import Outcome, step_outcome
from salt_ros.envs.base import Environment


@dataclass
class Outcomes:
    """Result of :func:`rollout_outcomes`: per start, the outcome code and the step it ended."""

    outcome: torch.Tensor  # int8 [N]: Outcome.REACHED, FAILED or TIMED_OUT
    end_step: torch.Tensor  # int32 [N]: step of the outcome (horizon for a timeout)
    policy_rows: int  # total rows passed through the policy (for benchmarks)
    batch_sizes: list[int]  # rows per policy call, in order (for benchmarks)

    @property
    def success(self) -> torch.Tensor:
        """Boolean [N]: reached the target without failing first."""
        return self.outcome == Outcome.REACHED


def rollout_outcomes(
    env: Environment,
    policy: Policy,
    states: torch.Tensor,
    goals: torch.Tensor,
    horizon: int | None = None,
    chunk: int = 65536,
    compact_fraction: float = 0.05,
    progress: bool = False,
    observe: Callable[[torch.Tensor, torch.Tensor], None] | None = None,
) -> Outcomes:
    """Roll ``policy`` out from every (state, goal) and classify each rollout.

    Finished rollouts are dropped from the batch (whenever at least ``compact_fraction`` of it
    has finished since the last compaction), so the cost follows the number of live rollouts.
    ``observe(rows, aug)``, if given, sees every augmented state at which the policy acts, for
    the rollouts still live (``rows`` index the starts): an open-loop monitor's per-step check.
    """
    horizon = env.horizon if horizon is None else int(horizon)
    n = states.shape[0]
    outcome = torch.full((n,), int(Outcome.TIMED_OUT), dtype=torch.int8)
    end_step = torch.full((n,), horizon, dtype=torch.int32)
    idx = torch.arange(n)
    s, g = states.clone(), goals.clone()
    live = torch.ones(n, dtype=torch.bool)
    rows = 0
    sizes: list[int] = []
    bar = tqdm(total=horizon, desc="rollouts", disable=not progress, leave=False)
    for t in range(horizon + 1):
        if t > 0:
            aug = torch.cat([s, g], dim=1)
            if observe is not None:
                observe(idx[live], aug[live])
            a = batched_forward(policy, aug, chunk)
            rows += s.shape[0]
            sizes.append(s.shape[0])
            s = env.step(s, a)
            bar.update(1)
        now = step_outcome(env, s, g)
        fail = live & (now == Outcome.FAILED)
        reach = live & (now == Outcome.REACHED)
        ended = fail | reach
        if bool(ended.any()):
            outcome[idx[fail]] = Outcome.FAILED
            outcome[idx[reach]] = Outcome.REACHED
            end_step[idx[ended]] = t
            live &= ~ended
        n_dead = live.numel() - int(live.sum())
        if n_dead and n_dead >= compact_fraction * live.numel():
            s, g, idx, live = s[live], g[live], idx[live], live[live]
            if idx.numel() == 0:
                break
        bar.set_postfix(live=int(live.sum()))
    bar.close()
    return Outcomes(outcome=outcome, end_step=end_step, policy_rows=rows, batch_sizes=sizes)


@dataclass
class Trajectories:
    """Full trajectories: states [T + 1, N, state_dim], and margins [T + 1, N]."""

    states: torch.Tensor
    goals: torch.Tensor  # [N, goal_dim]
    l: torch.Tensor
    h: torch.Tensor


def rollout_trajectories(
    env: Environment,
    policy: Policy,
    states: torch.Tensor,
    goals: torch.Tensor,
    horizon: int | None = None,
    chunk: int = 65536,
    progress: bool = False,
) -> Trajectories:
    """Roll every start out for the whole horizon (nothing dropped) and keep every state."""
    horizon = env.horizon if horizon is None else int(horizon)
    traj = torch.empty(horizon + 1, *states.shape)
    traj[0] = states
    s = states.clone()
    for t in tqdm(range(1, horizon + 1), desc="trajectories", disable=not progress, leave=False):
        a = batched_forward(policy, torch.cat([s, goals], dim=1), chunk)
        s = env.step(s, a)
        traj[t] = s
    flat = traj.reshape(-1, states.shape[1])
    g_rep = goals.repeat(horizon + 1, 1)
    lm = env.target_margin(flat, g_rep).reshape(horizon + 1, -1)
    h = env.failure_margin(flat, g_rep).reshape(horizon + 1, -1)
    return Trajectories(states=traj, goals=goals, l=lm, h=h)


__all__ = ["Outcomes", "Policy", "Trajectories", "rollout_outcomes", "rollout_trajectories"]
