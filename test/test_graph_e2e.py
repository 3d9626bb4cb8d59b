"""The node graph end to end: real processes, real DDS, the shipped navigation models.

Protects the graph as a user runs it: approve and reach, propose and accept, reject and stay
still, the calibrated operating point end to end, bad input refused with nodes alive. The bridge
runs in lockstep, so a loaded machine slows the test instead of changing its result.
"""

import contextlib
import math
import os

import pytest
import rclpy
from salt_msgs.msg import GoalSuggestion
from salt_msgs.srv import RespondToSuggestion

from salt_ros.core.calibration import operating_point
from salt_ros.core.model_store import read_manifest
from salt_ros.ros import interfaces
from salt_ros.ros.client import GraphClient
from salt_ros.ros.graph import Graph
from salt_ros.tasks import get_task

pytestmark = pytest.mark.graph

NODES = tuple(n for n in interfaces.NODES if n != "human_interface")  # the test is the human
SAFE_START = [-3.0, 0.0, 1.5707963]  # heading east; (3, 0) is safe from here
# Asked for (3, 2) from here the policy collides (V = +0.23), and the calibrated search proposes
# (3, 1.27), 0.2 inside the first goal it found with V <= tau_b, which it reaches.
OOD_START = [1.391, 2.514, 0.506]
#: States in one evaluate_states call of the busy-monitor test: about 0.2 s of the monitor's time
BUSY_STATES = 10_000


class Client(GraphClient):
    """The test's own node, with asserting helpers."""

    def __init__(self):
        super().__init__("salt_e2e_client")

    def reset(self, state):
        assert super().reset(state)

    def request(self, rid, y, x=3.0, timeout=10.0):
        s = super().request(rid, (x, y), timeout=timeout)
        assert s is not None, f"no suggestion for {rid}"
        return s

    def outcome(self, rid, timeout=30.0):
        out = super().outcome(rid, timeout)
        assert out is not None, f"no outcome for {rid}"
        return out


@contextlib.contextmanager
def running_graph(
    domain_base,
    overrides=None,
    check_exit=True,
    params="params/nav_graph.yaml",
    client=None,
    compose=False,
):
    """The graph in a ROS domain of its own, with a ready test client.

    ``compose``: goal_filter and reach_avoid_monitor in one process (filter_with_monitor).
    """
    domain = str(domain_base + os.getpid() % 30)  # no leftover process hears us
    env = {**os.environ, "ROS_DOMAIN_ID": domain}
    os.environ["ROS_DOMAIN_ID"] = domain
    g = Graph(params, nodes=NODES, overrides=overrides or {}, env=env, compose=compose)
    try:
        rclpy.init()
        client = (client or Client)()
    except BaseException:
        g.stop(timeout=15.0)  # a graph left running would answer the next one's requests
        raise
    try:
        # The graph is up when the monitor answers and states flow.
        assert client.wait_ready(60), g.alive()
        yield g, client
    finally:
        client.node.destroy_node()
        rclpy.shutdown()
        codes = g.stop(timeout=15.0)  # a loaded 2-core machine can take seconds to stop
    if check_exit:
        assert all(c in (0, -2, 130) for c in codes.values()), codes  # clean exit on SIGINT


@pytest.fixture(scope="module", params=[False, True], ids=["separate", "composed"])
def graph(request):
    """The graph, its filter and monitor in processes of their own, then in one.

    Every test of this module runs on both: the filter asking its monitor over DDS, and
    filter_with_monitor asking it by a function call.
    """
    # Lockstep: the simulation waits for the executor's command for each state, so a loaded
    # machine slows the run down instead of changing it.
    over = {"sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"]}
    with running_graph(10 if not request.param else 100, over, compose=request.param) as gc:
        yield gc


def test_safe_goal_is_approved_and_reached(graph):
    g, c = graph
    c.reset(SAFE_START)
    s = c.request("safe-1", 0.0)
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert s.requested_value <= -0.1
    out = c.outcome("safe-1")
    assert out.outcome == 0, out.reason  # REACHED


def test_ood_goal_gets_an_alternative_and_accepting_reaches_it(graph):
    g, c = graph
    c.reset(OOD_START)
    s = c.request("ood-1", 2.0)
    assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
    assert s.requested_value > 0 and s.proposed_value <= 0
    assert s.proposed.position.x == 3.0 and s.proposed.position.y != 2.0
    resp = c.call(c.respond_cli, RespondToSuggestion.Request(request_id="ood-1", accept=True))
    assert resp.ok, resp.message
    out = c.outcome("ood-1")
    assert out.outcome == 0, out.reason


