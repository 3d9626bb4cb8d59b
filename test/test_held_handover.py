"""The held hand-over between real processes: admitted, but still until the filter releases it.

filter_with_monitor hands the goal it was asked for over held while it computes that goal's value,
and releases it once the approval is published (docs/graph.md#held-hand-over). These tests send
held goals and releases to the executor themselves, signed with the graph's secret or not, and
watch the commands it publishes; the last one watches filter_with_monitor do it.
"""

import time
import uuid

import pytest
from rclpy.action import ActionClient
from rclpy.time import Time
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import GoalRelease, GoalRequest, GoalSuggestion, StateStamped
from test_faults import FaultClient
from test_graph_e2e import OOD_START, SAFE_START, running_graph

from salt_ros.core.outcome import Outcome
from salt_ros.ros import interfaces as names
from salt_ros.safety.handover import Release, Ticket, load_secret, sign

pytestmark = pytest.mark.graph


class HeldClient(FaultClient):
    """The fault client, also keeping the newest state's stamp and an action client."""

    def __init__(self):
        super().__init__()
        self.stamp_ns = 0
        self.node.create_subscription(
            StateStamped,
            names.STATE,
            lambda m: setattr(self, "stamp_ns", Time.from_msg(m.header.stamp).nanoseconds),
            10,
        )
        self.action = ActionClient(self.node, ExecuteGoal, names.EXECUTE_GOAL)
        self.release_pub = self.node.create_publisher(
            GoalRelease, names.RELEASE_GOAL, names.RELEASES
        )


@pytest.fixture(scope="module")
def graph():
    # Real time; the executor's state_timeout at 10 s lets a test release a goal seconds after
    # the state it was checked at (the filter releases within milliseconds), as the refusals
    # it waits for are counted in /diagnostics once a second.
    over = {"policy_executor": ["state_timeout:=10.0"]}
    with running_graph(130, over, client=HeldClient, compose=True) as (g, c):
        assert c.action.wait_for_server(10)
        c.spin_until(lambda: c.release_pub.get_subscription_count() > 0, 10)
        yield g, c, load_secret(g.secret)


def send_held(c, secret, rid, y, deadline_s=1.0):
    """Send (3, y) held, signed and checked at the newest state; returns the goal handle."""
    goal = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS)
    goal.header.frame_id = "world"
    goal.position.x, goal.position.y = 3.0, float(y)
    assert c.spin_until(lambda: c.stamp_ns > 0, 5)
    deadline = c.node.get_clock().now().nanoseconds + int(deadline_s * 1e9)
    ticket = Ticket(rid, int(goal.kind), (3.0, float(y), 0.0), "", deadline, c.stamp_ns, True)
    fut = c.action.send_goal_async(
        ExecuteGoal.Goal(
            goal=goal,
            approved_value=float("nan"),
            deadline=Time(nanoseconds=deadline).to_msg(),
            state_stamp=Time(nanoseconds=c.stamp_ns).to_msg(),
            token=sign(secret, ticket),
            hold=True,
        )
    )
    assert c.spin_until(fut.done, 10)
    handle = fut.result()
    assert handle.accepted, c.status("policy_executor").get("last_refusal")
    return handle


def release(c, secret, handle, rid, token=None):
    """Publish a release of ``handle`` (signed with ``secret`` unless ``token`` is given)."""
    gid = bytes(handle.goal_id.uuid)
    msg = GoalRelease(goal_id=list(gid), request_id=rid, approved_value=-0.5)
    msg.token = sign(secret, Release(gid, rid, -0.5)) if token is None else token
    c.release_pub.publish(msg)


def refusals(c) -> int:
    return int(c.status("policy_executor").get("refused_goals", 0))


def wait_refusal(c, n: int) -> str:
    """The executor's last refusal once it has counted ``n``."""
    assert c.spin_until(lambda: refusals(c) >= n, 5), refusals(c)
    return c.status("policy_executor")["last_refusal"]


