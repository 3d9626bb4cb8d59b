"""Fault injection into the real node processes: kill and pause each node, bypass the filter.

Each test injects a fault into a running graph (real processes, real DDS), checks what the
package promises (no APPROVED while a dependency is down, no motion after a refusal, the car
stopped when its state or commands stop, every answer truthful) and then checks recovery. The
timings go to ``artifacts/faults/report.md`` (and ``.json``), one row per fault.

The graph runs in real time without lockstep here: the sim_bridge steps at 10 Hz with a
zero-order hold on the last command, as on a robot, so "the car stopped" is measured.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest
from rclpy.action import ActionClient
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import ActionStamped, GoalRequest, GoalSuggestion
from test_graph_e2e import SAFE_START, Client, running_graph

from salt_ros.core.outcome import Outcome
from salt_ros.ros import interfaces as names
from salt_ros.ros.client import GraphClient

pytestmark = pytest.mark.graph

REPORT: list[dict] = []
STATE_TIMEOUT = 0.5  # s, params/nav_graph.yaml
ACTION_TIMEOUT = 0.35  # s, the sim_bridge's hold of a command


class FaultClient(Client):
    """The test client, also recording every command the executor publishes (with arrival)."""

    def __init__(self):
        super().__init__()
        self.commands: list[tuple[float, list[float]]] = []
        self.node.create_subscription(
            ActionStamped,
            names.ACTION,
            lambda m: self.commands.append((time.monotonic(), list(m.action))),
            100,
        )
        self.state_times: list[tuple[float, list[float]]] = []
        self.node.create_subscription(
            type(self).state_type(),
            names.STATE,
            lambda m: self.state_times.append((time.monotonic(), list(m.state))),
            100,
        )

    @staticmethod
    def state_type():
        from salt_msgs.msg import StateStamped

        return StateStamped

    def moving_commands_since(self, t: float) -> int:
        return sum(1 for at, a in self.commands if at >= t and any(abs(v) > 0 for v in a))

    def last_motion(self) -> float:
        """Arrival time of the last state that differs from the one before it."""
        last = -math.inf
        for (_, a), (t, b) in zip(self.state_times, self.state_times[1:], strict=False):
            if max(abs(x - y) for x, y in zip(a, b, strict=True)) > 1e-6:
                last = t
        return last


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    if not REPORT:
        return
    out = Path("artifacts/faults")
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(REPORT, indent=2))
    keys = sorted({k for r in REPORT for k in r} - {"fault"})
    lines = ["| fault | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for r in REPORT:
        cells = [f"{r[k]:.3f}" if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys]
        lines.append(f"| {r['fault']} | " + " | ".join(cells) + " |")
    (out / "report.md").write_text("\n".join(lines) + "\n")


@pytest.fixture
def graph():
    # Real time, no lockstep: a command is held 0.35 s, then the car stops.
    with running_graph(70, {}, check_exit=False, client=FaultClient) as gc:
        yield gc


def start_execution(c, rid):
    """Approve (3, 0) from the safe start and wait until the car is under way."""
    c.reset(SAFE_START)
    s = c.request(rid, 0.0)
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert c.spin_until(lambda: c.moving_commands_since(0) > 3, 10)
    return s


def recovered(c, rid, within=60.0, since=None):
    """After a fault is gone: the time until a safe goal is approved again (then reached).

    A restarted node needs discovery (seconds with Fast DDS): until then the truthful answer
    is UNAVAILABLE, so requests are repeated every 0.5 s. Discovery goes pair by pair, so a
    restarted monitor can answer the filter before the executor hears its /salt/monitor: the
    first run approved then is stopped by the executor's monitor_timeout (seen once in CI),
    which is the promise at work. Such a run is tried again, twice at most; any other outcome
    fails the test.
    """
    t0 = time.monotonic()
    for attempt in range(3):
        assert c.spin_until(lambda: GraphClient.reset(c, SAFE_START), within), "reset never worked"
        k, s = 0, None
        while time.monotonic() - t0 < within:
            k += 1
            # None: a restarting filter was not listening yet (a volatile topic keeps nothing).
            s = GraphClient.request(c, f"{rid}-{attempt}-{k}", (3.0, 0.0), timeout=5)
            if s is not None and s.status == GoalSuggestion.APPROVED:
                break
            assert s is None or s.status == GoalSuggestion.UNAVAILABLE, s.reason
            c.spin_until(lambda: False, 0.5)
        assert s is not None and s.status == GoalSuggestion.APPROVED, s
        c.approved_at = time.monotonic()
        took = c.approved_at - (t0 if since is None else since)
        out = c.outcome(f"{rid}-{attempt}-{k}", 60)
        if out.outcome == Outcome.REACHED:
            return took
        assert out.outcome == Outcome.STOPPED, out.reason
        assert "no word from the reach_avoid_monitor" in out.reason, out.reason
    raise AssertionError("three runs after the fault were all stopped for a silent monitor")


def test_a_paused_executor_never_runs_the_goal_the_filter_gave_up_on(graph):
    """The issue's first fault: SIGSTOP the executor during the hand-over, then SIGCONT."""
    g, c = graph
    c.reset(SAFE_START)
    g.pause("policy_executor")
    t0 = time.monotonic()
    s = c.request("late-1", 0.0, timeout=20)
    answered = time.monotonic() - t0
    assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
    assert "did not confirm" in s.reason and "nothing executed" in s.reason
    t_resume = time.monotonic()
    g.resume("policy_executor")
    c.spin_until(lambda: False, 3.0)  # time for the late goal to arrive (and be refused)
    assert c.moving_commands_since(t_resume) == 0
    assert not [o for o in c.outcomes if o.request_id == "late-1"]

    # The executor's diagnostics (1 Hz) say so once it has taken the late goal: a message
    # published before that (right after SIGCONT) still reads 0.
    def refused() -> bool:
        ex = c.status("policy_executor")
        return int(ex.get("refused_goals", 0)) >= 1

    assert c.spin_until(refused, 15), c.status("policy_executor")
    ex = c.status("policy_executor")
    assert "deadline" in ex["last_refusal"], ex
    assert abs(c.states[-1].state[0] - SAFE_START[0]) < 1e-6  # the car never moved
    REPORT.append(
        {
            "fault": "SIGSTOP policy_executor during a hand-over",
            "answer_s": answered,
            "moving_commands_after": 0,
            "recovery_s": recovered(c, "late-2"),
        }
    )


