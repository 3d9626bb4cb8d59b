"""salt_ros.safety.goal_values: the rules of one evaluation, shared by the monitor's service and
a goal_filter in its process (filter_with_monitor). ROS-free, on the shipped navigation value."""

import math

import pytest
import torch

from salt_ros.envs import make_env
from salt_ros.safety.goal_filter import EvaluatorUnavailableError
from salt_ros.safety.goal_values import GoalValues, StateSample, state_age
from salt_ros.safety.monitor import load_monitor

S = 1_000_000_000  # ns per s


@pytest.fixture(scope="module")
def values():
    env = make_env("dubins")
    mon = load_monitor("salt", env)
    return env, mon, GoalValues(mon, mon.operating_point())


def sample(stamp_ns, done=False, step=3):
    return StateSample(torch.tensor([-3.0, 0.0, 1.5707963]), stamp_ns, step, done)


def test_no_state_yet_is_refused(values):
    env, mon, gv = values
    fresh = GoalValues(mon, mon.operating_point())
    with pytest.raises(EvaluatorUnavailableError, match="no state received yet"):
        fresh.evaluate(torch.zeros(1, 1), 10 * S, 0.5)


def test_values_are_the_monitors_at_the_newest_state_with_its_age(values):
    env, mon, gv = values
    gv.observe(sample(5 * S))
    gv.observe(sample(10 * S))  # the newest one counts
    goals = torch.tensor([[0.0], [2.0]])
    ev = gv.evaluate(goals, 10 * S + 200_000_000, 0.5)
    assert ev.state_stamp_ns == 10 * S and ev.state_age == pytest.approx(0.2)
    assert torch.equal(ev.values, mon.values_at(torch.tensor([-3.0, 0.0, 1.5707963]), goals))
    op = mon.operating_point()
    assert (ev.approve_threshold, ev.suggest_threshold, ev.operating_point) == (
        op.approve,
        op.suggest,
        op.text,
    )
    assert ev.monitor == "salt" and ev.baseline is False
    ev.values[0] = 1.0  # the caller's own copy (the network's output is an inference tensor)


@pytest.mark.parametrize(
    ("now_ns", "why"),
    [
        (10 * S + 600_000_000, "state is 0.600 s old (limit 0.5 s)"),
        (10 * S - 600_000_000, "state stamp is 0.600 s in the future: clocks not synchronised"),
    ],
)
def test_a_state_outside_the_age_limit_is_refused_with_the_reason(values, now_ns, why):
    env, mon, gv = values
    gv.observe(sample(10 * S))
    with pytest.raises(EvaluatorUnavailableError) as exc:
        gv.evaluate(torch.zeros(1, 1), now_ns, 0.5)
    assert str(exc.value) == why


def test_an_unstamped_state_is_infinitely_old_and_a_finished_episode_is_refused(values):
    env, mon, gv = values
    assert state_age(5, 0) == math.inf
    gv.observe(sample(0))
    with pytest.raises(EvaluatorUnavailableError, match="state is inf s old"):
        gv.evaluate(torch.zeros(1, 1), 10 * S, 0.5)
    gv.observe(sample(10 * S, done=True, step=120))
    with pytest.raises(EvaluatorUnavailableError, match=r"episode is over \(step 120\)"):
        gv.evaluate(torch.zeros(1, 1), 10 * S, 0.5)


def test_bad_goals_are_refused_with_the_monitors_reason(values):
    env, mon, gv = values
    gv.observe(sample(10 * S))
    for goals in (torch.zeros(1, 2), torch.tensor([[math.nan]])):
        with pytest.raises(EvaluatorUnavailableError):
            gv.evaluate(goals, 10 * S, 0.5)