def outcome_now(c, rid: str):
    """The outcome published for ``rid`` so far, or None."""
    return next((o for o in c.outcomes if o.request_id == rid), None)


def new_id(tag: str) -> str:
    return f"{tag}-{uuid.uuid4().hex[:6]}"


def test_a_held_goal_moves_nothing_until_a_signed_release_and_runs_once(graph):
    g, c, secret = graph
    c.reset(SAFE_START)
    c.spin_until(lambda: False, 0.3)
    t0 = time.monotonic()
    before = refusals(c)
    rid = new_id("held")
    h = send_held(c, secret, rid, 0.0, deadline_s=6.0)
    c.spin_until(lambda: False, 0.4)
    assert c.moving_commands_since(t0) == 0, "a held goal moved the car"
    release(c, secret, h, rid, token="0" * 64)  # forged
    assert "release not signed" in wait_refusal(c, before + 1)
    release(c, secret, h, "another-request")  # signed, but naming another request
    assert "release of no held goal" in wait_refusal(c, before + 2)
    assert c.moving_commands_since(t0) == 0
    t1 = time.monotonic()
    release(c, secret, h, rid)
    assert c.spin_until(lambda: c.moving_commands_since(t1) > 0, 5), "released, not run"
    release(c, secret, h, rid)  # the same release again
    assert "release of no held goal" in wait_refusal(c, before + 3)
    assert c.outcome(rid).outcome == Outcome.REACHED


def test_a_held_goal_never_released_is_dropped_with_a_stopped_outcome(graph):
    g, c, secret = graph
    c.reset(SAFE_START)
    c.spin_until(lambda: False, 0.3)
    t0 = time.monotonic()
    rid = new_id("unreleased")
    send_held(c, secret, rid, 0.0, deadline_s=0.2)
    out = c.outcome(rid, 5)  # deadline 0.2 s, then HELD_FOR_S = 1 s
    assert out.outcome == Outcome.STOPPED and "not released" in out.reason, out.reason
    assert 1.1 < time.monotonic() - t0
    assert c.moving_commands_since(t0) == 0


def test_cancelling_a_held_goal_leaves_the_running_goal_running(graph):
    g, c, secret = graph
    c.reset(SAFE_START)
    s = c.request(new_id("run"), 0.0)
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert c.spin_until(lambda: c.moving_commands_since(time.monotonic() - 0.2) > 0, 5)
    rid = new_id("dropped")
    h = send_held(c, secret, rid, 1.0)
    fut = h.cancel_goal_async()
    assert c.spin_until(fut.done, 5)
    t1 = time.monotonic()
    c.spin_until(lambda: False, 2.5)  # past the held goal's deadline and HELD_FOR_S
    assert c.moving_commands_since(t1 + 2.0) > 0, "the running goal stopped"
    assert c.outcome(s.request_id, 30).outcome == Outcome.REACHED
    assert outcome_now(c, rid) is None  # dropped, not stopped: it was never approved


def test_the_composed_filter_releases_what_it_approved_and_drops_the_rest(graph):
    g, c, secret = graph

    def counts():
        f = c.status("goal_filter")
        return int(f["held_handovers"]), int(f["held_released"])

    held, released = counts()
    c.reset(SAFE_START)
    s = c.request(new_id("safe"), 0.0)
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert c.outcome(s.request_id, 30).outcome == Outcome.REACHED
    assert c.spin_until(lambda: counts()[0] >= held + 1, 5)  # diagnostics since
    assert counts()[1] == released + 1
    held, released = counts()
    c.reset(OOD_START)
    u = c.request(new_id("unsafe"), 2.0)
    assert u.status == GoalSuggestion.ALTERNATIVE, u.reason
    assert c.spin_until(lambda: counts()[0] >= held + 1, 5)
    assert counts()[1] == released  # neither the requested goal nor the alternative
    # A held goal left behind would be dropped after handover_timeout (1 s) and HELD_FOR_S (1 s),
    # and say so on /salt/outcome.
    c.spin_until(lambda: False, 3.0)
    assert outcome_now(c, u.request_id) is None
