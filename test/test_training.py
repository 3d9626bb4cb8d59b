"""Tiny behaviour-cloning and value-learning runs: they must learn the obvious things.

Protects the learners: BC fits a rule and keeps its best checkpoint; both value solvers learn
the signs in walls and at goals, and carry the goal's value back to near-goal states outside
the target (a target of max(l, h) alone fails here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from salt_ros.learning.bc import BCConfig, load_demonstrations, train_bc
from salt_ros.learning.networks import ValueNet
from salt_ros.learning.value import ValueConfig, train_value, value_filename
from salt_ros.rollouts.batched import rollout_outcomes, rollout_trajectories

# ---------------------------------------------------------------- behaviour cloning


@pytest.fixture(scope="module")
def rule_demos(env, pursuit):
    """Synthetic demonstrations of a simple rule (turn towards the goal), 20 x 30 steps."""
    g = torch.Generator().manual_seed(0)
    n, t = 20, 30
    s0, g0 = env.sample_free_states(n, g), env.sample_goals(n, g)
    traj = rollout_trajectories(env, pursuit, s0, g0, horizon=t)
    states = traj.states[:-1].transpose(0, 1).reshape(-1, 3)
    goals = g0.repeat_interleave(t, 0)
    actions = pursuit(torch.cat([states, goals], dim=1))
    return {
        "states": states.numpy(),
        "actions": actions.numpy(),
        "goals": goals.numpy(),
        "traj": np.repeat(np.arange(n), t),
    }


BC_SMALL = {
    "epochs": 30,
    "patience": 100,
    "batch_size": 32,
    "network": {"hidden": 64, "layers": 2},
}


def _check_record(rec, demos, cfg):
    hist = rec["history"]
    assert rec["epochs_run"] == len(hist["val_loss"]) == len(hist["train_loss"]) == cfg.epochs
    assert rec["best_val_mse"] == min(hist["val_loss"])
    assert rec["best_epoch"] == int(np.argmin(hist["val_loss"]))
    n_traj = len(np.unique(demos["traj"]))
    assert rec["val_trajectories"] == max(1, round(cfg.val_fraction * n_traj))
    assert rec["train_trajectories"] + rec["val_trajectories"] == n_traj
    assert rec["train_samples"] + rec["val_samples"] == demos["states"].shape[0]


def test_bc_learns_a_simple_rule(env, rule_demos):
    cfg = BCConfig.from_dict(BC_SMALL)
    policy, rec = train_bc(env, rule_demos, cfg, progress=False)
    _check_record(rec, rule_demos, cfg)
    first = rec["history"]["val_loss"][0]
    assert rec["best_val_mse"] < 0.5 * first
    # The returned policy is the best checkpoint: its held-out MSE is best_val_mse.
    ids = np.unique(rule_demos["traj"])
    np.random.default_rng(cfg.seed).shuffle(ids)
    val = np.isin(rule_demos["traj"], ids[: rec["val_trajectories"]])
    x = torch.as_tensor(np.concatenate([rule_demos["states"], rule_demos["goals"]], 1)[val])
    y = torch.as_tensor(rule_demos["actions"][val]).reshape(-1, 1)
    with torch.no_grad():
        mse = float(torch.nn.functional.mse_loss(policy.raw(x), y))
    assert mse == pytest.approx(rec["best_val_mse"], rel=1e-5)
    assert not policy.training


def test_bc_on_expert_demos_improves_held_out_mse(env, expert_demos):
    demos, _ = expert_demos
    cfg = BCConfig.from_dict(BC_SMALL)
    _, rec = train_bc(env, demos, cfg, progress=False)
    _check_record(rec, demos, cfg)
    assert rec["best_val_mse"] < rec["history"]["val_loss"][0]


def test_bc_early_stopping(env, rule_demos):
    cfg = BCConfig.from_dict({**BC_SMALL, "epochs": 200, "patience": 3, "lr": 0.3})
    _, rec = train_bc(env, rule_demos, cfg, progress=False)
    assert rec["epochs_run"] == rec["best_epoch"] + 1 + 3 < 200


def test_load_demonstrations(tmp_path, rule_demos):
    p = tmp_path / "demos.npz"
    np.savez_compressed(p, **rule_demos)
    d = load_demonstrations(p)
    assert set(d) == set(rule_demos)
    np.testing.assert_array_equal(d["actions"], rule_demos["actions"])
    with pytest.raises(FileNotFoundError):
        load_demonstrations(tmp_path / "none.npz")
    q = tmp_path / "bad.npz"
    np.savez(q, states=rule_demos["states"])
    with pytest.raises(ValueError, match="lacks arrays"):
        load_demonstrations(q)


# ---------------------------------------------------------------- value learning

WALLS = torch.tensor(
    [
        [0.0, 2.0, 0.0, 0.0],  # inside the upper middle block (h = 0.5)
        [0.0, -3.0, 1.0, 1.0],  # inside the lower block (h = 0.5)
        [0.0, 3.0, 3.0, -2.0],
    ]
)
GOAL_CENTRES = torch.tensor(
    [
        [3.0, 0.0, 0.0, 0.0],  # at the goal: l = -0.25, h = -1.5, so V <= -0.25
        [3.0, 2.0, 1.0, 2.0],
        [3.0, -2.0, 2.0, -2.0],
    ]
)

VALUE_SMALL = {
    "seed": 0,
    "lr": 3e-3,
    "batch_size": 256,
    "network": {"hidden": 64, "layers": 3, "value_scale": 1.0},
    "eval_every": 10**9,
    "rollout": {"starts": 2000, "steps": 600},
    "rarl": {"iterations": 300, "gamma_period": 100, "buffer_size": 20000},
}


def test_exact_values_on_probe_states(env):
    # What the learned sign is compared with: V >= h > 0 in walls and V <= max(l, h) < 0 at goals.
    s, g = env.split(WALLS)
    assert bool((env.failure_margin(s, g) >= 0.5 - 1e-6).all())
    s, g = env.split(GOAL_CENTRES)
    assert bool((torch.maximum(env.target_margin(s, g), env.failure_margin(s, g)) <= -0.25).all())


def test_value_rollout_solver_learns_signs(env, pursuit):
    cfg = ValueConfig.from_dict({**VALUE_SMALL, "solver": "rollout", "warmup_steps": 200})
    net, info = train_value(env, pursuit, cfg, progress=False)
    assert isinstance(net, ValueNet) and not net.training
    assert info["solver"] == "rollout"
    assert info["optimizer_steps"] == 200 + 600
    assert info["labelled_states"] > 2000
    s, g = near_goal_probes(env, pursuit)
    with torch.no_grad():
        assert bool((net(WALLS) > 0).all()), net(WALLS)
        assert bool((net(GOAL_CENTRES) <= 0).all()), net(GOAL_CENTRES)
        assert float((net(torch.cat([s, g], 1)) <= 0).float().mean()) >= 0.9


def near_goal_probes(env, pursuit, n=200):
    """States 0.7-1.3 m west of their goal, facing it: outside the target (l > 0), yet reached.

    Only bootstrapping through V(s+) makes their value negative: a fit of max(l, h) alone (the
    warm-up, or a solver whose target ignores the future) leaves all of them positive.
    """
    gen = torch.Generator().manual_seed(3)
    gy = torch.rand(n, generator=gen) * 4 - 2
    ang = math.pi / 2 + torch.rand(n, generator=gen) * math.pi
    r = 0.7 + 0.6 * torch.rand(n, generator=gen)
    x, y = 3 + r * torch.cos(ang), gy + r * torch.sin(ang)
    phi = torch.remainder(torch.atan2(3 - x, gy - y), 2 * math.pi)
    s, g = torch.stack([x, y, phi], 1), gy.reshape(-1, 1)
    return s, g


def test_near_goal_probes_succeed_outside_the_target(env, pursuit):
    s, g = near_goal_probes(env, pursuit)
    lm, h = env.target_margin(s, g), env.failure_margin(s, g)
    assert bool((torch.maximum(lm, h) > 0.2).all())
    assert bool(rollout_outcomes(env, pursuit, s, g).success.all())


def test_value_rarl_solver_learns_signs(env, pursuit):
    rarl = {"iterations": 1000, "gamma_period": 250, "buffer_size": 20000}
    cfg = ValueConfig.from_dict(
        {**VALUE_SMALL, "rarl": rarl, "solver": "rarl", "warmup_steps": 1000}
    )
    net, info = train_value(env, pursuit, cfg, progress=False)
    assert info["solver"] == "rarl"
    assert info["optimizer_steps"] == 1000 + 1000
    assert info["buffer_transitions"] == 20000
    assert info["final_gamma"] == pytest.approx(1 - 0.1 * 0.5**3)
    s, g = near_goal_probes(env, pursuit)
    with torch.no_grad():
        assert bool((net(WALLS) > 0).all()), net(WALLS)
        assert bool((net(GOAL_CENTRES) <= 0).all()), net(GOAL_CENTRES)
        # The backup carried the goal's value back to states that reach it (99 % here).
        assert float((net(torch.cat([s, g], 1)) <= 0).float().mean()) >= 0.9


def test_value_config_validation():
    with pytest.raises(ValueError, match="unknown value solver"):
        ValueConfig.from_dict({"solver": "td3"})
    with pytest.raises(TypeError):
        ValueConfig.from_dict({"solver": "rollout", "learning_rate": 1e-3})
    assert ValueConfig.from_dict({"solver": "rarl"}).solver == "rarl"
    assert value_filename("rollout", "rollout") == "value.pt"
    assert value_filename("rarl", "rollout") == "value_rarl.pt"


def test_bc_single_trajectory_is_rejected_clearly(env, rule_demos):
    one = {k: v[rule_demos["traj"] == 0] for k, v in rule_demos.items()}
    with pytest.raises(ValueError):
        train_bc(env, one, BCConfig.from_dict({**BC_SMALL, "epochs": 2}), progress=False)
