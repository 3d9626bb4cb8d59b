"""The Table II baselines as the graph's runtime monitor: real processes, DDS, shipped models.

Protects "a baseline monitor in the graph flags, and the filter then treats the goal as unsafe
with the baseline named in the reason": the monitor node loads the baseline its ``monitor``
parameter names, says which it is in every evaluation and on /salt/monitor, and the filter
judges by the baseline's own flag (an everything-flagging RewardSum approves nothing; an
ensemble that flags nothing approves, and the run is reached).
"""

import threading

import pytest
from salt_msgs.msg import GoalSuggestion, MonitorStatus
from salt_msgs.srv import EvaluateGoals
from test_graph_e2e import SAFE_START, running_graph

from salt_ros.ros import interfaces as names

pytestmark = pytest.mark.graph
# The simulation waits for each command: a loaded machine slows the run, not changes it.
LOCKSTEP = ["real_time_factor:=4.0", "lockstep:=true"]


def evaluate(c, goals):
    req = EvaluateGoals.Request(goals=goals, goal_dim=1, max_state_age=0.5)
    return c.call(c.eval_cli, req)


def test_rewardsum_that_flags_everything_approves_nothing_and_says_why():
    # Returns of the sparse reward lie in [-1, 1]: a threshold of 2 flags every goal.
    monitor = ["monitor:=rewardsum", "rewardsum_threshold:=2.0"]
    with running_graph(50, {"reach_avoid_monitor": monitor, "sim_bridge": LOCKSTEP}) as (g, c):
        c.reset(SAFE_START)
        resp = evaluate(c, [0.0, 1.0])
        assert resp.ok and resp.monitor == "rewardsum", resp.message
        assert all(v > 0 for v in resp.values), list(resp.values)  # 2 - R > 0
        s = c.request("rs-1", 0.0)
        assert s.status == GoalSuggestion.NO_SAFE_GOAL, s.reason
        assert "the rewardsum baseline monitor flagged all" in s.reason, s.reason


def test_an_ensemble_that_flags_nothing_approves_and_monitors_the_run():
    seen: list[MonitorStatus] = []
    lock = threading.Lock()
    monitor = ["monitor:=ensemble", "epsilon:=1.0e9"]
    with running_graph(55, {"reach_avoid_monitor": monitor, "sim_bridge": LOCKSTEP}) as (g, c):

        def on_status(msg):
            with lock:
                seen.append(msg)

        c.node.create_subscription(MonitorStatus, names.MONITOR, on_status, 10)
        c.reset(SAFE_START)
        resp = evaluate(c, [0.0])
        assert resp.ok and resp.monitor == "ensemble", resp.message
        assert resp.values[0] < -1e8  # variance - epsilon
        s = c.request("en-1", 0.0)
        assert s.status == GoalSuggestion.APPROVED, s.reason
        assert s.reason.startswith("not flagged by the ensemble baseline monitor"), s.reason
        out = c.outcome("en-1")
        assert out is not None and out.outcome == 0, out  # REACHED
        with lock:
            mine = [m for m in seen if m.goal.request_id == "en-1"]
        assert mine, "no /salt/monitor status for the run"
        assert all(m.model.startswith("ensemble of 5, epsilon 1e+09") for m in mine)
        assert all(m.safe and m.threshold == 0.0 for m in mine)
