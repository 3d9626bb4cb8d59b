"""Tiny BC and value training runs on real robosuite episodes of the tabletop.

Protects the tabletop's learning stages: exact labels of recorded episodes, the rarl target
(equal to those labels when fed the exact next values at gamma = 1), and the rollout solver's
sign accuracy on held-out episodes, not only output shapes.
"""

import numpy as np
import pytest
import torch

from salt_ros.core.metrics import value_confusion
from salt_ros.core.outcome import Outcome
from salt_ros.envs.tabletop_spec import TabletopTask
from salt_ros.learning.bc import BCConfig, train_bc
from salt_ros.learning.trajectories import TrajectoryBatch, ValidationSet
from salt_ros.learning.value import ValueConfig, rarl_target, train_value
from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, make_actor, run_episode

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def episodes():
    from salt_ros.envs.robosuite_tabletop import TabletopSim

    sim = TabletopSim()
    env = TabletopTask()
    out = []
    for k in range(6):
        task = EpisodeTask(seed=50 + k, goal=k % 3, max_steps=120, record=True, noise_seed=k)
        out.append(run_episode(sim, make_actor(PolicySpec("expert"), {}, k), task, env))
    # Ones that fail: close the gripper at once and rise.
    rise = np.array([0, 0, 1.0, 0, 0, 0, 1.0])
    for seed in (99, 98):
        task = EpisodeTask(seed=seed, goal=seed % 3, max_steps=60, record=True)
        out.append(run_episode(sim, lambda x: rise, task, env))
    sim.close()
    return out  # 0-5 expert (reached), 6-7 rise (failed)


def episode_data(env, results, finals):
    return TrajectoryBatch.from_episodes(env, results, finals)


# The tabletop's settings in params/manip_offline.yaml, at a small size.
TABLETOP = {
    "optimizer": "adam",
    "huber_beta": 0.01,
    "warmup_steps": 0,
    "lr_schedule": "cosine_to_last",
    "eval_every": 10**9,
}


def split(episodes):
    """Train on expert 0-4 and rise 6; hold out expert 5 and rise 7."""
    env = TabletopTask()
    train = episodes[:5] + episodes[6:7]
    held = [episodes[5], episodes[7]]
    return (
        env,
        episode_data(env, train, [r.final_scene for r in train]),
        episode_data(env, held, [r.final_scene for r in held]),
    )


def test_episode_labels_match_outcomes(episodes):
    env = TabletopTask()
    assert [r.outcome for r in episodes[:6]] == [Outcome.REACHED] * 6
    assert [r.outcome for r in episodes[6:]] == [Outcome.FAILED] * 2  # closed on nothing
    data = episode_data(env, episodes, [r.final_scene for r in episodes])
    starts = data.value[data.start]
    assert bool((starts[:6] <= 0).all()) and bool((starts[6:] > 0).all())
    n = sum(r.scenes.shape[0] + 1 for r in episodes)
    assert data.x.shape == (n, 20) and int(data.final.sum()) == 8
    i = int(torch.nonzero(data.start)[1, 0])  # second episode's first row
    assert int(data.next_index[i - 1]) == i - 1  # the previous episode's final row
    assert int(data.next_index[i]) == i + 1


def test_rarl_target_reproduces_the_exact_labels_at_gamma_one(episodes):
    env = TabletopTask()
    data = episode_data(env, episodes, [r.final_scene for r in episodes])
    lm, h = env.margin_module()(data.x)
    exact_next = data.value[data.next_index]
    y = rarl_target(lm, h, data.final, exact_next, 1.0)
    assert torch.allclose(y, data.value, atol=1e-6)
    # Discounted: between the backup and max(l, h), and max(l, h) at the final states.
    y = rarl_target(lm, h, data.final, exact_next, 0.9)
    ref = 0.9 * torch.maximum(h, torch.minimum(lm, exact_next)) + 0.1 * torch.maximum(lm, h)
    assert torch.allclose(y[~data.final], ref[~data.final], atol=1e-6)
    assert torch.equal(y[data.final], torch.maximum(lm, h)[data.final])
    # The future matters: with a hopeless next value, a successful episode's start is unsafe.
    doomed = rarl_target(lm, h, data.final, torch.full_like(exact_next, 5.0), 1.0)
    assert bool((doomed[data.start][:6] > 0).all())


