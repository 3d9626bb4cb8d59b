"""The executor's state machine without ROS: every stop, every outcome, and its commands.

Protects the runtime promise on the robot side: the policy commands only while a goal runs and
its state is fresh; a stale state, a cancel, a failure, a timeout or a bad state ends the run
with the safe zero command; a newer goal preempts the running one; each run finishes once.
The clock is injected, so no test depends on the machine's speed.
"""

import math

import pytest
import torch

from salt_ros.core.outcome import Outcome
from salt_ros.safety.executor import ExecutionMachine

GOAL = torch.tensor([0.0])  # (3, 0)
FREE = torch.tensor([-3.0, 0.0, math.pi / 2])  # heading east, in free space
AT_GOAL = torch.tensor([3.0, 0.1, 0.0])  # l < 0, h < 0
IN_WALL = torch.tensor([0.0, 2.5, 0.0])  # inside the upper block of the centre wall


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Policy:
    """A constant turn rate, recording its inputs."""

    def __init__(self, rate=0.7):
        self.rate, self.inputs = rate, []

    def __call__(self, aug):
        self.inputs.append(aug.clone())
        return torch.full((aug.shape[0], 1), self.rate)


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def machine(env, clock):
    return ExecutionMachine(env, Policy(), state_timeout=0.5, clock=clock)


def finished_list():
    done = []
    return done, done.append


def test_idle_machine_commands_nothing(machine):
    cmd = machine.on_state(FREE, 0, False)
    assert cmd.action is None and cmd.finished is None
    assert machine.watchdog().action is None
    assert machine.policy.inputs == []


def test_a_fresh_state_commands_the_policy_action_for_that_state_and_goal(machine, env):
    run = machine.start(GOAL, "r1")
    cmd = machine.on_state(FREE, 0, False)
    assert cmd.finished is None and not cmd.is_stop
    assert torch.equal(cmd.action, torch.tensor([0.7]))
    fed = machine.policy.inputs[-1]
    assert torch.allclose(fed, env.augment(FREE.reshape(1, -1), GOAL.reshape(1, -1)))
    assert run.steps == 1 and run.last_state == pytest.approx(FREE.tolist())
    assert not run.done


def test_reaching_the_target_finishes_reached_without_a_stop(machine):
    done, cb = finished_list()
    run = machine.start(GOAL, "r1", on_finish=cb)
    machine.on_state(FREE, 0, False)
    cmd = machine.on_state(AT_GOAL, 7, False)
    assert cmd.finished is run and run.outcome == Outcome.REACHED
    assert "step 7" in run.reason
    assert cmd.action is None  # reached: no command needed
    assert done == [run] and machine.run is None
    assert run.steps == 1  # no action was commanded at the goal


def test_entering_the_failure_set_stops_with_failed(machine):
    done, cb = finished_list()
    run = machine.start(GOAL, "r1", on_finish=cb)
    cmd = machine.on_state(IN_WALL, 30, False)
    assert run.outcome == Outcome.FAILED and "step 30" in run.reason
    assert cmd.is_stop and cmd.finished is run and done == [run]


def test_failure_takes_precedence_over_the_target(env, clock):
    # A state in a wall and within the goal's radius counts as a failure (h > 0 first).
    m = ExecutionMachine(env, Policy(), 0.5, clock)
    run = m.start(GOAL, "r1")
    s = torch.tensor([4.9, 0.0, 0.0])  # in the right border wall
    assert float(env.failure_margin(s.reshape(1, -1))[0]) > 0
    m.on_state(s, 3, False)
    assert run.outcome == Outcome.FAILED


@pytest.mark.parametrize("step, done", [(400, False), (401, False), (12, True)])
def test_end_of_episode_times_out_with_a_stop(machine, step, done):
    run = machine.start(GOAL, "r1")
    cmd = machine.on_state(FREE, step, done)
    assert run.outcome == Outcome.TIMED_OUT and f"step {step}" in run.reason
    assert cmd.is_stop and cmd.finished is run


def test_the_step_before_the_horizon_still_commands(machine):
    run = machine.start(GOAL, "r1")
    cmd = machine.on_state(FREE, 399, False)
    assert not run.done and not cmd.is_stop and cmd.action is not None


