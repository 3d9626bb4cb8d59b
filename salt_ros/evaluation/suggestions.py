"""How often a suggested goal really works, against the search threshold.

The search returns the closest goal with V <= threshold, so with threshold 0 it picks goals on
the predicted boundary, exactly where a learned value is least certain. This measures, on
held-out requests that the policy would fail and the monitor rejects, how often the suggestion
found at each threshold truly succeeds in a rollout, and how often one is found at all.
"""

from __future__ import annotations

from dataclasses import replace

import torch
from tqdm import tqdm

from salt_ros.envs.base import Environment
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.safety.goal_search import ContinuousSearchConfig, continuous_goal_search
from salt_ros.safety.monitor import Monitor


def unsafe_requests(
    env: Environment, policy, monitor: Monitor, n: int, seed: int, clearance: float = 0.5
) -> tuple[torch.Tensor, torch.Tensor]:
    """Up to n (start, goal) requests that fail in a rollout and that the monitor rejects."""
    gen = torch.Generator().manual_seed(seed)
    s = env.sample_free_states(60 * n, gen, clearance=clearance)
    g = env.sample_goals(s.shape[0], gen)
    fails = ~rollout_outcomes(env, policy, s, g).success
    rejected = monitor.values(s, g) > 0
    idx = torch.nonzero(fails & rejected)[:, 0][:n]
    return s[idx], g[idx]


def suggestion_reliability(
    env: Environment,
    policy,
    monitor: Monitor,
    thresholds: list[float],
    n: int = 200,
    seed: int = 2024,
    base: ContinuousSearchConfig | None = None,
    progress: bool = True,
) -> list[dict]:
    """For each threshold: share of requests given a suggestion, and share of those that work."""
    base = base or ContinuousSearchConfig()
    starts, goals = unsafe_requests(env, policy, monitor, n, seed)
    rows = []
    for thr in tqdm(thresholds, desc="suggestion reliability", disable=not progress):
        cfg = replace(base, threshold=float(thr))
        gen = torch.Generator().manual_seed(seed)
        found_s, found_g, dist = [], [], []
        for s0, g0 in zip(starts, goals, strict=True):
            res = continuous_goal_search(monitor, s0, g0, cfg, gen)
            if res.goal is not None:
                found_s.append(s0)
                found_g.append(res.goal)
                dist.append(res.distance)
        worked = 0
        if found_s:
            out = rollout_outcomes(env, policy, torch.stack(found_s), torch.stack(found_g))
            worked = int(out.success.sum())
        k = len(found_s)
        rows.append(
            {
                "threshold": float(thr),
                "requests": int(starts.shape[0]),
                "suggested": k,
                "suggested_pct": 100.0 * k / max(1, starts.shape[0]),
                "worked": worked,
                "worked_pct_of_suggested": 100.0 * worked / k if k else float("nan"),
                "mean_distance_m": sum(dist) / k if k else float("nan"),
            }
        )
    return rows
