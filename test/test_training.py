"""Tiny behaviour-cloning and value-learning runs: they must learn the obvious things.

Protects the learners: BC fits a rule and keeps its best checkpoint; both value solvers learn
the signs in walls and at goals, and carry the goal's value back to near-goal states outside
the target (a target of max(l, h) alone fails here).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from salt_ros.learning.bc import BCConfig, load_demonstrations, train_bc
from salt_ros.learning.networks import ValueNet
from salt_ros.learning.value import (
    ValueConfig,
    gamma_at,
    lr_at,
    rollout_source,
    train_value,
    value_filename,
)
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
    "rollout": {"trajectories": 2000, "steps": 600},
    # The replay buffer of the navigation config: 50-step rollouts, every transition kept.
    "rarl": {
        "trajectories": 400,
        "length": 50,
        "truncate": False,
        "start_fraction": 0.0,
        "steps": 300,
        "gamma_period": 100,
        "lr_schedule": "step",
    },
}


def fit_value(env, policy, cfg, solver):
    """Train ``solver`` on rollouts of ``policy``, as the value command does for navigation."""
    c = cfg.for_solver(solver)
    return train_value(env, c, rollout_source(env, policy, c, progress=False), progress=False)


def test_exact_values_on_probe_states(env):
    # What the learned sign is compared with: V >= h > 0 in walls and V <= max(l, h) < 0 at goals.
    s, g = env.split(WALLS)
    assert bool((env.failure_margin(s, g) >= 0.5 - 1e-6).all())
    s, g = env.split(GOAL_CENTRES)
    assert bool((torch.maximum(env.target_margin(s, g), env.failure_margin(s, g)) <= -0.25).all())


def test_value_rollout_solver_learns_signs(env, pursuit):
    cfg = ValueConfig.from_dict({**VALUE_SMALL, "warmup_steps": 200})
    fit = fit_value(env, pursuit, cfg, "rollout")
    net, info = fit.net, fit.info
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
    rarl = {**VALUE_SMALL["rarl"], "steps": 1000, "gamma_period": 250}
    cfg = ValueConfig.from_dict({**VALUE_SMALL, "rarl": rarl, "warmup_steps": 1000})
    fit = fit_value(env, pursuit, cfg, "rarl")
    net, info = fit.net, fit.info
    assert info["solver"] == "rarl"
    assert info["optimizer_steps"] == 1000 + 1000
    assert info["labelled_states"] == 400 * 51 and info["trajectories"] == 400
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
    with pytest.raises(ValueError, match="unknown value solver"):
        ValueConfig().for_solver("td3")
    with pytest.raises(TypeError):
        ValueConfig.from_dict({"solver": "rollout", "learning_rate": 1e-3})
    with pytest.raises(TypeError, match=r"value.rarl: unknown key\(s\) \['iterations'\]"):
        ValueConfig.from_dict({"rarl": {"iterations": 10}})
    with pytest.raises(ValueError, match="unknown value lr_schedule"):
        ValueConfig.from_dict({"rollout": {"lr_schedule": "linear"}})
    cfg = ValueConfig.from_dict(
        {"steps": 7, "network": {"hidden": 8, "layers": 2}, "rarl": {"network": {"layers": 4}}}
    )
    rarl = cfg.for_solver("rarl")
    assert rarl.solver == "rarl" and rarl.steps == 7
    assert rarl.network == {"hidden": 8, "layers": 4}  # merged over the shared network
    assert cfg.for_solver("rollout").network == {"hidden": 8, "layers": 2}
    assert value_filename("rollout", "rollout") == "value.pt"
    assert value_filename("rollout", "rarl") == "value_rollout.pt"
    assert value_filename("rarl", "rollout") == "value_rarl.pt"


def test_value_schedules():
    cfg = ValueConfig(lr=1e-3, min_lr=1e-5, steps=100, gamma_period=10, lr_decay=0.5)
    assert lr_at(0, cfg) == pytest.approx(1e-3)
    assert lr_at(50, cfg) == pytest.approx(0.5 * (1e-3 + 1e-5))
    assert lr_at(99, cfg) > 1e-5  # cosine over steps: the last update is above min_lr
    last = ValueConfig(**{**cfg.__dict__, "lr_schedule": "cosine_to_last"})
    assert lr_at(99, last) == pytest.approx(1e-5)
    step = ValueConfig(**{**cfg.__dict__, "lr_schedule": "step"})
    assert [lr_at(i, step) for i in (0, 9, 10, 25)] == pytest.approx([1e-3, 1e-3, 5e-4, 2.5e-4])
    assert [gamma_at(i, cfg) for i in (0, 9, 10, 20)] == pytest.approx([0.9, 0.9, 0.95, 0.975])
    assert gamma_at(10**6, cfg) == cfg.gamma_max


def test_rollout_batches_keep_trajectories_up_to_their_outcome(env, pursuit):
    from salt_ros.learning.trajectories import TrajectoryBatch

    gen = torch.Generator().manual_seed(0)
    s0, g0 = env.sample_states(50, gen), env.sample_goals(50, gen)
    traj = rollout_trajectories(env, pursuit, s0, g0, horizon=60)
    full = TrajectoryBatch.from_rollouts(traj, truncate=False)
    assert len(full) == 61 * 50 and int(full.final.sum()) == 50
    assert torch.equal(full.pool, ~full.final)
    i = 3 * 50 + 7  # step 3 of trajectory 7 -> step 4
    assert int(full.next_index[i]) == i + 50 and int(full.trajectory[i]) == 7
    cut = TrajectoryBatch.from_rollouts(traj, truncate=True)
    assert torch.equal(cut.pool, ~cut.start) and int(cut.start.sum()) == 50
    # Every kept row is at or before its outcome: only the last kept one may have ended.
    ended = (cut.h > 0) | (cut.l <= 0)
    assert not bool((ended & ~cut.final).any())
    # Labels along a kept trajectory follow the undiscounted backup exactly.
    nxt = cut.value[cut.next_index]
    back = torch.maximum(cut.h, torch.minimum(cut.l, nxt))
    assert torch.allclose(cut.value[~cut.final], back[~cut.final])


def test_bc_single_trajectory_is_rejected_clearly(env, rule_demos):
    one = {k: v[rule_demos["traj"] == 0] for k, v in rule_demos.items()}
    with pytest.raises(ValueError):
        train_bc(env, one, BCConfig.from_dict({**BC_SMALL, "epochs": 2}), progress=False)


def test_the_uniform_variant_is_the_rollout_solver_with_its_own_keys_over_it():
    cfg = ValueConfig.from_dict(
        {
            "steps": 7,
            "rollout": {"steps": 40, "focus_model": "value_uniform.pt", "focus_trajectories": 9},
            "uniform": {"steps": 20, "focus_trajectories": 0},
        }
    )
    u = cfg.for_uniform()
    assert (u.solver, u.steps, u.focus_trajectories, u.focus_model) == (
        "rollout",
        20,
        0,
        "value_uniform.pt",
    )
    assert cfg.for_solver("rollout").steps == 40
    with pytest.raises(TypeError, match=r"value.uniform: unknown key"):
        ValueConfig.from_dict({"uniform": {"stepz": 1}})


def test_focus_starts_are_where_the_earlier_value_is_unsure():
    from pathlib import Path

    from salt_ros.learning.value import focus_starts
    from salt_ros.safety.monitor import LearnedValueMonitor
    from salt_ros.tasks import get_task

    task = get_task("nav")
    env = task.make_env()
    cfg = ValueConfig(
        focus_model="value.pt", focus_pool=4000, focus_band=0.05, focus_trajectories=50
    )
    s, g = focus_starts(env, cfg, torch.Generator().manual_seed(0), Path(task.model_dir))
    assert s.shape == (50, 3) and g.shape == (50, 1)
    v = LearnedValueMonitor.from_folder(env).values(s, g)
    assert bool((v.abs() < 0.05).all())
    # an absolute path is taken as it is; a pool with fewer unsure pairs gives fewer
    wide = dataclasses.replace(cfg, focus_model=str(Path(task.model_dir) / "value.pt"))
    s2, _ = focus_starts(env, wide, torch.Generator().manual_seed(0), None)
    assert torch.equal(s, s2)
    few = dataclasses.replace(cfg, focus_pool=200, focus_trajectories=10_000)
    s3, _ = focus_starts(env, few, torch.Generator().manual_seed(0), Path(task.model_dir))
    assert 0 < s3.shape[0] < 200
