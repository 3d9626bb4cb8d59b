"""Batched policy rollouts: ground-truth outcomes and full trajectories.

Ground truth of a rollout (shared with the value's definition): success if some step tau has
``l <= 0`` while ``h <= 0`` at every step up to and including tau; failure if ``h > 0`` comes
first; a timeout if neither happens within the horizon. Timeouts count as failures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tqdm import tqdm

from salt_ros.envs.base import Environment

REACHED, FAILED, TIMEOUT = 1, -1, 0

Policy = Callable[[torch.Tensor], torch.Tensor]


def step_outcome(env: Environment, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
    """Outcome decided at these states, int8 [N]: the one definition of the ground-truth rule.

    FAILED where h > 0, REACHED where l <= 0 with h <= 0, and 0 where neither (still running).
    """
    h = env.failure_margin(states, goals)
    lm = env.target_margin(states, goals)
    out = torch.zeros(states.shape[0], dtype=torch.int8)
    out[h > 0] = FAILED
    out[(h <= 0) & (lm <= 0)] = REACHED
    return out


def batched_forward(fn: Policy, x: torch.Tensor, chunk: int = 65536) -> torch.Tensor:
    """Apply ``fn`` to ``x`` in chunks of at most ``chunk`` rows (cache-friendly, same result)."""
    with torch.inference_mode():
        if x.shape[0] <= chunk:
            return fn(x)
        return torch.cat([fn(c) for c in x.split(chunk)])


@dataclass
class Outcomes:
    """Result of :func:`rollout_outcomes`: per start, the outcome code and the step it ended."""

    outcome: torch.Tensor  # int8 [N]: REACHED, FAILED or TIMEOUT
    end_step: torch.Tensor  # int32 [N]: step of the outcome (horizon for a timeout)
    policy_rows: int  # total rows passed through the policy (for benchmarks)
    batch_sizes: list[int]  # rows per policy call, in order (for benchmarks)

    @property
    def success(self) -> torch.Tensor:
        """Boolean [N]: reached the target without failing first."""
        return self.outcome == REACHED


def rollout_outcomes(
    env: Environment,
    policy: Policy,
    states: torch.Tensor,
    goals: torch.Tensor,
    horizon: int | None = None,
    chunk: int = 65536,
    compact_fraction: float = 0.05,
    progress: bool = False,
) -> Outcomes:
    """Roll ``policy`` out from every (state, goal) and classify each rollout.

    Finished rollouts are dropped from the batch (whenever at least ``compact_fraction`` of it
    has finished since the last compaction), so the cost follows the number of live rollouts.
    """
    horizon = env.horizon if horizon is None else int(horizon)
    n = states.shape[0]
    outcome = torch.full((n,), TIMEOUT, dtype=torch.int8)
    end_step = torch.full((n,), horizon, dtype=torch.int32)
    idx = torch.arange(n)
    s, g = states.clone(), goals.clone()
    live = torch.ones(n, dtype=torch.bool)
    rows = 0
    sizes: list[int] = []
    bar = tqdm(total=horizon, desc="rollouts", disable=not progress, leave=False)
    for t in range(horizon + 1):
        if t > 0:
            a = batched_forward(policy, torch.cat([s, g], dim=1), chunk)
            rows += s.shape[0]
            sizes.append(s.shape[0])
            s = env.step(s, a)
            bar.update(1)
        now = step_outcome(env, s, g)
        fail = live & (now == FAILED)
        reach = live & (now == REACHED)
        ended = fail | reach
        if bool(ended.any()):
            outcome[idx[fail]] = FAILED
            outcome[idx[reach]] = REACHED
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
