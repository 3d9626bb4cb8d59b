"""The operator page's fan-out, without ROS: pages, their backlogs and what they are sent.

The web_interface node posts messages from its ROS callbacks (any thread); each page's
WebSocket sender (the server's asyncio loop) takes what the page has not been sent yet.
Tested under real threads in ``test/test_web_hub.py``.
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
from collections import deque

#: Decisions, outcomes and answers a page that connects late is sent (the newest).
HISTORY = 200
#: A page whose undelivered events pile up beyond this is disconnected (it reconnects).
PAGE_BACKLOG = 1000


def num(v: float) -> float | None:
    """A float for JSON: None for NaN and infinities (JSON has neither)."""
    v = float(v)
    return v if math.isfinite(v) else None


def clean(obj):
    """``obj`` with every non-finite float replaced by None, recursively."""
    if isinstance(obj, float):
        return num(obj)
    if isinstance(obj, dict):
        return {k: clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    return obj


def dumps(obj) -> str:
    """JSON that a browser parses: no NaN or Infinity (they become null)."""
    try:
        return json.dumps(obj, allow_nan=False)
    except ValueError:
        return json.dumps(clean(obj), allow_nan=False)


class Page:
    """One connected page: its undelivered events, the newest of each coalesced kind."""

    def __init__(self, loop: asyncio.AbstractEventLoop):
        self.loop = loop
        self.events: deque[str] = deque()
        self.latest: dict[str, str] = {}
        self.wake = asyncio.Event()
        self.overflow = False

    def nudge(self) -> None:
        """Wake the page's sender (from any thread)."""
        try:
            self.loop.call_soon_threadsafe(self.wake.set)
        except RuntimeError:  # the loop is closed: the server is stopping
            pass


class Hub:
    """Fans messages out to the connected pages, from any thread.

    Events (decisions, outcomes, requests, answers) are delivered in order, each once; the
    coalesced kinds (state, value map, each node's diagnostics) keep only their newest
    message, so a slow page skips states instead of falling behind.
    """

    def __init__(self):
        self.lock = threading.Lock()
        self.pages: set[Page] = set()
        self.latest: dict[str, str] = {}
        self.history: deque[str] = deque(maxlen=HISTORY)

    def post(self, kind: str, payload: dict, key: str | None = None) -> None:
        """Send to every page: an event, or with ``key`` the newest message of that key."""
        text = dumps({"type": kind, **payload})
        with self.lock:
            if key is None:
                self.history.append(text)
            else:
                self.latest[key] = text
            pages = list(self.pages)
            for page in pages:
                if key is not None:
                    page.latest[key] = text
                elif len(page.events) < PAGE_BACKLOG:
                    page.events.append(text)
                else:
                    page.overflow = True
        for page in pages:
            page.nudge()

    def tell(self, page: Page, kind: str, payload: dict) -> None:
        """Send an event to one page only (an error in its own command), within its backlog."""
        text = dumps({"type": kind, **payload})
        with self.lock:
            if len(page.events) < PAGE_BACKLOG:
                page.events.append(text)
            else:  # a page that floods commands falls behind like any other
                page.overflow = True
        page.nudge()

    def join(self, loop: asyncio.AbstractEventLoop) -> Page:
        """A new page, given the newest of everything and the recent events."""
        page = Page(loop)
        with self.lock:
            page.latest = dict(self.latest)
            page.events = deque(self.history)
            self.pages.add(page)
        page.wake.set()
        return page

    def leave(self, page: Page) -> None:
        """Forget a page."""
        with self.lock:
            self.pages.discard(page)

    def take(self, page: Page) -> list[str] | None:
        """What the page has not been sent yet (None: it fell too far behind)."""
        with self.lock:
            if page.overflow:
                return None
            out = list(page.events) + list(page.latest.values())
            page.events.clear()
            page.latest = {}
        return out

    def count(self) -> int:
        """Pages connected."""
        with self.lock:
            return len(self.pages)
