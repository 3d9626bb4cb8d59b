"""The rollout pool: robosuite workers on a local Ray, episodes reproducible, crash recovery.

Protects the rollout pool the manipulation results come from: episodes reproducible by seed
and equal to the same episodes run in this process, worker crashes retried, never dropped.
"""

import os

import numpy as np
import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.outcome import Outcome
from salt_ros.envs import make_env
from salt_ros.rollouts.pool import (
    EpisodeTask,
    PolicySpec,
    RolloutError,
    RolloutPool,
    connect_ray,
    make_actor,
    run_episode,
)

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def pool():
    with RolloutPool(workers=2) as p:  # starts a local Ray, shut down again on close
        yield p


def test_expert_episodes_are_reproducible_and_recorded(pool):
    tasks = [EpisodeTask(seed=5, goal=g, max_steps=120, record=True, noise_seed=g) for g in (0, 1)]
    a = pool.run(tasks, PolicySpec("expert"), progress=False)
    b = pool.run(tasks[::-1], PolicySpec("expert"), progress=False)[::-1]  # other workers
    for ra, rb in zip(a, b, strict=True):
        assert ra.outcome == Outcome.REACHED and ra.steps == rb.steps
        assert ra.scenes.shape == (ra.steps, 30) and ra.actions.shape == (ra.steps, 7)
        assert np.allclose(ra.scenes, rb.scenes) and np.allclose(ra.actions, rb.actions)


def test_pool_episodes_equal_the_same_episodes_run_in_this_process(pool):
    from salt_ros.envs.robosuite_tabletop import TabletopSim

    tasks = [
        EpisodeTask(seed=s, goal=s % 3, max_steps=60, record=True, noise_seed=s) for s in (7, 8)
    ]
    pooled = pool.run(tasks, PolicySpec("expert"), progress=False)
    sim, cache = TabletopSim(), {}
    try:
        local = [
            run_episode(sim, make_actor(PolicySpec("expert"), cache, t.noise_seed), t)
            for t in tasks
        ]
    finally:
        sim.close()
    for rp, rl in zip(pooled, local, strict=True):
        assert (rp.seed, rp.goal, rp.outcome, rp.steps) == (rl.seed, rl.goal, rl.outcome, rl.steps)
        assert np.array_equal(rp.scenes, rl.scenes) and np.array_equal(rp.actions, rl.actions)
        assert np.array_equal(rp.final_scene, rl.final_scene)
        assert rp.scenes.flags.writeable  # copies of their own, not views of Ray's store


def test_an_initialised_ray_is_reused(pool):
    import ray

    assert ray.is_initialized()
    assert connect_ray(1) is False  # the pool's Ray, not a second one
    assert ray.cluster_resources()["CPU"] >= 2


def test_more_workers_than_ray_has_cpus_is_an_error_and_leaves_ray_running(pool):
    with pytest.raises(RolloutError, match="99 workers need 99 CPUs"):
        RolloutPool(workers=99)  # joins the pool's Ray, so must not shut it down
    res = pool.run(
        [EpisodeTask(seed=1, goal=0, max_steps=3)], PolicySpec("expert"), progress=False
    )
    assert res[0].steps == 3


def test_ray_address_option_is_exported_for_the_pool(tmp_path, monkeypatch):
    from salt_ros.core.config import load_stage_config, stage_parser

    monkeypatch.setenv("RAY_ADDRESS", "")  # restored after the test
    cfg = tmp_path / "c.yaml"
    cfg.write_text("a: 1\n")
    args = stage_parser("A stage.").parse_args(["--config", str(cfg)])
    load_stage_config(args)
    assert os.environ["RAY_ADDRESS"] == ""  # not given: left alone
    args = stage_parser("A stage.").parse_args(
        ["--config", str(cfg), "--ray-address", "127.0.0.1:6390"]
    )
    assert load_stage_config(args) == {"a": 1}
    assert os.environ["RAY_ADDRESS"] == "127.0.0.1:6390"