def sign_accuracy(net, data):
    with torch.no_grad():
        return float(((net(data.x) <= 0) == (data.value <= 0)).float().mean())


def test_rollout_solver_is_accurate_on_held_out_episodes(episodes):
    """The sign of V on every state of two unseen episodes (one lifted, one failed).

    Seeds 0-2 give 0.94-0.98 here. The rarl solver is not held to a floor: on the tabletop it is
    weak (shipped F1 0.675; 0.13-0.83 over seeds 0-2 here); its target is checked exactly above.
    """
    env, data, held = split(episodes)
    lm, h = env.margin_module()(held.x)
    no_future = float(((torch.maximum(lm, h) <= 0) == (held.value <= 0)).float().mean())
    network = {"hidden": 64, "layers": 2, "activation": "tanh", "value_scale": 0.0}
    cfg = ValueConfig.from_dict(
        {**TABLETOP, "steps": 1500, "batch_size": 256, "network": {**network, "structured": True}}
    )
    fit = train_value(env, cfg, data, ValidationSet.from_starts(held), progress=False)
    net, val = fit.net, fit.metrics()["validation"]
    acc = sign_accuracy(net, held)
    assert acc >= 0.9 and no_future < 0.2, (acc, no_future, val)
    with torch.no_grad():
        f1 = value_confusion(net(held.x[held.start]), held.value[held.start] <= 0).f1
    assert val["val_f1"] == pytest.approx(f1)


@pytest.mark.parametrize("solver", ["rollout", "rarl"])
def test_value_solvers_train_and_score(episodes, solver):
    env = TabletopTask()
    data = episode_data(env, episodes, [r.final_scene for r in episodes])
    cfg = ValueConfig.from_dict(
        {**TABLETOP, "steps": 30, "batch_size": 64, "gamma_period": 10}
    ).for_solver(solver)
    cfg.network = {"hidden": 32, "layers": 2}
    fit = train_value(env, cfg, data, ValidationSet.from_starts(data), progress=False)
    rates = {"val_tsr", "val_tfr", "val_fsr", "val_ffr", "val_f1"}
    assert set(fit.metrics()["validation"]) >= rates
    # 30 steps, 1 - gamma halving every 10: the last step runs at 1 - 0.1 / 4.
    assert fit.info["final_gamma"] == (pytest.approx(0.975) if solver == "rarl" else None)
    v = fit.net(data.x)
    assert v.shape == (data.x.shape[0],) and bool(torch.isfinite(v).all())
    assert torch.jit.script(fit.net)(data.x[:3]).shape == (3,)
    with pytest.raises(ValueError, match="cannot sample uniform states"):
        train_value(env, cfg.__class__(**{**cfg.__dict__, "warmup_steps": 5}), data, None, False)


def test_bc_keeps_the_checkpoint_with_the_best_evaluation(episodes):
    env = TabletopTask()
    demos = {
        "states": np.concatenate([r.scenes for r in episodes[:6]]),
        "actions": np.concatenate([r.actions for r in episodes[:6]]),
        "goals": np.concatenate(
            [np.full((r.scenes.shape[0], 1), float(r.goal)) for r in episodes[:6]]
        ),
        "traj": np.concatenate(
            [np.full(r.scenes.shape[0], k) for k, r in enumerate(episodes[:6])]
        ),
    }
    scores = iter([0.2, 0.9, 0.5])
    seen = []

    def evaluate(p):
        seen.append({k: v.clone() for k, v in p.state_dict().items()})
        return next(scores)

    cfg = BCConfig(
        epochs=6,
        eval_every=2,
        batch_size=64,
        network={"hidden": 32, "layers": 2, "activation": "relu"},
    )
    policy, rec = train_bc(env, demos, cfg, progress=False, evaluate=evaluate)
    assert [e for e, _ in rec["history"]["eval"]] == [1, 3, 5]
    assert rec["best_epoch"] == 3 and rec["best_evaluation"] == 0.9
    kept = policy.state_dict()
    assert all(torch.equal(kept[k], seen[1][k]) for k in kept)  # the epoch-3 weights
    assert not all(torch.equal(kept[k], seen[2][k]) for k in kept)
    x = env.augment(
        torch.as_tensor(demos["states"][:4], dtype=torch.float32),
        torch.as_tensor(demos["goals"][:4], dtype=torch.float32),
    )
    a = policy(x)
    assert a.shape == (4, 7) and bool((a.abs() <= 1).all())
