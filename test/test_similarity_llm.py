"""LLMSimilarity against a real local HTTP server that speaks the chat-completions protocol.

Protects the LLM measure's contract: the prompt and request it sends, how it reads rankings out
of answers, which failures it retries (and with which backoff), which it does not, that it gives
up on a server that does not answer instead of waiting for it, and its cache. No assertion here
is on speed: the machine is small and shared. Behaviour is checked through what the local server
received, the errors raised, the attempt counts and the backoff delays the measure asked for;
waits use events with a generous deadline (HANG_S) that only a hang would reach.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.similarity import llm as llm_module
from salt_ros.similarity.base import SimilarityConfigError, SimilarityUnavailableError
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.similarity.llm import LLMSimilarity, parse_ranking

# A generous deadline that only a hang reaches (not a speed bound): the client timeout of the
# measure in tests that expect an answer, and how long the server holds a request it is told
# to hold. pytest-timeout (pyproject: 900 s; tighter marks below) ends a test that hangs anyway.
HANG_S = 30.0
# Every test here talks to a local server at most a few times; none should come near this.
pytestmark = pytest.mark.timeout(240)

INTENT = "microwaving soup"
REQUESTED = "red_mug"
CANDIDATES = ["red_mug", "brown_bowl", "steel_bowl", "white_teacup"]
OTHERS = ["brown_bowl", "steel_bowl", "white_teacup"]


@dataclass
class Behaviour:
    """What the fake server does; tests change it before calling the measure."""

    answer: str = '["white_teacup", "brown_bowl", "steel_bowl"]'
    fail_first: int = 0  # this many requests get fail_status first
    fail_status: int = 500
    status: int = 200  # a status other than 200 is sent for every request
    hold: bool = False  # wait for `release` (at most HANG_S) before answering
    raw: bytes | None = None  # sent as the 200 body instead of a chat-completions JSON
    requests: list[dict] = field(default_factory=list)  # {"path", "headers", "body"}
    answered: int = 0  # responses written out in full
    release: threading.Event = field(default_factory=threading.Event)
    lock: threading.Condition = field(default_factory=threading.Condition)

    def wait_for_requests(self, n: int) -> bool:
        """Whether n requests arrived within HANG_S (the handler threads may lag the client)."""
        with self.lock:
            return self.lock.wait_for(lambda: len(self.requests) >= n, timeout=HANG_S)


class _Handler(BaseHTTPRequestHandler):
    def do_POST(self):  # noqa: N802 - the name http.server dispatches to
        b: Behaviour = self.server.behaviour
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        with b.lock:
            b.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
            n = len(b.requests)
            b.lock.notify_all()
        try:
            if b.hold:
                b.release.wait(HANG_S)
            if n <= b.fail_first:
                self._send(b.fail_status, b'{"error": "try again"}')
            elif b.status != 200:
                self._send(b.status, b'{"error": {"message": "invalid api key"}}')
            elif b.raw is not None:
                self._send(200, b.raw)
            else:
                reply = {"choices": [{"message": {"role": "assistant", "content": b.answer}}]}
                self._send(200, json.dumps(reply).encode())
        except OSError:
            pass  # the client timed out and went away (broken pipe, reset)

    def _send(self, status, payload):
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)
        self.wfile.flush()
        b: Behaviour = self.server.behaviour
        with b.lock:
            b.answered += 1

    def log_message(self, *args):
        pass


@dataclass
class Server:
    url: str
    behaviour: Behaviour


@pytest.fixture
def server():
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    httpd.behaviour = Behaviour()
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05})
    thread.daemon = True
    thread.start()
    try:
        yield Server(f"http://127.0.0.1:{httpd.server_address[1]}/v1", httpd.behaviour)
    finally:
        httpd.behaviour.release.set()  # let held handler threads finish
        httpd.shutdown()
        httpd.server_close()


class _RecordingTime:
    """Stands in for the measure's ``time`` module: records sleeps instead of sleeping."""

    def __init__(self):
        self.slept: list[float] = []

    def sleep(self, seconds):
        self.slept.append(seconds)

    def __getattr__(self, name):
        return getattr(time, name)


@pytest.fixture
def backoffs(monkeypatch):
    """The delays the measure sleeps between attempts, in order (recorded, not slept)."""
    clock = _RecordingTime()
    monkeypatch.setattr(llm_module, "time", clock)
    return clock.slept


@pytest.fixture(scope="module")
def catalog():
    return ObjectCatalog.load()


def make(catalog, url, **kw):
    kw.setdefault("timeout", HANG_S)
    kw.setdefault("backoff", 0.0)
    return LLMSimilarity(catalog, url, **kw)