def test_goals_that_bypass_the_filter_are_refused(graph):
    """A direct action goal (unsigned, forged or replayed) never moves the car."""
    g, c = graph
    c.reset([-1.604, 0.639, 5.718])  # the Fig. 3 start: (3, 2) drives into the wall
    client = ActionClient(c.node, ExecuteGoal, names.EXECUTE_GOAL)
    assert client.wait_for_server(10)
    goal = GoalRequest(request_id="bypass", kind=GoalRequest.CONTINUOUS)
    goal.header.frame_id = "world"
    goal.position.x, goal.position.y = 3.0, 2.0
    t0 = time.monotonic()
    for token in ("", "0" * 64, "forged"):
        fut = client.send_goal_async(ExecuteGoal.Goal(goal=goal, token=token))
        assert c.spin_until(lambda fut=fut: fut.done(), 10)
        assert not fut.result().accepted
    c.spin_until(lambda: False, 1.0)
    assert c.moving_commands_since(t0) == 0
    assert c.spin_until(
        lambda: int(c.status("policy_executor").get("refused_goals", 0)) >= 3,
        5,
    )
    assert "not signed" in c.status("policy_executor")["last_refusal"]
    client.destroy()
    REPORT.append({"fault": "3 unsigned or forged goals sent to the executor", "moved": False})


def stopped_for_a_silent_monitor(c, rid: str, t_fault: float, row: dict) -> None:
    """The run ``rid`` was STOPPED for want of the monitor's values (monitor_timeout 1 s).

    On a starved 2-core machine a state gap may stop it first: stopped all the same.
    """
    out = c.outcome(rid, 10)
    assert out.outcome == Outcome.STOPPED, out.reason
    assert "reach_avoid_monitor" in out.reason or "no state" in out.reason, out.reason
    row["stopped_after_s"] = time.monotonic() - t_fault
    row["stop_reason"] = out.reason
    assert row["stopped_after_s"] < 1.0 + 2.0


def nothing_answers(c, rid: str, row: dict) -> None:
    """A request ``rid`` gets no answer (a dead or paused filter approves nothing)."""
    c.pub.publish(GoalRequest(request_id=rid, kind=0))
    c.spin_until(lambda: False, 1.0)
    assert c.suggestion(rid) is None
    row["request_while_down"] = "no answer"


def answered_once(c, rid: str) -> None:
    """The request ``rid``, queued while its filter was paused, is answered once on resume."""
    assert c.spin_until(lambda: c.suggestion(rid) is not None, 20)
    assert sum(s.request_id == rid for s in c.suggestions) == 1


