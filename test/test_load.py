"""The decision path under load: every request answered exactly once, over real DDS.

A burst of 500 requests published back to back is answered 500 times, each once; a filter
with a small queue answers what it has no room for at once with the reason ("busy: N requests
waiting"), never by dropping it. No timing assertions: the timings are in
``bench/graph_latency.py``.
"""

from __future__ import annotations

import collections

import pytest
from salt_msgs.msg import GoalRequest, GoalSuggestion
from test_graph_e2e import SAFE_START, running_graph

pytestmark = pytest.mark.graph


def burst(c, n, tag):
    """Publish n requests back to back (safe and unsafe goals); wait for n answers."""
    ids = [f"{tag}-{i}" for i in range(n)]
    for i, rid in enumerate(ids):
        m = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS)
        m.position.x, m.position.y = 3.0, -3.0 + 6.0 * (i % 25) / 24
        c.pub.publish(m)
    mine = set(ids)
    c.spin_until(lambda: sum(s.request_id in mine for s in c.suggestions) >= n, 300)
    c.spin_until(lambda: False, 1.0)  # a second answer to anything would show now
    counts = collections.Counter(s.request_id for s in c.suggestions if s.request_id in mine)
    return ids, counts


def test_a_burst_of_500_is_answered_500_times_each_once():
    with running_graph(85, {"sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"]}) as gc:
        g, c = gc
        c.reset(SAFE_START)
        ids, counts = burst(c, 500, "burst")
        assert len(counts) == 500 and set(counts.values()) == {1}, counts.most_common(3)
        busy = [s for s in c.suggestions if "busy:" in s.reason]
        assert all(s.status == GoalSuggestion.UNAVAILABLE for s in busy)
        # A batch's approvals are handed over back to back: every one reached the executor
        # and was confirmed (a keep-last service history would drop all but the last ten).
        mine = [s for s in c.suggestions if s.request_id in counts]
        assert not [s for s in mine if "did not confirm" in s.reason], "hand-overs lost"
        assert sum(s.status == GoalSuggestion.APPROVED for s in mine) > 50
        assert all(g.alive().values())


def test_an_overloaded_filter_says_it_is_busy_and_drops_nothing():
    overrides = {
        "sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"],
        "goal_filter": ["queue_size:=3"],
    }
    with running_graph(88, overrides) as (g, c):
        c.reset(SAFE_START)
        ids, counts = burst(c, 200, "over")
        assert len(counts) == 200 and set(counts.values()) == {1}, counts.most_common(3)
        busy = [s for s in c.suggestions if s.request_id in counts and "busy:" in s.reason]
        assert busy, "200 requests at once never filled a queue of 3"
        for s in busy:
            assert s.status == GoalSuggestion.UNAVAILABLE
            assert "requests waiting; nothing executed, send it again" in s.reason
        # A busy answer does not use up the id: the same request, sent again, is decided.
        rid = busy[0].request_id
        c.spin_until(lambda: False, 3.0)  # let the queue drain
        before = len(c.suggestions)
        m = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS)
        m.position.x = 3.0
        c.pub.publish(m)
        assert c.spin_until(lambda: any(s.request_id == rid for s in c.suggestions[before:]), 20)
        again = next(s for s in c.suggestions[before:] if s.request_id == rid)
        assert "busy" not in again.reason and "duplicate" not in again.reason, again.reason
        assert all(g.alive().values())