def user_prompt(request):
    return next(m["content"] for m in request["body"]["messages"] if m["role"] == "user")


# ---------------------------------------------------------------------- ranking and prompt
def test_clean_json_answer_gives_rank_distances(server, catalog):
    m = make(catalog, server.url)
    assert m.name == "llm" and m.uses_intent
    d = m.distances(CANDIDATES, REQUESTED, INTENT)
    assert d.dtype == torch.float32
    assert d.tolist() == [0.0, 2.0, 3.0, 1.0]
    assert m.ranking(CANDIDATES, REQUESTED, INTENT) == [
        "red_mug",
        "white_teacup",
        "brown_bowl",
        "steel_bowl",
    ]
    assert m.last_notes[-1] == "cached answer, no request made"
    assert m.calls == 1


def test_request_body_and_prompt(server, catalog):
    make(catalog, server.url, model="local-model").distances(CANDIDATES, REQUESTED, INTENT)
    (req,) = server.behaviour.requests
    assert req["path"] == "/v1/chat/completions"
    assert req["body"]["model"] == "local-model"
    assert req["body"]["temperature"] == 0
    prompt = user_prompt(req)
    assert f"The user intends to {INTENT}." in prompt
    assert f"Given {catalog.description(REQUESTED)}, which item" in prompt
    assert "JSON array" in prompt
    for c in OTHERS:
        assert f"- {c}: {catalog.description(c)}" in prompt
    assert REQUESTED not in json.dumps(req["body"])


def test_url_ending_in_chat_completions_is_used_as_given(server, catalog):
    m = make(catalog, server.url + "/chat/completions/")
    assert m.endpoint == server.url + "/chat/completions"
    m.distances(CANDIDATES, REQUESTED, INTENT)
    assert server.behaviour.requests[0]["path"] == "/v1/chat/completions"


def test_requested_alone_needs_no_request(server, catalog):
    m = make(catalog, server.url)
    assert m.distances([REQUESTED], REQUESTED, INTENT).tolist() == [0.0]
    assert m.calls == 0 and server.behaviour.requests == []


def test_fenced_json_with_descriptions_and_case_variants(server, catalog):
    server.behaviour.answer = (
        "Sure! Here is the ranking:\n```json\n"
        '["1. A White Porcelain Teacup with a Saucer", "Brown-Bowl", "STEEL BOWL"]\n```\n'
    )
    m = make(catalog, server.url)
    assert m.distances(CANDIDATES, REQUESTED, INTENT).tolist() == [0.0, 2.0, 3.0, 1.0]
    assert m.last_notes == []


def test_unknown_and_duplicate_items_are_dropped_with_notes(server, catalog):
    server.behaviour.answer = '["steel_bowl", "frying_pan", "red_mug", "steel_bowl", "brown_bowl"]'
    m = make(catalog, server.url)
    d = m.distances(CANDIDATES, REQUESTED, INTENT)
    assert d.tolist() == [0.0, 2.0, 1.0, 3.0]  # white_teacup left out: tied last
    notes = " | ".join(m.last_notes)
    assert "'frying_pan'" in notes and "'red_mug'" in notes
    assert "duplicate steel_bowl" in notes
    assert "tied last: white_teacup" in notes


def test_missing_items_are_tied_last(server, catalog):
    server.behaviour.answer = '["steel_bowl"]'
    m = make(catalog, server.url)
    assert m.distances(CANDIDATES, REQUESTED, INTENT).tolist() == [0.0, 2.0, 1.0, 2.0]
    assert any("tied last: brown_bowl, white_teacup" in n for n in m.last_notes)


def test_free_text_fallback_in_order_of_mention(server, catalog):
    server.behaviour.answer = (
        "The closest is the white teacup, since it holds hot soup; then the brown_bowl. "
        "Least related is the steel-bowl."
    )
    m = make(catalog, server.url)
    assert m.distances(CANDIDATES, REQUESTED, INTENT).tolist() == [0.0, 2.0, 3.0, 1.0]
    assert any("no JSON array" in n for n in m.last_notes)


def test_parse_ranking_unit():
    cands = ["red_bowl", "steel_bowl", "blue_teapot"]
    desc = {"steel_bowl": "a large stainless steel mixing bowl"}
    ranking, notes = parse_ranking(
        'Footnote [1]. Answer: [{"id": "Blue_Teapot"}, "large stainless steel mixing bowl"]',
        cands,
        desc,
    )
    assert ranking == ["blue_teapot", "steel_bowl"]
    assert notes == ["not ranked by the answer, tied last: red_bowl"]
    ranking, _ = parse_ranking("steel bowl, then blue teapot, then red bowl", cands)
    assert ranking == ["steel_bowl", "blue_teapot", "red_bowl"]
    # The longest match wins in free text: "bowl" is not read inside "red bowl".
    assert parse_ranking("The red bowl.", ["bowl", "red_bowl"])[0] == ["red_bowl"]
    assert parse_ranking('["spoon"]', cands) == ([], ["the answer names none of the candidates"])


