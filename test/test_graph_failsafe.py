"""Fail-safe behaviour of the graph, and parameter validation, with real processes.

Protects the fail-safe rules across processes: a killed bridge stops the car and blocks
approvals, a killed or hung (SIGSTOPped) monitor gives UNAVAILABLE and the graph recovers, no
approval without an executor, and bad parameters refuse to start. Waits are on events, not
fixed times.
"""

import os
import subprocess
import sys

import pytest
from salt_msgs.msg import GoalSuggestion
from test_graph_e2e import SAFE_START, running_graph

pytestmark = pytest.mark.graph


@pytest.fixture
def graph():
    # Real time, 10 Hz, in lockstep (a loaded machine slows the car, never skips its commands);
    # nodes get killed, so their exit codes are not checked.
    with running_graph(60, {"sim_bridge": ["lockstep:=true"]}, check_exit=False) as gc:
        yield gc


def test_lost_state_stops_the_executor_and_blocks_new_approvals(graph):
    g, c = graph
    c.reset(SAFE_START)
    s = c.request("fs-1", 0.0)
    assert s.status == GoalSuggestion.APPROVED
    assert c.spin_until(lambda: c.states and c.states[-1].step >= 3, 10)  # it is driving
    g.kill("sim_bridge")
    out = c.outcome("fs-1", timeout=10)
    assert out.outcome == 4 and "no state" in out.reason  # STOPPED
    # The monitor refuses past the filter's state age (0.5 s) once the state stopped: wait for
    # that event (not a fixed time), then the filter must refuse too.
    assert c.spin_until(lambda: c.values([[0.0]], max_age=0.5) is None, 30)
    s = c.request("fs-2", 0.0)
    assert s.status == GoalSuggestion.UNAVAILABLE and "old" in s.reason
    assert g.alive()["goal_filter"] and g.alive()["policy_executor"]


def test_killed_monitor_gives_unavailable(graph):
    g, c = graph
    g.kill("reach_avoid_monitor")
    s = c.request("fs-3", 0.0)
    assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
    assert "reach_avoid_monitor" in s.reason
    assert g.alive()["goal_filter"]


