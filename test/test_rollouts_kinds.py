"""The Rollouts protocol: a task's kind of rollouts, asked by the stages instead of its name.

Protects the one way the offline stages tell the two kinds apart: ``dispatch`` calls the way
that belongs to the task's kind (and only that one), a stage that leaves a kind out fails at
once, a task declared with the old text flag is refused with the reason, and the batched kind
computes exactly what the rollout functions compute.
"""

import pytest
import torch

from salt_ros.envs import make_env
from salt_ros.rollouts.batched import rollout_outcomes, rollout_trajectories
from salt_ros.rollouts.kinds import BATCHED, POOL, BatchedRollouts, PoolRollouts, Rollouts
from salt_ros.tasks import MANIP, NAV, TASKS, Task


def test_each_kind_calls_its_own_way_of_a_stage_with_itself():
    calls = []

    def way(tag):
        return lambda rollouts: calls.append((tag, rollouts)) or tag

    assert BATCHED.dispatch(batched=way("b"), pool=way("p")) == "b"
    assert POOL.dispatch(batched=way("b"), pool=way("p")) == "p"
    assert calls == [("b", BATCHED), ("p", POOL)]


def test_a_stage_that_leaves_a_kind_out_fails_on_every_task():
    for kind in (BATCHED, POOL):
        with pytest.raises(TypeError):
            kind.dispatch(batched=lambda r: None)
        with pytest.raises(TypeError):
            kind.dispatch(pool=lambda r: None)


def test_the_built_in_tasks_declare_their_kind_and_a_text_flag_is_refused():
    assert NAV.rollouts is BATCHED and MANIP.rollouts is POOL
    assert all(isinstance(t.rollouts, Rollouts) for t in TASKS.values())
    assert isinstance(BatchedRollouts(), Rollouts) and isinstance(PoolRollouts(), Rollouts)
    fields = {k: getattr(NAV, k) for k in NAV.__dataclass_fields__}
    with pytest.raises(TypeError, match="rollouts is 'batched'.*BATCHED or POOL"):
        Task(**{**fields, "rollouts": "batched"})


def test_the_batched_kind_computes_what_the_rollout_functions_compute():
    env = make_env("dubins")
    gen = torch.Generator().manual_seed(3)
    s, g = env.sample_free_states(64, gen), env.sample_goals(64, gen)

    def policy(aug):  # a hand policy: turn by the sign of the goal's x
        return torch.sign(aug[:, -1:] - aug[:, :1]).clamp(-1, 1)

    a = BATCHED.outcomes(env, policy, s, g, horizon=50)
    b = rollout_outcomes(env, policy, s, g, horizon=50)
    assert torch.equal(a.outcome, b.outcome) and torch.equal(a.end_step, b.end_step)
    ta = BATCHED.trajectories(env, policy, s, g, horizon=20)
    tb = rollout_trajectories(env, policy, s, g, horizon=20)
    assert torch.equal(ta.states, tb.states)