def test_answer_naming_no_candidate_is_retried_then_unavailable(server, catalog):
    server.behaviour.answer = '["spoon", "fork"]'
    m = make(catalog, server.url, retries=2)
    with pytest.raises(SimilarityUnavailableError, match="names none of the candidates"):
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert m.calls == 3 and len(server.behaviour.requests) == 3


def test_malformed_response_is_retried_then_unavailable(server, catalog):
    server.behaviour.raw = b"<html>not json</html>"
    m = make(catalog, server.url, retries=1)
    with pytest.raises(SimilarityUnavailableError, match="malformed"):
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert m.calls == 2


# ---------------------------------------------------------------------- network
def test_retry_after_500s_succeeds_and_counts_attempts(server, catalog, backoffs):
    server.behaviour.fail_first = 2
    m = make(catalog, server.url, retries=2, backoff=0.05)
    d = m.distances(CANDIDATES, REQUESTED, INTENT)
    assert d.tolist() == [0.0, 2.0, 3.0, 1.0]
    assert m.calls == 3 and len(server.behaviour.requests) == 3
    assert backoffs == [0.05, 0.1]  # backoff * 2**(attempt - 1) before each retry, none before
    first, *again = server.behaviour.requests
    assert all(r["body"] == first["body"] for r in again)  # a retry sends the same request


def test_429_is_retried(server, catalog, backoffs):
    server.behaviour.fail_first, server.behaviour.fail_status = 1, 429
    m = make(catalog, server.url, retries=1, backoff=0.25)
    assert m.distances(CANDIDATES, REQUESTED, INTENT).tolist() == [0.0, 2.0, 3.0, 1.0]
    assert m.calls == 2 and len(server.behaviour.requests) == 2
    assert backoffs == [0.25]


def test_500s_beyond_retries_are_unavailable(server, catalog, backoffs):
    server.behaviour.fail_first = 10
    m = make(catalog, server.url, retries=1, backoff=0.25)
    with pytest.raises(SimilarityUnavailableError) as err:
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert "2 attempt(s)" in str(err.value) and "HTTP 500" in str(err.value)
    assert m.endpoint in str(err.value)
    assert m.calls == 2 and len(server.behaviour.requests) == 2
    assert backoffs == [0.25]  # no sleep after the last attempt


@pytest.mark.timeout(120)
def test_timeout_is_unavailable_after_retries(server, catalog, backoffs):
    # The server holds every request for HANG_S; the client must give up after its own 0.2 s
    # per attempt. A client that waited for the server would get an answer and not raise.
    server.behaviour.hold = True
    m = make(catalog, server.url, timeout=0.2, retries=1, backoff=0.25)
    with pytest.raises(SimilarityUnavailableError, match="no answer within 0.2 s") as err:
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert server.behaviour.answered == 0  # it gave up while the server still held them all
    assert "2 attempt(s)" in str(err.value)
    assert m.calls == 2 and backoffs == [0.25]
    assert server.behaviour.wait_for_requests(2)  # both attempts reached the server
    first, second = server.behaviour.requests
    assert first["body"] == second["body"] and first["path"] == second["path"]


def test_401_fails_fast_without_retries(server, catalog, backoffs):
    server.behaviour.status = 401
    m = make(catalog, server.url, retries=3, backoff=1.0)
    with pytest.raises(SimilarityUnavailableError) as err:
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert "HTTP 401" in str(err.value) and "invalid api key" in str(err.value)
    assert "refused the request" in str(err.value)
    assert m.calls == 1 and len(server.behaviour.requests) == 1
    assert backoffs == []  # not retried, so never backed off


def test_unreachable_port_is_unavailable(catalog, backoffs):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    m = make(catalog, f"http://127.0.0.1:{port}/v1", retries=1, backoff=0.25)
    with pytest.raises(SimilarityUnavailableError, match="cannot reach") as err:
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert "2 attempt(s)" in str(err.value)
    assert m.calls == 2 and backoffs == [0.25]


def test_authorization_header_when_key_is_set(server, catalog, monkeypatch):
    monkeypatch.delenv("SALT_TEST_LLM_KEY", raising=False)
    m = make(catalog, server.url, api_key_env="SALT_TEST_LLM_KEY")
    m.distances(CANDIDATES, REQUESTED, INTENT)
    assert "Authorization" not in server.behaviour.requests[0]["headers"]
    monkeypatch.setenv("SALT_TEST_LLM_KEY", "sk-test-123")
    m.distances(CANDIDATES, REQUESTED, "drinking soup")
    assert server.behaviour.requests[1]["headers"]["Authorization"] == "Bearer sk-test-123"


