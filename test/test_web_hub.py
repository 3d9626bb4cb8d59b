"""The operator page's fan-out (salt_ros.ros.web_hub) under real threads, without ROS or a browser.

Protects what a page is sent: events in order and each once, only the newest message of each
coalesced kind, a late page given the recent events and the newest of everything, a page that
falls too far behind (by posts or by its own commands' answers) cut off instead of growing
without bound, and JSON a browser parses (no NaN or Infinity).
"""

import asyncio
import json
import math
import threading

from salt_ros.ros import web_hub
from salt_ros.ros.web_hub import Hub, dumps


def test_events_arrive_in_order_once_and_coalesced_kinds_keep_their_newest():
    loop = asyncio.new_event_loop()
    try:
        hub = Hub()
        page = hub.join(loop)
        threads = [
            threading.Thread(
                target=lambda k=k: [hub.post("ev", {"k": k, "i": i}) for i in range(100)]
            )
            for k in range(4)
        ]
        for t in threads:
            t.start()
        for i in range(50):
            hub.post("state", {"i": i}, key="state")
        for t in threads:
            t.join()
        got = [json.loads(m) for m in hub.take(page)]
        events = [m for m in got if m["type"] == "ev"]
        assert len(events) == 400
        for k in range(4):  # each poster's events in its own order
            assert [m["i"] for m in events if m["k"] == k] == list(range(100))
        assert [m for m in got if m["type"] == "state"] == [{"type": "state", "i": 49}]
        assert hub.take(page) == []  # each once
    finally:
        loop.close()


def test_a_late_page_gets_the_recent_events_and_the_newest_of_each_kind():
    loop = asyncio.new_event_loop()
    try:
        hub = Hub()
        for i in range(web_hub.HISTORY + 5):
            hub.post("ev", {"i": i})
        hub.post("map", {"v": 1}, key="map")
        hub.post("map", {"v": 2}, key="map")
        page = hub.join(loop)
        got = [json.loads(m) for m in hub.take(page)]
        assert [m["i"] for m in got if m["type"] == "ev"] == list(range(5, web_hub.HISTORY + 5))
        assert [m["v"] for m in got if m["type"] == "map"] == [2]
        assert hub.count() == 1
        hub.leave(page)
        assert hub.count() == 0
    finally:
        loop.close()


def test_a_page_that_falls_behind_is_cut_off_whether_by_posts_or_by_answers_to_it(monkeypatch):
    monkeypatch.setattr(web_hub, "PAGE_BACKLOG", 10)
    loop = asyncio.new_event_loop()
    try:
        hub = Hub()
        slow, chatty = hub.join(loop), hub.join(loop)
        hub.take(chatty)
        for i in range(11):
            hub.post("ev", {"i": i})
        assert hub.take(slow) is None  # it reconnects and starts afresh
        hub.take(chatty)
        for _ in range(11):  # its own commands' errors count against its backlog too
            hub.tell(chatty, "error", {"text": "unknown command"})
        assert hub.take(chatty) is None
    finally:
        loop.close()


def test_json_for_a_browser_has_no_nan_or_infinity():
    text = dumps({"v": math.nan, "w": [1.0, math.inf, {"x": -math.inf}], "s": "nan"})
    assert json.loads(text) == {"v": None, "w": [1.0, None, {"x": None}], "s": "nan"}
    assert "NaN" not in text and "Infinity" not in text
