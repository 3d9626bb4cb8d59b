"""The node graph on the robosuite tabletop: real processes, DDS, MuJoCo, shipped models.

Protects the manipulation graph: a safe object lifted, an unsafe one replaced by another
object on the table, unknown objects refused. Lockstep keeps the lift independent of load.
"""

import pytest
from salt_msgs.msg import GoalSuggestion
from test_graph_e2e import running_graph

from salt_ros.ros.client import GraphClient

pytestmark = [pytest.mark.graph, pytest.mark.sim]

# Deployment episodes (the graph's distribution) under value_deploy.pt, found by evaluating
# the first 40 seeds' starts and running the policy from them (each lift checked):
ALL_SAFE_EPISODE = 2  # every object predicted safe (V -4.98 / -5.98 / -4.13); all lifted
REJECTED_EPISODE = 25  # the brown bowl predicted unsafe (V +4.29), the red bowl safe (-1.80)


class Client(GraphClient):
    def __init__(self):
        super().__init__("salt_manip_client")


@pytest.fixture(scope="module")
def graph():
    with running_graph(
        40,
        # Lockstep: the lift waits for each command instead of replaying stale ones when a
        # loaded machine delays the executor.
        {"sim_bridge": ["real_time_factor:=2.0", "lockstep:=true"]},
        params="params/manip_graph.yaml",
        client=Client,
    ) as gc:
        yield gc


def test_a_safe_object_is_approved_and_lifted(graph):
    g, c = graph
    assert c.reset_seed(ALL_SAFE_EPISODE)
    v = c.values([[0.0], [1.0], [2.0]])
    assert v is not None and all(x <= 0 for x in v), v
    s = c.request_object("m-safe", "brown_bowl")
    assert s.status == GoalSuggestion.APPROVED, s.reason
    out = c.outcome("m-safe", timeout=90)
    assert out is not None, "no outcome"
    assert out.outcome == 0, f"outcome {out.outcome}: {out.reason}"  # REACHED: lifted 7 cm


def test_a_rejected_object_gets_another_object_on_the_table(graph):
    g, c = graph
    assert c.reset_seed(REJECTED_EPISODE)
    s = c.request_object("m-rej", "brown_bowl")
    assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
    assert s.requested_value > 0 and s.proposed_value <= 0
    assert s.proposed.object_id == "red_bowl"  # the mug is predicted unsafe too (+3.33)
    assert "uncalibrated" in s.reason  # the deployment value's operating point, said


def test_unknown_objects_are_invalid_and_the_nodes_live(graph):
    g, c = graph
    s = c.request_object("m-bad", "teapot")
    assert s.status == GoalSuggestion.INVALID and "unknown object" in s.reason
    assert all(g.alive().values())