# ---------------------------------------------------------------------- cache and config
def test_cache_hit_makes_no_second_request(server, catalog):
    m = make(catalog, server.url)
    first = m.distances(CANDIDATES, REQUESTED, INTENT)
    # Same intent up to case and spaces, candidates in another order: a hit.
    again = m.distances(list(reversed(CANDIDATES)), REQUESTED, "  Microwaving   SOUP ")
    assert again.tolist() == list(reversed(first.tolist()))
    assert m.calls == 1 and len(server.behaviour.requests) == 1
    m.distances(CANDIDATES, REQUESTED, "drinking soup")  # another intent: a miss
    assert m.calls == 2


def test_no_url_configured_is_config_error(catalog, monkeypatch):
    monkeypatch.delenv("SALT_LLM_URL", raising=False)
    with pytest.raises(SimilarityConfigError, match="SALT_LLM_URL"):
        LLMSimilarity(catalog)
    with pytest.raises(SimilarityConfigError, match="no LLM endpoint configured"):
        LLMSimilarity(catalog, "")


def test_salt_llm_url_env_is_used(server, catalog, monkeypatch):
    monkeypatch.setenv("SALT_LLM_URL", server.url)
    m = LLMSimilarity(catalog, backoff=0.0)
    assert m.endpoint == server.url + "/chat/completions"
    assert m.calls == 0 and server.behaviour.requests == []  # the constructor stays offline
    m.distances(CANDIDATES, REQUESTED, INTENT)
    assert len(server.behaviour.requests) == 1


@pytest.mark.parametrize(
    "kw",
    [
        {"timeout": 0},
        {"timeout": -1.0},
        {"retries": -1},
        {"retries": 1.5},
        {"backoff": -0.1},
        {"model": ""},
    ],
)
def test_bad_settings_are_config_errors(catalog, kw):
    with pytest.raises(SimilarityConfigError):
        LLMSimilarity(catalog, "http://127.0.0.1:9/v1", **kw)


def test_non_http_url_is_config_error(catalog):
    with pytest.raises(SimilarityConfigError, match="http"):
        LLMSimilarity(catalog, "ftp://example.org/v1")


def test_unknown_object_is_invalid_input(server, catalog):
    m = make(catalog, server.url)
    with pytest.raises(InvalidInputError, match="frying_pan"):
        m.distances(["red_mug", "frying_pan"], REQUESTED, INTENT)
    with pytest.raises(InvalidInputError, match="frying_pan"):
        m.distances(["red_mug"], "frying_pan", INTENT)
    with pytest.raises(InvalidInputError, match="frying_pan"):
        m.distances(["frying_pan"], "frying_pan", INTENT)  # nothing to ask, still checked
    assert m.calls == 0


def test_content_parts_with_non_string_text_are_retried_not_raised(server, catalog):
    reply = {"choices": [{"message": {"content": [{"type": "text", "text": None}]}}]}
    server.behaviour.raw = json.dumps(reply).encode()
    m = make(catalog, server.url, retries=1)
    with pytest.raises(SimilarityUnavailableError, match="no message content"):
        m.distances(CANDIDATES, REQUESTED, INTENT)
    assert m.calls == 2


def test_deeply_nested_answer_is_an_unavailable_measure_not_a_crash(server, catalog):
    server.behaviour.answer = "[" * 100000 + "]" * 100000
    m = make(catalog, server.url, retries=0)
    with pytest.raises(SimilarityUnavailableError):
        m.distances(CANDIDATES, REQUESTED, INTENT)


def test_incomplete_answers_are_not_cached_and_notes_reach_the_measure(server, catalog):
    server.behaviour.answer = '["white_teacup"]'
    m = make(catalog, server.url)
    d = m.distances(CANDIDATES, REQUESTED, INTENT)
    assert d.tolist() == [0.0, 2.0, 2.0, 1.0]
    assert any("tied last" in n for n in m.notes)
    m.distances(CANDIDATES, REQUESTED, INTENT)
    assert m.calls == 2  # asked again: an incomplete ranking is not kept


def test_empty_intent_asks_without_the_intent_sentence(server, catalog):
    m = make(catalog, server.url)
    m.distances(CANDIDATES, REQUESTED, "   ")
    prompt = server.behaviour.requests[0]["body"]["messages"][-1]["content"]
    assert "intends" not in prompt and prompt.startswith("Given ")
