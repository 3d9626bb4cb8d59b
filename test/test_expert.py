"""Grid reach-avoid solver and its expert controller, on a coarse grid (41 x 41 x 24).

Protects the demonstrations' source: the grid reach-avoid values against hand cases and the
expert reaching its goals without collisions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from salt_ros.core.outcome import Outcome
from salt_ros.experts.grid_reach_avoid import ExpertConfig


def test_solution_shape_and_convergence(expert, expert_config):
    exp, info = expert
    sol = exp.solutions[0.0]
    k = sol.values.shape[0]
    assert sol.values.shape == (k, 41, 41, 24)
    assert sol.iterations == k - 1
    assert sol.converged
    assert info["+0.0"]["converged"] and info["+0.0"]["iterations"] == sol.iterations
    assert 0.0 < info["+0.0"]["reachable_fraction"] < 1.0
    assert sol.omegas.tolist() == pytest.approx(np.linspace(-2, 2, 9).tolist())


def test_values_non_increasing_in_k(expert):
    exp, _ = expert
    v = exp.solutions[0.0].values
    # V_{k+1} <= V_k holds exactly: the backup is monotone and V_1 <= V_0 = max(h, l).
    assert bool((v[1:] <= v[:-1]).all())
    assert bool((v[-1] < v[0]).any())


def test_initial_value_and_failure_lower_bound(env, expert, expert_config):
    exp, _ = expert
    sol = exp.solutions[0.0]
    nodes = sol.grid.nodes()
    goals = torch.zeros(nodes.shape[0], 1)
    h = env.failure_margin(nodes) + expert_config.safety_margin
    lm = env.target_margin(nodes, goals)
    torch.testing.assert_close(sol.values[0].reshape(-1), torch.maximum(h, lm))
    # Every V_k >= inflated h: nothing inside a wall (or within the margin of one) is safe.
    assert bool((sol.values.reshape(sol.values.shape[0], -1) >= h).all())


def test_final_value_signs_at_known_points(expert):
    exp, _ = expert
    sol = exp.solutions[0.0]
    pts = torch.tensor(
        [
            [3.0, 0.0, 0.0],  # goal centre
            [3.0, -1.5, 0.0],  # 1.5 m below the goal, facing it
            [0.0, 2.0, 0.0],  # inside the middle wall
            [4.9, 0.0, 1.0],  # inside the border wall
        ]
    )
    v = sol.grid.interpolate(sol.final, pts)
    assert v[0] <= 0 and v[1] <= 0
    assert v[2] > 0 and v[3] > 0


STARTS = [
    (-3.0, 0.0, math.pi / 2),  # left room, must pass through the gap
    (2.0, -2.0, 0.0),
    (-2.0, 3.0, math.pi),  # left room, facing away
    (4.0, 4.0, math.pi),
]


def test_expert_rollouts_reach_without_collision(env, expert, expert_config):
    exp, _ = expert
    starts = torch.tensor(STARTS)
    records = exp.rollout(starts, 0.0)
    assert len(records) == len(STARTS)
    omegas = set(exp.solutions[0.0].omegas.tolist())
    m = expert_config.macro_steps
    for start, rec in zip(STARTS, records, strict=True):
        st, ac = rec["states"], rec["actions"]
        assert rec["outcome"] == Outcome.REACHED
        assert rec["goal_y"] == 0.0
        assert st.shape[0] == ac.shape[0] + 1 and ac.shape[0] > 0
        torch.testing.assert_close(st[0], torch.tensor(start))
        goals = torch.zeros(st.shape[0], 1)
        h = env.failure_margin(st)
        lm = env.target_margin(st, goals)
        assert bool((h <= 0).all()), "the expert touched a wall"
        assert lm[-1] <= 0, "the last state is not in the target"
        assert bool((lm[:-1] > 0).all()), "the record runs past the first reach"
        # The record is a real trajectory of the dynamics under its own actions ...
        torch.testing.assert_close(env.step(st[:-1], ac), st[1:], atol=1e-5, rtol=0)
        # ... whose turn rates come from the solver's set, held for macro_steps steps.
        assert set(ac.tolist()) <= omegas
        for j in range(0, ac.shape[0], m):
            assert len(set(ac[j : j + m].tolist())) == 1


def test_expert_rollout_from_failed_or_reached_start(expert):
    exp, _ = expert
    recs = exp.rollout(torch.tensor([[0.0, 2.0, 0.0], [3.0, 0.1, 0.0]]), 0.0)
    assert [r["outcome"] for r in recs] == [Outcome.FAILED, Outcome.REACHED]
    assert [r["actions"].shape[0] for r in recs] == [0, 0]
    assert [r["states"].shape[0] for r in recs] == [1, 1]


def test_collect_demonstrations(env, expert_demos, expert_config):
    arrays, stats = expert_demos
    n = arrays["states"].shape[0]
    assert arrays["states"].shape == (n, 3)
    assert arrays["actions"].shape == (n,)
    assert arrays["goals"].shape == (n, 1)
    assert arrays["traj"].shape == (n,)
    assert arrays["starts"].shape == (expert_config.demos_per_goal, 3)
    assert sorted(np.unique(arrays["traj"]).tolist()) == list(range(expert_config.demos_per_goal))
    assert np.all(arrays["goals"] == 0.0)
    assert np.all(np.abs(arrays["actions"]) <= 2.0)
    s = torch.as_tensor(arrays["states"])
    assert bool((env.failure_margin(s) <= 0).all())
    starts = torch.as_tensor(arrays["starts"])
    assert bool((env.failure_margin(starts) <= -expert_config.start_clearance).all())
    st = stats["+0.0"]
    assert st["reached"] >= expert_config.demos_per_goal
    assert st["success_rate"] == pytest.approx(st["reached"] / st["tried"])


def test_expert_config_from_dict():
    cfg = ExpertConfig.from_dict({"grid": [11, 11, 8], "train_goals": [1.0], "seed": 3})
    assert cfg.grid == (11, 11, 8) and cfg.train_goals == (1.0,) and cfg.seed == 3
    with pytest.raises(TypeError):
        ExpertConfig.from_dict({"grdi": [11, 11, 8]})
