"""Tiny BC and value training runs on real robosuite episodes of the tabletop."""

import numpy as np
import pytest
import torch

from salt_ros.envs.tabletop_spec import TabletopTask
from salt_ros.evaluation.sim_pool import REACHED, EpisodeTask, PolicySpec, make_actor, run_episode
from salt_ros.learning.bc import BCConfig, train_bc
from salt_ros.learning.tabletop_value import TabletopValueConfig, episode_data, train_value


@pytest.fixture(scope="module")
def episodes():
    from salt_ros.envs.robosuite_tabletop import TabletopSim

    sim = TabletopSim()
    env = TabletopTask()
    out = []
    for k in range(6):
        task = EpisodeTask(seed=50 + k, goal=k % 3, max_steps=120, record=True, noise_seed=k)
        out.append(run_episode(sim, make_actor(PolicySpec("expert"), {}, k), task, env))
    # One that fails: close the gripper at once and rise.
    rise = np.array([0, 0, 1.0, 0, 0, 0, 1.0])
    task = EpisodeTask(seed=99, goal=0, max_steps=60, record=True)
    out.append(run_episode(sim, lambda x: rise, task, env))
    sim.close()
    return out


def test_episode_labels_match_outcomes(episodes):
    env = TabletopTask()
    assert [r.outcome for r in episodes[:6]] == [REACHED] * 6
    assert episodes[6].outcome == -1  # FAILED: closed on nothing, 0.1 m away
    data = episode_data(env, episodes, [r.final_scene for r in episodes])
    starts = data.value[data.start]
    assert bool((starts[:6] <= 0).all()) and float(starts[6]) > 0
    n = sum(r.scenes.shape[0] + 1 for r in episodes)
    assert data.x.shape == (n, 20) and int(data.final.sum()) == 7
    i = int(torch.nonzero(data.start)[1, 0])  # second episode's first row
    assert int(data.next_index[i - 1]) == i - 1  # the previous episode's final row
    assert int(data.next_index[i]) == i + 1


@pytest.mark.parametrize("solver", ["rollout", "rarl"])
def test_value_solvers_train_and_score(episodes, solver):
    env = TabletopTask()
    data = episode_data(env, episodes, [r.final_scene for r in episodes])
    cfg = TabletopValueConfig(
        steps=30, batch_size=64, gamma_every=10, network={"hidden": 32, "layers": 2}
    )
    net, rec = train_value(solver, data, data, cfg, env, progress=False)
    assert set(rec["held_out"]) >= {"tsr", "tfr", "fsr", "ffr", "f1"}
    v = net(data.x)
    assert v.shape == (data.x.shape[0],) and bool(torch.isfinite(v).all())
    assert torch.jit.script(net)(data.x[:3]).shape == (3,)
    with pytest.raises(ValueError, match="unknown solver"):
        train_value("magic", data, data, cfg, env, progress=False)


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