@pytest.mark.parametrize("how", ["kill", "pause"])
@pytest.mark.parametrize(
    "node", ["sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"]
)
def test_a_node_down_during_execution_and_idle(graph, node, how):
    """Fault a node mid-execution: the promise holds while it is down, and all recovers."""
    g, c = graph
    start_execution(c, f"{node}-{how}-run")
    t_fault = time.monotonic()
    (g.kill if how == "kill" else g.pause)(node)
    row: dict = {"fault": f"{'SIGKILL' if how == 'kill' else 'SIGSTOP'} {node} mid-execution"}
    if node == "sim_bridge":
        # No state: the executor stops the run (STOPPED) and commands zero.
        out = c.outcome(f"{node}-{how}-run", 10)
        assert out.outcome == Outcome.STOPPED and "no state" in out.reason
        row["stopped_after_s"] = time.monotonic() - t_fault
        assert row["stopped_after_s"] < STATE_TIMEOUT + 2.0
    elif node == "policy_executor":
        # No commands: the bridge drops the held command and the car stops.
        c.spin_until(lambda: False, 2.0)
        row["car_stopped_after_s"] = c.last_motion() - t_fault
        assert row["car_stopped_after_s"] < ACTION_TIMEOUT + 1.0, row
    elif node == "reach_avoid_monitor":
        # The runtime monitor fell silent: the executor stops the run.
        stopped_for_a_silent_monitor(c, f"{node}-{how}-run", t_fault, row)
    else:
        # The running, already checked goal goes on; no new goal can be approved.
        c.spin_until(lambda: False, 0.5)
    if node != "goal_filter":
        s = c.request(f"{node}-{how}-ask", 0.0, timeout=20)
        assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
        row["request_while_down"] = "UNAVAILABLE"
    else:
        # A dead or paused filter answers nothing, and so approves nothing.
        nothing_answers(c, f"{node}-{how}-ask", row)
    t_back = time.monotonic()
    if how == "kill":
        g.start(node)
    else:
        g.resume(node)
    if node == "goal_filter" and how == "pause":
        # Requests queued while it was paused are answered on resume, once each.
        answered_once(c, f"{node}-{how}-ask")
    # Recovery: the time from the restart (or SIGCONT) to the next approval.
    row["recovery_s"] = recovered(c, f"{node}-{how}-back", since=t_back)
    if not (node == "policy_executor" and how == "kill"):  # a killed executor's run is gone
        assert c.outcome(f"{node}-{how}-run", 60) is not None  # reported, preempted or not
    assert all(g.alive().values()), g.alive()
    REPORT.append(row)


@pytest.mark.parametrize("how", ["kill", "pause"])
def test_the_composed_filter_and_monitor_down_during_execution(how):
    """filter_with_monitor faulted mid-execution: both nodes go; the executor stops the run.

    What composing changes against the two processes above: no request is answered while the
    process is down (as with goal_filter alone), and the run stops for want of the monitor's
    values (as with reach_avoid_monitor alone).
    """
    name = "filter_with_monitor"
    with running_graph(70, {}, check_exit=False, client=FaultClient, compose=True) as (g, c):
        assert name in g.procs and "goal_filter" not in g.procs
        start_execution(c, f"{name}-{how}-run")
        t_fault = time.monotonic()
        (g.kill if how == "kill" else g.pause)(name)
        row: dict = {"fault": f"{'SIGKILL' if how == 'kill' else 'SIGSTOP'} {name} mid-execution"}
        stopped_for_a_silent_monitor(c, f"{name}-{how}-run", t_fault, row)
        nothing_answers(c, f"{name}-{how}-ask", row)
        t_back = time.monotonic()
        (g.start if how == "kill" else g.resume)(name)
        if how == "pause":  # what waited is answered on resume, once, and truthfully
            answered_once(c, f"{name}-{how}-ask")
        row["recovery_s"] = recovered(c, f"{name}-{how}-back", since=t_back)
        assert all(g.alive().values()), g.alive()
        REPORT.append(row)


def test_an_over_episode_gets_a_clear_answer_not_an_approval():
    """After the episode ends, requests are refused with the reason; a reset brings it back."""
    with running_graph(
        70, {"sim_bridge": ["episode_steps:=15"]}, check_exit=False, client=FaultClient
    ) as (g, c):
        c.reset(SAFE_START)
        s = c.request("ep-1", 0.0)
        assert s.status == GoalSuggestion.APPROVED, s.reason
        out = c.outcome("ep-1", 30)
        assert out.outcome == Outcome.TIMED_OUT, out.reason
        t0 = time.monotonic()
        s = c.request("ep-2", 0.0)
        assert s.status == GoalSuggestion.UNAVAILABLE and "episode is over" in s.reason, s.reason
        answer = time.monotonic() - t0
        c.reset(SAFE_START)
        assert c.request("ep-3", 0.0).status == GoalSuggestion.APPROVED
        REPORT.append({"fault": "request after the episode ended", "answer_s": answer})