@pytest.mark.parametrize(
    "node, param, word",
    [
        ("goal_filter", "state_timeout:=-1.0", "state_timeout"),
        ("goal_filter", "search.samples:=0", "search.samples"),
        ("goal_filter", "similarity.measure:=magic", "must be one of"),
        ("goal_filter", "similarity.measure:=sirl", "continuous goals only"),
        ("sim_bridge", "env:=moon", "unknown environment"),
        ("sim_bridge", "initial_state:=[0.0]", "initial_state"),
        ("reach_avoid_monitor", "model_file:=missing.pt", "cannot load the salt monitor's models"),
        ("policy_executor", "state_timeout:=0.0", "out of range Min: 0.001"),
        ("human_interface", "mode:=telepathy", "must be one of"),
    ],
)
def test_bad_parameters_are_refused_with_a_message(node, param, word):
    out = subprocess.run(
        [sys.executable, "-m", f"salt_ros.ros.nodes.{node}", "--ros-args", "-p", param],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out.stderr
    assert "refusing to start" in out.stderr and word in out.stderr, out.stderr
    assert f"[{node}] refusing to start" in out.stderr, out.stderr  # the node says who it is


@pytest.mark.parametrize("node", ["goal_filter", "policy_executor"])
def test_the_signing_nodes_refuse_to_start_without_a_private_secret(node, tmp_path):
    """An explicit secret, or the default one, that others can read (or too short) refuses."""
    loose = tmp_path / "loose.secret"
    loose.write_text("0123456789abcdef0123456789abcdef\n")
    loose.chmod(0o644)
    short = tmp_path / "short.secret"
    short.write_text("abc\n")
    short.chmod(0o600)
    # The per-user default ($ROS_HOME/salt_ros/handover.secret) is checked alike.
    homes = {}
    for name, text, mode in (
        ("loose_home", "0123456789abcdef" * 2, 0o640),
        ("short_home", "x", 0o600),
    ):
        default = tmp_path / name / "salt_ros" / "handover.secret"
        default.parent.mkdir(parents=True)
        default.write_text(text + "\n")
        default.chmod(mode)
        homes[name] = tmp_path / name
    for param, home, word in [
        (f"handover_secret_file:={loose}", None, "accessible to others (mode 644)"),
        (f"handover_secret_file:={short}", None, "holds 3 bytes"),
        (f"handover_secret_file:={tmp_path / 'none'}", None, "cannot read handover secret"),
        (None, homes["loose_home"], "accessible to others (mode 640)"),
        (None, homes["short_home"], "holds 1 bytes"),
    ]:
        extra = ["--ros-args", "-p", param] if param else []
        env = {**os.environ, "ROS_HOME": str(home)} if home else None
        out = subprocess.run(
            [sys.executable, "-m", f"salt_ros.ros.nodes.{node}", *extra],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert out.returncode == 2, out.stderr
        assert "refusing to start" in out.stderr and word in out.stderr, out.stderr
        if home:
            assert str(home / "salt_ros" / "handover.secret") in out.stderr, out.stderr


def test_a_hung_monitor_gives_unavailable_and_recovery_after_it_resumes(graph):
    g, c = graph
    c.reset(SAFE_START)
    g.pause("reach_avoid_monitor")  # alive to discovery, answering nothing
    try:
        s = c.request("fs-5", 0.0, timeout=30)
        assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
        assert "did not answer" in s.reason and "reach_avoid_monitor" in s.reason
        assert not any(o.request_id == "fs-5" for o in c.outcomes)
    finally:
        g.resume("reach_avoid_monitor")
    assert c.spin_until(lambda: c.values([[0.0]]) is not None, 30)
    c.reset(SAFE_START)
    s = c.request("fs-6", 0.0, timeout=30)
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert all(g.alive().values())


def test_no_approval_without_an_executor(graph):
    g, c = graph
    g.kill("policy_executor")
    c.spin_until(lambda: False, 1.0)
    s = c.request("fs-4", 0.0)
    assert s.status == GoalSuggestion.UNAVAILABLE and "policy_executor" in s.reason


def test_a_silent_monitor_costs_one_timeout_per_decision_not_one_per_call():
    """A hung monitor: every request answered UNAVAILABLE, each batch waiting one timeout.

    Before, a batch's prefetch waited one service_timeout and then every request of the batch
    waited its own (a batch of 4: five timeouts); a dead monitor is asked once per batch now.
    """
    import time

    from salt_msgs.msg import GoalRequest

    timeout = 3.0  # s: far above DDS's and a loaded machine's own delays
    over = {"goal_filter": [f"service_timeout:={timeout}"], "sim_bridge": ["lockstep:=true"]}
    with running_graph(90, over, check_exit=False) as (g, c):
        c.reset(SAFE_START)
        assert c.request("st-0", 0.0).status == GoalSuggestion.APPROVED  # all peers seen
        g.pause("reach_avoid_monitor")  # alive to discovery, answering nothing
        try:
            t0 = time.monotonic()
            s = c.request("st-1", 0.0, timeout=4 * timeout)
            alone = time.monotonic() - t0
            assert s.status == GoalSuggestion.UNAVAILABLE and "did not answer" in s.reason
            assert alone < 2 * timeout, alone  # one timeout, not one per monitor call
            ids = [f"st-{k}" for k in range(2, 7)]
            t0 = time.monotonic()
            for rid in ids:  # the first may be decided alone, the rest wait as one batch
                msg = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS)
                msg.header.frame_id = "world"
                msg.position.x = 3.0  # (3, 0): the goal st-0 had
                c.pub.publish(msg)
            assert c.spin_until(lambda: all(c.suggestion(r) for r in ids), 8 * timeout)
            five = time.monotonic() - t0
            for rid in ids:
                s = c.suggestion(rid)
                assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
                assert "reach_avoid_monitor did not answer" in s.reason, s.reason
            print(f"one request {alone:.2f} s, five {five:.2f} s (timeout {timeout} s)")
            # at most two batches of one wait each (old: 1 + (1 + 4) = 6 timeouts)
            assert five < 3 * timeout, five
        finally:
            g.resume("reach_avoid_monitor")
        assert c.spin_until(lambda: c.values([[0.0]]) is not None, 30)
        c.reset(SAFE_START)
        s = c.request("st-7", 0.0, timeout=30)
        assert s.status == GoalSuggestion.APPROVED, s.reason  # asked afresh once it answers


def test_a_watching_executor_stops_a_run_whose_value_rises_above_its_threshold():
    """watch_threshold over DDS: the monitor's value of the running goal stops the run."""
    over = {
        "sim_bridge": ["lockstep:=true", "real_time_factor:=4.0"],
        # below every value the car's approved goals have while they run: the first value stops
        "policy_executor": ["watch_threshold:=-100.0"],
    }
    with running_graph(95, over) as (g, c):
        c.reset(SAFE_START)
        s = c.request("watched", 0.0)
        assert s.status == GoalSuggestion.APPROVED, s.reason
        out = c.outcome("watched", 30)
        assert out.outcome == 4, out.reason  # STOPPED
        assert "(watch_threshold): stopped" in out.reason, out.reason