def test_a_stale_state_stops_the_run_with_the_zero_command(machine, clock):
    done, cb = finished_list()
    run = machine.start(GOAL, "r1", on_finish=cb)
    machine.on_state(FREE, 0, False)
    clock.t += 0.5
    assert machine.watchdog().action is None  # exactly the timeout: still fresh
    assert not run.done
    clock.t += 0.01
    cmd = machine.watchdog()
    assert run.outcome == Outcome.STOPPED and "no state for 0.51 s" in run.reason
    assert cmd.is_stop and torch.equal(cmd.action, torch.zeros(1))
    assert done == [run] and machine.run is None
    assert machine.watchdog().action is None  # stopped once


def test_no_state_at_all_after_the_start_also_stops(machine, clock):
    run = machine.start(GOAL, "r1")
    clock.t += 0.6
    assert machine.watchdog().is_stop and run.outcome == Outcome.STOPPED


def test_each_state_rearms_the_watchdog(machine, clock):
    run = machine.start(GOAL, "r1")
    for k in range(5):
        clock.t += 0.4
        machine.on_state(FREE, k, False)
        assert machine.watchdog().action is None
    assert not run.done


def test_a_new_goal_preempts_the_running_one(machine):
    done, cb = finished_list()
    first = machine.start(GOAL, "r1", on_finish=cb)
    machine.on_state(FREE, 0, False)
    second = machine.start(torch.tensor([1.0]), "r2", on_finish=cb)
    assert first.outcome == Outcome.PREEMPTED and "'r2'" in first.reason
    assert done == [first] and machine.run is second
    cmd = machine.on_state(FREE, 1, False)
    assert cmd.action is not None and cmd.finished is None
    assert float(machine.policy.inputs[-1][0, -1]) == 1.0  # the new goal drives


def test_cancel_stops_only_the_run_it_names(machine):
    a, b = object(), object()
    run = machine.start(GOAL, "r1", tag=a)
    assert machine.cancel(b).action is None and not run.done
    cmd = machine.cancel(a)
    assert run.outcome == Outcome.PREEMPTED and run.reason == "cancelled"
    assert cmd.is_stop and cmd.finished is run
    assert machine.cancel(a).action is None  # once
    assert machine.on_state(FREE, 1, False).action is None  # idle now


@pytest.mark.parametrize("state", [torch.tensor([float("nan"), 0.0, 0.0]), torch.zeros(4)])
def test_a_bad_state_stops_the_run(machine, state):
    run = machine.start(GOAL, "r1")
    cmd = machine.on_state(state, 0, False)
    assert run.outcome == Outcome.STOPPED and "bad state" in run.reason
    assert cmd.is_stop


def test_a_non_finite_action_is_never_commanded(env, clock):
    m = ExecutionMachine(env, Policy(rate=float("nan")), 0.5, clock)
    run = m.start(GOAL, "r1")
    cmd = m.on_state(FREE, 0, False)
    assert cmd.is_stop and run.outcome == Outcome.STOPPED and "non-finite" in run.reason


def test_each_run_finishes_exactly_once(machine, clock):
    done, cb = finished_list()
    run = machine.start(GOAL, "r1", on_finish=cb, tag="t")
    machine.on_state(IN_WALL, 1, False)  # FAILED
    clock.t += 5
    machine.watchdog()
    machine.cancel("t")
    machine.on_state(AT_GOAL, 2, False)
    assert done == [run] and run.outcome == Outcome.FAILED


def test_a_zero_or_negative_timeout_is_refused(env):
    with pytest.raises(ValueError, match="state_timeout"):
        ExecutionMachine(env, Policy(), 0.0)


def test_commands_follow_the_closed_loop_to_the_goal(env, clock, pursuit):
    """The machine, fed the simulator's next state each step, reaches a reachable goal."""
    m = ExecutionMachine(env, pursuit, 0.5, clock)
    run = m.start(GOAL, "r1")
    s, step = FREE.clone(), 0
    while not run.done and step < 500:
        cmd = m.on_state(s, step, False)
        if cmd.action is not None and not run.done:
            s = env.step(s.reshape(1, -1), cmd.action.reshape(1, -1))[0]
        step += 1
        clock.t += 0.1
    assert run.outcome == Outcome.REACHED and run.steps > 10


def test_the_run_keeps_its_request_id(machine):
    assert machine.start(GOAL, "keep-me").request_id == "keep-me"


