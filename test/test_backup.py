"""Reach-avoid backups, trajectory values vs rollout ground truth, and the SymLog squashing.

Protects the one definition of the value: the undiscounted and discounted backups against
hand-computed values, trajectory values against rollout ground truth (V <= 0 exactly when the
rollout succeeds), and the SymLog squashing that keeps the zero level set.
"""

from __future__ import annotations

import math

import pytest
import torch

from salt_ros.core.backup import (
    discounted_backup,
    reach_avoid_backup,
    trajectory_values,
)
from salt_ros.core.outcome import Outcome
from salt_ros.envs.base import Box, Environment
from salt_ros.learning.networks import SymLog, build_policy
from salt_ros.rollouts.batched import rollout_outcomes, rollout_trajectories

# Columns are trajectories, rows the steps 0..T. Values computed by hand from
# V_T = max(l_T, h_T), V_t = max(h_t, min(l_t, V_{t+1})).
CASES = {
    # reach at t = 1, crash at t = 2 afterwards: success
    "reach_then_crash": ([1.0, -1.0, 1.0, 1.0], [-1.0, -1.0, 1.0, 1.0], [-1.0, -1.0, 1.0, 1.0]),
    # crash at t = 1 before reaching at t = 2: failure
    "crash_then_reach": ([1.0, 1.0, -1.0, -1.0], [-1.0, 0.5, -1.0, -1.0], [0.5, 0.5, -1.0, -1.0]),
    # never reach, never crash: failure, value = the smallest l
    "never_reach": ([2.0, 1.0, 0.5, 0.3], [-1.0, -1.0, -1.0, -1.0], [0.3, 0.3, 0.3, 0.3]),
    # reach exactly at the last step: success
    "reach_at_last": ([2.0, 1.0, 0.5, -0.2], [-1.0, -0.5, -0.3, -0.4], [-0.2, -0.2, -0.2, -0.2]),
    # reach and crash at the same step: failure (h <= 0 is needed at the reach step)
    "reach_while_crashed": ([1.0, -1.0, -1.0, -1.0], [-1.0, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5]),
    # on the boundaries: l = 0 and h = 0 count as reached and not failed
    "boundary": ([0.5, 0.0, 1.0, 1.0], [-1.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 1.0]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_trajectory_values_hand_cases(name):
    lm, h, expected = CASES[name]
    lm = torch.tensor(lm, dtype=torch.float64).unsqueeze(1)
    v = trajectory_values(lm, torch.tensor(h, dtype=torch.float64).unsqueeze(1))
    assert v[:, 0].tolist() == expected


def test_trajectory_values_batched_columns_are_independent():
    names = sorted(CASES)
    lm = torch.tensor([CASES[n][0] for n in names], dtype=torch.float64).T
    h = torch.tensor([CASES[n][1] for n in names], dtype=torch.float64).T
    v = trajectory_values(lm, h)
    assert v.shape == (4, len(names))
    assert v.T.tolist() == [CASES[n][2] for n in names]
    assert (v[0] <= 0).tolist() == [
        n in ("boundary", "reach_at_last", "reach_then_crash") for n in names
    ]


def test_trajectory_values_equal_the_closed_form_and_definition():
    # V_t = min_{tau >= t} max(l_tau, max_{t <= s <= tau} h_s), and V_0 <= 0 iff some tau
    # has l_tau <= 0 with h <= 0 at every step up to and including tau.
    g = torch.Generator().manual_seed(0)
    t1, n = 12, 400
    lm = torch.randn(t1, n, generator=g, dtype=torch.float64) + 0.8
    h = torch.randn(t1, n, generator=g, dtype=torch.float64) - 1.2
    v = trajectory_values(lm, h)
    for t in range(t1):
        run_h = torch.cummax(h[t:], dim=0).values
        closed = torch.maximum(lm[t:], run_h).min(dim=0).values
        assert torch.equal(v[t], closed)
    succ = ((lm <= 0) & (torch.cummax(h, dim=0).values <= 0)).any(dim=0)
    assert torch.equal(v[0] <= 0, succ)
    assert 0 < int(succ.sum()) < n


def test_trajectory_value_sign_matches_rollout_outcomes(env):
    torch.manual_seed(0)
    policy = build_policy(env, {"hidden": 16, "layers": 2}).eval()
    g = torch.Generator().manual_seed(1)
    n = 1000
    s0, g0 = env.sample_states(n, g), env.sample_goals(n, g)
    horizon = 200
    out = rollout_outcomes(env, policy, s0, g0, horizon=horizon)
    traj = rollout_trajectories(env, policy, s0, g0, horizon=horizon)
    assert traj.states.shape == (horizon + 1, n, 3)
    assert traj.l.shape == traj.h.shape == (horizon + 1, n)
    torch.testing.assert_close(traj.states[0], s0)
    v = trajectory_values(traj.l, traj.h)
    succ = out.success
    assert 0 < int(succ.sum()) < n, "need both outcomes for a meaningful comparison"
    assert torch.equal(v[0] <= 0, succ)


def test_reach_avoid_backup_hand_values():
    lm = torch.tensor([1.0, 1.0, -1.0, -1.0])
    h = torch.tensor([-1.0, 2.0, -2.0, -2.0])
    vn = torch.tensor([-2.0, -2.0, 3.0, -3.0])
    assert reach_avoid_backup(lm, h, vn).tolist() == [-1.0, 2.0, -1.0, -2.0]


def test_discounted_backup_gamma_one_is_undiscounted_and_hand_value():
    g = torch.Generator().manual_seed(2)
    lm, h, vn = (torch.randn(500, generator=g) for _ in range(3))
    assert torch.equal(discounted_backup(lm, h, vn, 1.0), reach_avoid_backup(lm, h, vn))
    # gamma = 0.9: 0.9 max(-1, min(1, -2)) + 0.1 max(1, -1) = -0.9 + 0.1
    out = discounted_backup(torch.tensor([1.0]), torch.tensor([-1.0]), torch.tensor([-2.0]), 0.9)
    assert out.item() == pytest.approx(-0.8)
    # gamma = 0: no future, max(l, h)
    out = discounted_backup(lm, h, vn, 0.0)
    torch.testing.assert_close(out, torch.maximum(lm, h))


# ------------------------------------------------------------------------ SymLog


@pytest.mark.parametrize("scale", [0.5, 1.0, 5.0])
def test_symlog_properties(scale):
    f = SymLog(scale)
    x = torch.linspace(-100.0, 100.0, 4001, dtype=torch.float64)
    y = f(x)
    assert torch.equal(f(-x), -y)  # odd
    assert bool((y[1:] > y[:-1]).all())  # strictly increasing
    assert f(torch.zeros(1, dtype=torch.float64)).item() == 0.0
    torch.testing.assert_close(f.inverse(y), x, atol=1e-9, rtol=1e-12)
    # commutes with max and min
    g = torch.Generator().manual_seed(3)
    a = torch.randn(1000, generator=g, dtype=torch.float64) * 20
    b = torch.randn(1000, generator=g, dtype=torch.float64) * 20
    assert torch.equal(f(torch.maximum(a, b)), torch.maximum(f(a), f(b)))
    assert torch.equal(f(torch.minimum(a, b)), torch.minimum(f(a), f(b)))
    # so it commutes with the whole backup
    c = torch.randn(1000, generator=g, dtype=torch.float64) * 20
    torch.testing.assert_close(
        f(reach_avoid_backup(a, b, c)), reach_avoid_backup(f(a), f(b), f(c))
    )


def test_symlog_hand_values_and_identity():
    f = SymLog(2.0)
    out = f(torch.tensor([2.0, -2.0, 0.0], dtype=torch.float64))
    assert out.tolist() == pytest.approx([2 * math.log(2.0), -2 * math.log(2.0), 0.0])
    assert f.inverse(
        torch.tensor([2 * math.log(2.0)], dtype=torch.float64)
    ).item() == pytest.approx(2.0)
    for s in (0.0, -1.0):
        ident = SymLog(s)
        x = torch.tensor([-3.0, 0.5, 40.0])
        assert torch.equal(ident(x), x) and torch.equal(ident.inverse(x), x)


def test_symlog_scripted_matches_eager():
    f = SymLog(1.5)
    sf = torch.jit.script(f)
    x = torch.linspace(-50, 50, 101)
    torch.testing.assert_close(sf(x), f(x))
    torch.testing.assert_close(sf.inverse(x), f.inverse(x))


class LineWorld(Environment):
    """A 1-D point x' = a (per step) whose target [0.5, 1.5] overlaps its failure set x > 0.8.

    The Dubins goal disks never touch a wall, so this small real environment is what checks
    that a rollout which enters the target while failing counts as a failure.
    """

    name = "line"

    def __init__(self):
        self.state_space = Box((-2.0,), (2.0,), ("x",))
        self.goal_space = Box((0.0,), (0.0,), ("unused",))
        self.action_space = Box((-1.0,), (1.0,), ("v",))
        self.dt = 1.0
        self.horizon = 20

    def step(self, states, actions):
        return states + actions.reshape(-1, 1)

    def target_margin(self, states, goals):
        return (states[:, 0] - 1.0).abs() - 0.5

    def failure_margin(self, states, goals=None):
        return states[:, 0] - 0.8

    def features(self):
        return torch.nn.Identity()

    def margin_module(self):
        return _LineMargins()


class _LineMargins(torch.nn.Module):
    def forward(self, aug: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (aug[:, 0] - 1.0).abs() - 0.5, aug[:, 0] - 0.8


def test_rollout_ground_truth_when_target_and_failure_overlap():
    env = LineWorld()
    forward = lambda aug: torch.full((aug.shape[0],), 0.125)  # noqa: E731
    s0 = torch.tensor([[0.0], [0.9], [-1.0], [1.9]])
    g0 = torch.zeros(4, 1)
    out = rollout_outcomes(env, forward, s0, g0, horizon=6)
    # 0.0 reaches 0.5 at step 4 while x <= 0.8; 0.9 starts in target and failure: failed;
    # -1.0 is still at -0.25 after 6 steps: timeout; 1.9 starts failed.
    assert out.outcome.tolist() == [
        Outcome.REACHED,
        Outcome.FAILED,
        Outcome.TIMED_OUT,
        Outcome.FAILED,
    ]
    assert out.end_step.tolist() == [4, 0, 6, 0]
    traj = rollout_trajectories(env, forward, s0, g0, horizon=6)
    v = trajectory_values(traj.l, traj.h)
    assert (v[0] <= 0).tolist() == out.success.tolist()