def test_the_calibrated_operating_point_holds_end_to_end(graph):
    """A goal with tau_a < V <= 0 (safe by the sign alone) is not approved, and says why."""
    op = operating_point(read_manifest(get_task("nav").model_dir)["models"]["value.pt"])
    assert op.calibrated and op.approve < 0, op.text  # the shipped value is calibrated
    g, c = graph
    c.reset(OOD_START)
    ys = [-3.0 + 0.01 * k for k in range(601)]
    values = c.values([[y] for y in ys])
    assert values is not None
    band = [(y, v) for y, v in zip(ys, values, strict=True) if op.approve < v <= 0.0]
    assert band, "no goal in the band (tau_a, 0] from this start: pick another start"
    y, v = band[len(band) // 2]
    s = c.request("band-1", y)
    assert s.status == GoalSuggestion.ALTERNATIVE, (y, v, s.status, s.reason)
    assert op.approve < s.requested_value <= 0 and s.proposed_value <= op.suggest
    assert s.reason.endswith(op.text) and s.reason.startswith("requested goal has V = ")
    assert c.respond("band-1", False).ok


def test_rejecting_leaves_the_robot_idle(graph):
    g, c = graph
    c.reset(OOD_START)
    s = c.request("ood-2", 2.0)
    assert s.status == GoalSuggestion.ALTERNATIVE
    resp = c.call(c.respond_cli, RespondToSuggestion.Request(request_id="ood-2", accept=False))
    assert resp.ok and "idle" in resp.message
    n = len(c.states)
    c.spin_until(lambda: len(c.states) > n + 10, 5)
    assert {tuple(m.state) for m in c.states[n:]} == {tuple(c.states[n].state)}  # not moving
    assert not any(o.request_id == "ood-2" for o in c.outcomes)


def test_a_viewer_goal_pose_is_answered_by_its_id_and_its_alternative_accepted(graph):
    """RViz's and Foxglove's goal tool: a PoseStamped on goal_pose, ids goal_pose-1, -2, ..."""
    from geometry_msgs.msg import PoseStamped

    g, c = graph
    pub = c.node.create_publisher(PoseStamped, interfaces.GOAL_POSE, 10)
    assert c.spin_until(lambda: pub.get_subscription_count() > 0, 10)

    def pose(x, y, frame="world"):
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = c.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.z, msg.pose.orientation.w = 0.7071068, 0.7071068  # any yaw
        pub.publish(msg)

    def answer(rid):
        assert c.spin_until(lambda: c.suggestion(rid) is not None, 10), rid
        return c.suggestion(rid)

    c.reset(SAFE_START)
    pose(3.0, 0.0)
    s = answer("goal_pose-1")
    assert s.status == GoalSuggestion.APPROVED, s.reason
    assert (s.requested.position.x, s.requested.position.y) == (3.0, 0.0)
    assert c.outcome("goal_pose-1").outcome == 0
    c.reset(OOD_START)
    pose(3.0, 2.0)
    s = answer("goal_pose-2")
    assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
    assert c.respond("goal_pose-2", True).ok
    assert c.outcome("goal_pose-2").outcome == 0
    pose(3.0, 0.0, frame="map")  # a frame the graph does not use: refused, with the reason
    s = answer("goal_pose-3")
    assert s.status == GoalSuggestion.INVALID and "frame" in s.reason
    c.node.destroy_publisher(pub)


@pytest.mark.parametrize(
    "y, x, word",
    [(float("nan"), 3.0, "not finite"), (4.0, 3.0, "outside"), (1.0, 0.0, "goal x")],
)
def test_bad_requests_are_invalid_and_nodes_stay_alive(graph, y, x, word):
    g, c = graph
    s = c.request(f"bad-{y}-{x}", y, x)
    assert s.status == GoalSuggestion.INVALID and word in s.reason
    assert all(g.alive().values())


def test_the_monitor_evaluates_states_a_viewer_names_and_refuses_bad_ones(graph):
    """/salt/evaluate_states: the values the monitor decides with, at states it is given."""
    g, c = graph
    c.reset(OOD_START)
    assert c.spin_until(lambda: c.values([[0.0]]) is not None, 30)
    state = list(c.states[-1].state)
    ys = [-2.0, 0.0, 1.17, 2.0]
    here = c.values([[y] for y in ys])
    resp = c.state_values([state] * len(ys), [[y] for y in ys])
    assert resp is not None and resp.ok, resp
    # Same state and goals as evaluate_goals at the latest state (the car may have moved on
    # in between, so the values are compared at the same state only when it has not).
    if list(c.states[-1].state) == state:
        assert list(resp.values) == pytest.approx(here, abs=1e-6)
    assert resp.monitor == "salt" and math.isfinite(resp.approve_threshold)
    assert resp.operating_point.startswith("calibrated")
    # One goal for every state: the broadcast form the page's value map uses.
    one = c.state_values([state, state], [[1.17]])
    assert one.ok and list(one.values) == pytest.approx([resp.values[2]] * 2, abs=1e-6)
    bad = {
        "state_dim": c.state_values([state[:2]], [[0.0]]),
        "two goals for one state": c.state_values([state], [[0.0], [1.0]]),
        "NaN state": c.state_values([[math.nan, 0.0, 0.0]], [[0.0]]),
        "goal outside": c.state_values([state], [[9.0]]),
        "too many": c.state_values([state] * 50_001, [[0.0]]),
    }
    for why, r in bad.items():
        assert r is not None and not r.ok and r.message and not r.values, (why, r)
    assert "state_dim" in bad["state_dim"].message
    assert "at most 50000" in bad["too many"].message
    assert c.values([[0.0]]) is not None  # and it still answers


def test_monitor_and_filter_publish_diagnostics(graph):
    from diagnostic_msgs.msg import DiagnosticArray

    g, c = graph
    seen = {}

    def on_diag(msg):
        for st in msg.status:
            seen[st.name] = {kv.key: kv.value for kv in st.values}

    c.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    # namespaced: two robots' graphs do not collide on the absolute /diagnostics
    names = {f"/salt/{n}" for n in ("reach_avoid_monitor", "goal_filter", "policy_executor")}
    assert c.spin_until(lambda: names <= set(seen), 10), seen
    mon = seen["/salt/reach_avoid_monitor"]
    assert mon["model_loaded"] == "True" and math.isfinite(float(mon["state_age_s"]))
    assert "sha256:" in mon["model"] and "loop_ms" in mon
    filt = seen["/salt/goal_filter"]
    assert filt["monitor_ready"] == "True" and filt["executor_ready"] == "True"
    assert int(filt["decisions"]) >= 1
    assert int(filt["late_handovers_cancelled"]) == 0
    ex = seen["/salt/policy_executor"]
    assert int(ex["refused_goals"]) == 0 and ex["last_refusal"] == ""


def test_a_request_while_the_monitor_is_busy_is_judged_on_the_newest_state(graph):
    """A goal asked for during a long callback of the monitor is judged at the newest state.

    From SAFE_START the goal (3, 2) is safe (V about -0.26); from OOD_START it is not (+0.23).
    The monitor is kept busy by calls the size of a page's value map while the robot is reset
    from the first to the second and the goal is asked for. rclpy takes one message per
    subscription before it serves a request: with a state queue of 10 the goal was judged on
    the oldest state waiting, from before the reset, and approved.
    """
    from salt_msgs.srv import EvaluateStates, ResetState

    g, c = graph
    c.reset(SAFE_START)
    big = EvaluateStates.Request(
        states=[float(v) for _ in range(BUSY_STATES) for v in SAFE_START],
        state_dim=3,
        goals=[0.0],
        goal_dim=1,
    )
    busy = [c.states_cli.call_async(big) for _ in range(3)]
    c.spin_until(lambda: False, 0.05)  # the first call runs; states before the reset queue up
    reset = c.reset_cli.call_async(ResetState.Request(state=[float(v) for v in OOD_START]))
    assert c.spin_until(reset.done, 10) and reset.result().ok
    assert not busy[0].done(), "the monitor was not busy any more: nothing was tested"
    s = c.request("busy-1", 2.0, timeout=30)
    assert c.spin_until(lambda: all(f.done() for f in busy), 60)
    assert s.status != GoalSuggestion.APPROVED, s.reason  # judged at OOD_START
    assert s.requested_value > 0, s


def test_a_goal_asked_for_right_after_a_reset_is_judged_at_the_new_state(graph):
    """The request goes out the moment the reset is answered, with no wait for its states.

    The bridge answered a reset before it had published the new state, which went out with
    its next step, up to a control period later: until then the monitor's newest state was
    the one before the reset, still fresh, and (3, 2) was judged from SAFE_START.
    """
    from salt_msgs.srv import ResetState

    g, c = graph
    for k in range(5):
        c.reset(SAFE_START)  # and its states reach every node
        ood = ResetState.Request(state=[float(v) for v in OOD_START])
        assert c.call(c.reset_cli, ood).ok
        s = c.request(f"after-reset-{k}", 2.0)
        assert s.status != GoalSuggestion.APPROVED, (k, s.reason)
        assert s.requested_value > 0, (k, s)
        if s.status == GoalSuggestion.ALTERNATIVE:
            assert c.respond(f"after-reset-{k}", False).ok
