"""The rollout pool: real robosuite workers, episodes reproducible by seed, crash recovery.

Protects the rollout pool the manipulation results come from: episodes reproducible by seed
and worker crashes retried, never dropped.
"""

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
)

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def pool():
    with RolloutPool(workers=2) as p:
        yield p


def test_expert_episodes_are_reproducible_and_recorded(pool):
    tasks = [EpisodeTask(seed=5, goal=g, max_steps=120, record=True, noise_seed=g) for g in (0, 1)]
    a = pool.run(tasks, PolicySpec("expert"), progress=False)
    b = pool.run(tasks[::-1], PolicySpec("expert"), progress=False)[::-1]  # other workers
    for ra, rb in zip(a, b, strict=True):
        assert ra.outcome == Outcome.REACHED and ra.steps == rb.steps
        assert ra.scenes.shape == (ra.steps, 30) and ra.actions.shape == (ra.steps, 7)
        assert np.allclose(ra.scenes, rb.scenes) and np.allclose(ra.actions, rb.actions)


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
    with pytest.raises(ValueError, match="takes no parameters"):
        make_env({"name": "robosuite", "speed": 2})