def test_a_run_finished_elsewhere_is_not_finished_again(machine):
    # Callbacks may race (a cancel and a state at once): the second finisher must do nothing.
    done, cb = finished_list()
    run = machine.start(GOAL, "r1", on_finish=cb)
    assert machine._end(run, Outcome.PREEMPTED, "cancelled").finished is run
    again = machine._end(run, Outcome.STOPPED, "late")
    assert again.action is None and again.finished is None
    assert done == [run] and run.outcome == Outcome.PREEMPTED and run.reason == "cancelled"


def test_a_non_finite_action_is_named(env, clock):
    m = ExecutionMachine(env, Policy(rate=float("inf")), 0.5, clock)
    run = m.start(GOAL, "r1")
    m.on_state(FREE, 0, False)
    assert run.reason == "the policy returned a non-finite action"


def test_a_seven_dimensional_action_is_commanded_whole(clock):
    import numpy as np

    from salt_ros.envs.tabletop_spec import TabletopTask
    from salt_ros.tasks import get_task

    env = TabletopTask()
    with np.load(get_task("manip").model_dir / "demos.npz") as d:
        state = torch.as_tensor(d["states"][0], dtype=torch.float32)
        goal = torch.as_tensor(d["goals"][0], dtype=torch.float32)

    def policy(aug):
        return torch.arange(7, dtype=torch.float32).reshape(1, 7) / 10

    m = ExecutionMachine(env, policy, 0.5, clock)
    run = m.start(goal, "lift")
    cmd = m.on_state(state, 0, False)
    assert not run.done and cmd.action.shape == (7,)
    assert torch.equal(cmd.action, torch.arange(7, dtype=torch.float32) / 10)
    assert m.zero().shape == (7,)


def test_a_two_dimensional_goal_is_run_whole(plane, clock):
    """A plugin task's goal (g_x, g_y): the run keeps both, the policy and the margins see both."""
    inputs = []

    def policy(aug):
        inputs.append(aug.clone())
        return torch.tensor([[0.5, -0.25]])

    m = ExecutionMachine(plane, policy, 0.5, clock)
    run = m.start(torch.tensor([1.0, -0.5]), "g2")
    assert run.goal.tolist() == [1.0, -0.5]
    cmd = m.on_state(torch.tensor([0.0, 0.0]), 0, False)
    assert inputs[0].tolist() == [[0.0, 0.0, 1.0, -0.5]]
    assert cmd.action.tolist() == [0.5, -0.25] and not run.done
    # within 0.2 m of (1, -0.5), but 0.5 m from (1, 0): only the goal's own g_y makes it reached
    m.on_state(torch.tensor([1.0, -0.4]), 1, False)
    assert run.outcome == Outcome.REACHED


# ---------------------------------------------------------------- admission of handed-over goals

NOW = 5_000_000_000  # ns on the graph's clock
STAMP = 4_900_000_000  # ns: the state the filter checked the goal against


def admit(machine, rid="r", deadline=NOW + 10**9, stamp=STAMP, now=NOW, token=True):
    return machine.admit(rid, deadline, stamp, now, token)


def test_a_goal_is_admitted_only_with_a_fresh_state(machine, clock):
    assert admit(machine) == "no state received yet"
    machine.on_state(FREE, 3, False, STAMP)
    assert admit(machine) is None
    clock.t += 0.5
    assert admit(machine) is None  # at the timeout exactly
    clock.t += 0.01
    assert admit(machine) == "no state for 0.51 s"


def test_unsigned_late_and_replayed_goals_are_refused(machine):
    machine.on_state(FREE, 3, False, STAMP)
    assert "not signed by the goal_filter" in admit(machine, token=False)
    assert admit(machine, deadline=NOW) is None  # at the deadline exactly
    assert "0.000 s after its hand-over deadline" in admit(machine, deadline=NOW - 1)
    assert "0.250 s after" in admit(machine, deadline=NOW - 250_000_000)
    machine.start(GOAL, "r")
    assert "was executed before" in admit(machine, rid="r")
    assert admit(machine, rid="r2") is None


def test_before_any_reset_a_state_stamped_zero_admits(machine):
    """A bridge without a clock stamps every state 0: no reset has been seen, nothing refused."""
    machine.on_state(FREE, 3, False, 0)
    assert admit(machine, stamp=0) is None


