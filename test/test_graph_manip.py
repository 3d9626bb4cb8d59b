"""The node graph on the robosuite tabletop: real processes, DDS, MuJoCo, shipped models.

Protects the manipulation graph: a safe object lifted, an unsafe one replaced by another
object on the table, unknown objects refused, and the operator page on the tabletop (drawn from
its scene, an object requested by its button, the monitor's operating point shown) in headless
Chromium. Lockstep keeps the lift independent of load.
"""

import pytest
from salt_msgs.msg import GoalSuggestion
from test_graph_e2e import running_graph
from test_web_interface import (
    browser_missing,
    free_port,
    make_driver,
    send_until_answered,
    wait_for,
    wait_http,
)

from salt_ros.ros.client import GraphClient

pytestmark = [pytest.mark.graph, pytest.mark.sim]

# Deployment episodes (the graph's distribution) under value_deploy.pt, found by evaluating
# the first 40 seeds' starts and running the policy from them (each lift checked):
ALL_SAFE_EPISODE = 2  # every object predicted safe (V -4.98 / -5.98 / -4.13); all lifted
REJECTED_EPISODE = 25  # the brown bowl predicted unsafe (V +4.29), the red bowl safe (-1.80)


class Client(GraphClient):
    def __init__(self):
        super().__init__("salt_manip_client")


PORT = free_port()


@pytest.fixture(scope="module")
def graph():
    with running_graph(
        40,
        # Lockstep: the lift waits for each command instead of replaying stale ones when a
        # loaded machine delays the executor.
        {
            "sim_bridge": ["real_time_factor:=2.0", "lockstep:=true"],
            "web_interface": [f"port:={PORT}"],  # started by the page's test only
        },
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


@pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing()))
def test_the_operator_page_draws_the_tabletop_and_requests_an_object(graph, tmp_path):
    from selenium.webdriver.common.by import By

    g, c = graph
    assert c.reset_seed(REJECTED_EPISODE)
    g.start("web_interface")
    wait_http(f"http://127.0.0.1:{PORT}/healthz", lambda: g.alive()["web_interface"])
    driver = make_driver(tmp_path / "chromium")
    try:
        driver.get(f"http://127.0.0.1:{PORT}/")
        text = lambda i: driver.find_element(By.ID, i).text  # noqa: E731
        attr = lambda i, a: driver.find_element(By.ID, i).get_attribute(a)  # noqa: E731
        wait_for(driver, "connected", lambda d: attr("conn", "data-state") == "open")
        # Drawn from the tabletop's scene: three vessels, the end effector where the state is.
        wait_for(driver, "the end effector", lambda d: bool(attr("scene", "data-car")))
        assert attr("scene", "data-objects") == "3"
        assert text("pose").startswith("end effector at (")
        assert not driver.find_element(By.ID, "maps-card").is_displayed()  # no map: discrete
        # The operating point the monitor states (value_deploy.pt, uncalibrated).
        wait_for(driver, "the monitor's operating point", lambda d: "uncalibrated" in text("op"))
        buttons = driver.find_elements(By.CSS_SELECTOR, "#objects button")
        assert sorted(b.text for b in buttons) == ["brown_bowl", "red_bowl", "red_mug"]
        next(b for b in buttons if b.text == "brown_bowl").click()
        send_until_answered(driver, driver.find_element(By.ID, "request-object").click)
        wait_for(
            driver, "a suggestion", lambda d: attr("suggestion", "data-status") == "ALTERNATIVE"
        )
        rid = attr("suggestion", "data-request-id")
        assert rid.startswith("web-"), rid  # the page's own request, not a replayed decision
        s = c.suggestion(rid) if c.spin_until(lambda: c.suggestion(rid) is not None, 30) else None
        assert s is not None and s.requested.object_id == "brown_bowl", s
        assert text("sg-requested-goal") == "brown_bowl"
        assert text("sg-proposed-goal") == s.proposed.object_id == "red_bowl"
        wait_for(driver, "Reject enabled", lambda d: d.find_element(By.ID, "reject").is_enabled())
        driver.find_element(By.ID, "reject").click()
        wait_for(
            driver, "the filter's reply", lambda d: text("sg-response").startswith("rejected")
        )
    finally:
        driver.quit()
