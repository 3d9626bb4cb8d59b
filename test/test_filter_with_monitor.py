"""filter_with_monitor: goal_filter and reach_avoid_monitor composed in one process.

test_graph_e2e runs every end-to-end test on the composed process too, and test_faults kills
and pauses it mid-execution. Here what composing must not change: both nodes are in the graph
under their own names with their own parameters, the monitor still answers other clients with
the values the filter decides with, and the filter's function call keeps every rule of the
service (a state too old is refused with the reason, and nothing is approved from it).
"""

import time

import pytest
from salt_msgs.msg import GoalSuggestion
from test_graph_e2e import OOD_START, SAFE_START, running_graph

from salt_ros.core.calibration import operating_point
from salt_ros.core.model_store import read_manifest
from salt_ros.tasks import get_task

pytestmark = pytest.mark.graph


@pytest.fixture(scope="module")
def graph():
    # Real time (no lockstep): a paused bridge then lets the newest state age.
    with running_graph(105, {"reach_avoid_monitor": ["max_states:=7"]}, compose=True) as gc:
        yield gc


def test_both_nodes_run_in_one_process_under_their_own_names(graph):
    g, c = graph
    assert set(g.procs) == {"sim_bridge", "policy_executor", "filter_with_monitor"}
    assert c.spin_until(
        lambda: (
            {("goal_filter", "/salt"), ("reach_avoid_monitor", "/salt")}
            <= set(c.node.get_node_names_and_namespaces())
        ),
        10,
    ), c.node.get_node_names_and_namespaces()
    # Each node reads its own section: the monitor's override reached the monitor only.
    refused = c.state_values([[-3.0, 0.0, 1.57]] * 8, [[0.0]])
    assert refused is not None and not refused.ok and "at most 7" in refused.message
    assert c.spin_until(lambda: "decisions" in c.status("goal_filter"), 5)
    assert c.status("goal_filter")["monitor_ready"] == "True"


def test_the_filter_decides_with_the_values_the_monitor_serves(graph):
    """An outside client's evaluate_goals and the filter's own call: one monitor, one V."""
    op = operating_point(read_manifest(get_task("nav").model_dir)["models"]["value.pt"])
    g, c = graph
    c.reset(OOD_START)  # at rest: the state does not change between the two
    c.spin_until(lambda: False, 0.3)
    (served,) = c.values([[2.0]])
    s = c.request("composed-ood", 2.0)
    assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
    assert s.requested_value == pytest.approx(served, abs=1e-6)
    assert s.reason.endswith(op.text)
    assert c.respond("composed-ood", False).ok


def test_a_state_too_old_is_refused_with_the_reason_and_nothing_approved(graph):
    g, c = graph
    c.reset(SAFE_START)
    g.pause("sim_bridge")
    try:
        c.spin_until(lambda: False, 0.8)  # the newest state is now older than 0.5 s
        s = c.request("composed-stale", 0.0)
        assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
        assert "reach_avoid_monitor: state is" in s.reason and "s old (limit 0.5 s)" in s.reason
    finally:
        g.resume("sim_bridge")
    t0 = time.monotonic()
    while time.monotonic() - t0 < 20:
        s = c.request(f"composed-back-{time.monotonic():.3f}", 0.0)
        if s.status == GoalSuggestion.APPROVED:
            break
        assert s.status == GoalSuggestion.UNAVAILABLE, s.reason
        c.spin_until(lambda: False, 0.2)
    assert s.status == GoalSuggestion.APPROVED, s.reason