def test_a_goal_checked_against_an_old_state_is_refused(machine):
    machine.on_state(FREE, 3, False, STAMP + 500_000_000)
    assert admit(machine) is None  # 0.5 s between the checked and the latest state
    machine.on_state(FREE, 4, False, STAMP + 500_000_001)
    assert "checked against a state 0.500 s older" in admit(machine)


def test_a_goal_checked_before_a_reset_is_refused(machine):
    """The step count going back is a reset: a goal judged at an earlier state is refused."""
    machine.on_state(FREE, 40, False, STAMP)
    machine.on_state(FREE, 41, False, STAMP + 1)
    assert admit(machine, stamp=STAMP) is None  # no reset: an older state within the limit
    machine.on_state(FREE, 0, False, STAMP + 2)  # reset
    assert admit(machine, stamp=STAMP + 1) == (
        "checked against a state from before the robot was reset"
    )
    assert admit(machine, stamp=STAMP + 2) is None  # judged at the reset state
    machine.on_state(FREE, 1, False, STAMP + 3)
    assert admit(machine, stamp=STAMP + 2) is None  # steps go on: no new reset
    machine.on_state(FREE, 1, False, STAMP + 4)
    assert admit(machine, stamp=STAMP + 3) is None  # an idle robot repeats its step


def test_a_held_goal_admitted_before_a_reset_is_refused_at_its_release(machine):
    """check_state, made again at a held goal's release, sees a reset since its admission."""
    machine.on_state(FREE, 40, False, STAMP)
    assert admit(machine, stamp=STAMP) is None  # admitted, held
    assert machine.check_state("r", STAMP) is None  # released at once: still fine
    machine.on_state(FREE, 0, False, STAMP + 1)  # reset before the release
    assert machine.check_state("r", STAMP) == (
        "checked against a state from before the robot was reset"
    )
    machine.start(GOAL, "r2")
    assert "was executed before" in machine.check_state("r2", STAMP + 1)


def test_no_goal_is_admitted_once_the_episode_is_over(machine, env):
    machine.on_state(FREE, 7, True, STAMP)
    assert "episode is over (step 7)" in admit(machine)
    machine.on_state(FREE, env.horizon, False, STAMP)
    assert f"episode is over (step {env.horizon})" in admit(machine)
    machine.on_state(FREE, 0, False, STAMP)  # after a reset
    assert admit(machine) is None


def test_a_refused_goal_does_not_preempt_the_running_one(machine):
    machine.on_state(FREE, 3, False, STAMP)
    run = machine.start(GOAL, "first")
    assert admit(machine, rid="late", deadline=NOW - 1) is not None
    assert machine.run is run and not run.done


def test_a_stalled_executor_does_not_resume_its_run(machine, clock):
    """The next state after a gap longer than state_timeout stops the run (no watchdog ran)."""
    done, on_finish = finished_list()
    machine.start(GOAL, "g", on_finish)
    assert machine.on_state(FREE, 1, False).action is not None
    clock.t += 0.51  # the process was paused: its watchdog never fired
    cmd = machine.on_state(FREE, 2, False)
    assert cmd.is_stop and cmd.finished is not None
    assert done[0].outcome == Outcome.STOPPED and "no state for 0.51 s" in done[0].reason


def test_a_run_whose_monitor_falls_silent_stops(env, clock):
    m = ExecutionMachine(env, Policy(), 0.5, clock, monitor_timeout=1.0)
    done, on_finish = finished_list()
    m.start(GOAL, "g", on_finish)
    for _ in range(4):  # states keep coming, the monitor speaks for this run
        clock.t += 0.3
        m.on_monitor("g")
        assert m.on_state(FREE, 1, False).action is not None and m.watchdog().action is None
    m.on_monitor("another run")  # says nothing about this one
    for step in (2, 3):
        clock.t += 0.3
        m.on_state(FREE, step, False)
        assert m.watchdog().action is None  # 0.3, then 0.6 s of silence
    clock.t += 0.41
    m.on_state(FREE, 4, False)
    cmd = m.watchdog()
    assert cmd.is_stop and done[0].outcome == Outcome.STOPPED
    assert "no word from the reach_avoid_monitor for 1.01 s" in done[0].reason


