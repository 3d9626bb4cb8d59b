"""Every bad input in ``test/data/bad_inputs.yaml`` is answered once, as expected; no node dies.

Real processes and DDS: each request is published on /salt/goal_request and its one
GoalSuggestion awaited; each misuse of /salt/respond is a real service call.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from salt_msgs.msg import GoalRequest, GoalSuggestion
from test_graph_e2e import OOD_START, SAFE_START, running_graph

pytestmark = pytest.mark.graph

DATA = yaml.safe_load((Path(__file__).parent / "data" / "bad_inputs.yaml").read_text())
CHECKED = (GoalSuggestion.APPROVED, GoalSuggestion.ALTERNATIVE, GoalSuggestion.NO_SAFE_GOAL)


def text(v) -> str:
    """A string field of the data file ({repeat, times} expands)."""
    if isinstance(v, dict):
        return v["repeat"] * int(v["times"])
    return "" if v is None else str(v)


def message(entry: dict, marker: str) -> GoalRequest:
    m = GoalRequest(request_id=text(entry.get("id")), kind=int(entry.get("kind", 0)))
    m.header.frame_id = text(entry.get("frame", ""))
    m.position.x = float(entry.get("x", "3.0"))
    m.position.y = float(entry.get("y", "0.0"))
    m.position.z = float(entry.get("z", "0.0"))
    m.object_id = text(entry.get("object", ""))
    m.intent = text(entry["intent"]) if "intent" in entry else marker
    return m


def test_the_data_file_has_at_least_40_bad_inputs():
    bad = [r for r in DATA["requests"] if r["expect"] == "INVALID"] + DATA["respond"]
    assert len(bad) >= 40, len(bad)


def test_every_bad_input_is_answered_once_as_expected():
    with running_graph(80, {"sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"]}) as gc:
        g, c = gc
        c.reset(SAFE_START)
        sent: dict[str, int] = {}
        generated = []
        for k, entry in enumerate(DATA["requests"]):
            msg = message(entry, f"marker-{k}")
            before = len(c.suggestions)
            c.pub.publish(msg)

            def mine(s, msg=msg):
                if msg.request_id:
                    return s.request_id == msg.request_id
                return s.requested.intent == msg.intent

            got = lambda before=before, mine=mine: [s for s in c.suggestions[before:] if mine(s)]  # noqa: E731
            assert c.spin_until(lambda got=got: got(), 20), f"no answer to {entry}"
            (s,) = got()
            if entry["expect"] == "INVALID":
                assert s.status == GoalSuggestion.INVALID, (entry, s.reason)
                assert entry["reason"] in s.reason, (entry, s.reason)
            else:
                assert s.status in CHECKED, (entry, s.status, s.reason)
            if entry.get("generated"):
                assert s.request_id.startswith("salt-") and s.request_id not in sent
                generated.append(s.request_id)
            sent[s.request_id] = sent.get(s.request_id, 0) + 1
        c.spin_until(lambda: False, 1.0)  # anything late would show now
        counts: dict[str, int] = {}
        for s in c.suggestions:
            counts[s.request_id] = counts.get(s.request_id, 0) + 1
        assert {r: counts.get(r, 0) for r in sent} == sent  # each request answered exactly once
        assert len(set(generated)) == 3 and "salt-2" not in generated, generated

        # Misuse of /salt/respond, around a real APPROVED and a real ALTERNATIVE.
        ok = c.request("ok", 0.0)
        assert ok.status == GoalSuggestion.APPROVED, ok.reason
        assert c.outcome("ok", 60) is not None
        c.reset(OOD_START)
        alt = c.request("alt", 2.0)
        assert alt.status == GoalSuggestion.ALTERNATIVE, alt.reason
        for entry in DATA["respond"]:
            rid = text(entry["id"]).replace("{ok}", "ok").replace("{alt}", "alt")
            resp = c.respond(rid, bool(entry["accept"]))
            assert resp is not None, entry
            assert resp.ok == entry["ok"] and entry["message"] in resp.message, (entry, resp)
        assert all(g.alive().values()), g.alive()