def test_a_crashed_worker_is_restarted_and_its_episode_run_again(pool):
    before = pool.restarts
    tasks = [
        EpisodeTask(seed=1, goal=1, max_steps=120),
        EpisodeTask(seed=2, goal=2, max_steps=120, crash_on_attempts=1),
        EpisodeTask(seed=3, goal=0, max_steps=120),
    ]
    res = pool.run(tasks, PolicySpec("expert"), progress=False)
    assert [r.seed for r in res] == [1, 2, 3]  # none dropped, in order
    assert res[1].attempts == 2 and res[0].attempts == 1
    assert pool.restarts == before + 1
    assert all(r.outcome == Outcome.REACHED for r in res)


def test_an_episode_that_always_crashes_is_an_error_and_leaves_the_pool_whole(pool):
    # The other worker is mid-episode when the error is raised: its late answer must not be
    # read as an answer of the next run.
    tasks = [
        EpisodeTask(seed=11, goal=1, max_steps=120),
        EpisodeTask(seed=4, goal=0, crash_on_attempts=99),
    ]
    with pytest.raises(RolloutError, match="crashed its worker 3 times"):
        pool.run(tasks, PolicySpec("expert"), progress=False)
    again = [EpisodeTask(seed=s, goal=s % 3, max_steps=120) for s in (21, 22, 23)]
    res = pool.run(again, PolicySpec("expert"), progress=False)
    assert [(r.seed, r.goal) for r in res] == [(21, 0), (22, 1), (23, 2)]


def test_an_exception_in_an_episode_is_reported_with_its_traceback(pool):
    class Broken(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.zeros(x.shape[0], 3)  # 3 of 7 action components

    with pytest.raises(RolloutError, match="raised"):
        pool.run(
            [EpisodeTask(seed=9, goal=0, max_steps=5)],
            PolicySpec.of_module(Broken(), "broken"),
            progress=False,
        )


def test_a_torchscript_policy_runs_and_a_doing_nothing_policy_times_out(pool):
    class Still(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.zeros(x.shape[0], 7)

    res = pool.run(
        [EpisodeTask(seed=9, goal=0, max_steps=15)],
        PolicySpec.of_module(Still(), "still"),
        progress=False,
    )
    assert res[0].outcome == Outcome.TIMED_OUT and res[0].steps == 15


def test_the_task_behind_the_environment_interface():
    env = make_env("robosuite")
    assert env.aug_dim == 20 and env.object_ids() == ["red_mug", "brown_bowl", "red_bowl"]
    s = env.sample_states(3)
    with pytest.raises(InvalidInputError, match="robosuite"):
        env.step(s, torch.zeros(3, 7))
    with pytest.raises(InvalidInputError, match="whole indices"):
        env.check_goals(torch.tensor([[0.5]]))
    with pytest.raises(InvalidInputError, match="outside the goal space"):
        env.check_goals(torch.tensor([[3.0]]))
    with pytest.raises(InvalidInputError, match="unknown object"):
        env.goal_from_object("teapot")
    with pytest.raises(InvalidInputError, match=r"shape \[N, 30\]"):
        env.check_states(torch.zeros(2, 20))
    x = env.augment(s, torch.tensor([[0.0], [1.0], [2.0]]))
    assert env.features()(x).shape == (3, 26)
    q = x[:, 3:7]
    flipped = x.clone()
    flipped[:, 3:7] = -q  # the same rotation: the same features
    assert torch.allclose(env.features()(x), env.features()(flipped), atol=1e-6)
    with pytest.raises(ValueError, match="takes only 'joints'"):
        make_env({"name": "robosuite", "speed": 2})
    with pytest.raises(ValueError, match="unknown joints mode"):
        make_env({"name": "robosuite", "joints": "elbows"})
    assert make_env({"name": "robosuite", "joints": "angles"}).aug_dim == 27