def test_the_monitor_heartbeat_is_off_at_zero_and_never_negative(env, clock):
    m = ExecutionMachine(env, Policy(), 0.5, clock)  # monitor_timeout 0: off
    m.start(GOAL, "g")
    for _ in range(10):
        clock.t += 0.3
        assert m.on_state(FREE, 1, False).action is not None and m.watchdog().action is None
    with pytest.raises(ValueError, match="monitor_timeout"):
        ExecutionMachine(env, Policy(), 0.5, clock, monitor_timeout=-1.0)


def test_refusal_reasons_give_exact_seconds(machine):
    machine.on_state(FREE, 3, False, STAMP + 10**15)
    assert admit(machine, token=False) == (
        "not signed by the goal_filter (token missing or wrong): send goals to it"
    )
    late = admit(machine, deadline=NOW - 10**15)  # 10^6 s: nanoseconds to seconds exactly
    assert late == "arrived 1000000.000 s after its hand-over deadline (the filter gave up)"
    assert admit(machine, stamp=STAMP) == (
        "checked against a state 1000000.000 s older than the latest"
    )


def test_state_age_is_infinite_before_the_first_state_then_counts_from_its_arrival(machine, clock):
    assert machine.state_age() == math.inf
    machine.on_state(FREE, 0, False)
    assert machine.latest.stamp_ns == 0  # an unstamped state
    machine.on_state(FREE, 0, False, STAMP)
    assert machine.state_age() == 0.0 and machine.latest.stamp_ns == STAMP
    clock.t += 0.25
    assert machine.state_age() == 0.25


def test_the_replay_memory_keeps_the_latest_10000_ids(machine):
    machine.on_state(FREE, 3, False, STAMP)
    for k in range(10_001):
        machine.start(GOAL, f"id{k}")
    assert admit(machine, rid="id0") is None  # the oldest was forgotten
    for k in (1, 5000, 10_000):  # the 10,000 latest are remembered, the newest included
        assert "was executed before" in admit(machine, rid=f"id{k}")


def test_a_gap_of_exactly_the_timeout_does_not_stop_a_run(machine, clock):
    done, on_finish = finished_list()
    machine.start(GOAL, "g", on_finish)
    assert machine.on_state(FREE, 1, False).action is not None
    clock.t += 0.5  # exactly state_timeout
    assert machine.on_state(FREE, 2, False).action is not None and not done


def test_a_monitor_silent_exactly_for_its_timeout_does_not_stop_a_run(env, clock):
    m = ExecutionMachine(env, Policy(), 0.5, clock, monitor_timeout=1.0)
    m.on_monitor("nobody")  # no run: nothing to do, no error
    done, on_finish = finished_list()
    m.start(GOAL, "g", on_finish)
    for _ in range(2):
        clock.t += 0.5
        m.on_state(FREE, 1, False)
    assert m.watchdog().action is None and not done  # silent for exactly 1.0 s
    clock.t += 0.25
    m.on_state(FREE, 2, False)
    assert m.watchdog().is_stop and "no word from the reach_avoid_monitor" in done[0].reason


def test_a_run_whose_value_rises_above_the_watch_threshold_stops(env, clock):
    m = ExecutionMachine(env, Policy(), 0.5, clock, watch_threshold=0.02)
    done, on_finish = finished_list()
    m.start(GOAL, "g", on_finish)
    assert m.on_state(FREE, 1, False).action is not None
    assert m.on_monitor("g", 0.02).action is None  # at the threshold: still safe
    assert m.on_monitor("g", float("nan")).action is None  # no number, no verdict
    assert m.on_monitor("another run", 5.0).action is None  # says nothing about this one
    assert not done
    cmd = m.on_monitor("g", 0.0201)
    assert cmd.is_stop and done[0].outcome == Outcome.STOPPED
    assert "rose to V = +0.0201 > +0.0200 (watch_threshold)" in done[0].reason
    assert m.on_monitor("g", 1.0).action is None  # finished once


def test_without_a_watch_threshold_no_value_stops_a_run(env, clock):
    m = ExecutionMachine(env, Policy(), 0.5, clock)  # NaN: off
    m.start(GOAL, "g")
    assert m.on_monitor("g", 1e6).action is None and m.run is not None
    with pytest.raises(ValueError, match="finite or NaN"):
        ExecutionMachine(env, Policy(), 0.5, clock, watch_threshold=float("inf"))
