"""The goal filter's scheduler (salt_ros.safety.scheduler) under real threads, without ROS.

Protects the runtime promise's bookkeeping: every request answered exactly once and in arrival
order, a full queue answered busy at once while a decision runs, batches of at most ``batch``
with one prefetch each, a person's answer handled only after the decisions opened before it
are published, and every failure of the handler (decide, finish, respond, prefetch) turned
into an answer while the threads go on. A handover whose answer could not be published is
cancelled.
"""

import concurrent.futures
import threading
import time

import pytest

from salt_ros.safety.scheduler import DecisionQueue, Opened


class Recorder:
    """A handler that records what it is asked, in order, and can be told to fail or block."""

    def __init__(self):
        self.log: list[tuple] = []
        self.published: list = []
        self.cancelled: list = []
        self.errors: list[str] = []
        self.lock = threading.Lock()
        self.gate = threading.Event()
        self.gate.set()  # cleared: decide() blocks until it is set again
        self.fail: set[tuple[str, object]] = set()
        self.approve: set = set()  # requests whose decision carries a hand-over

    def _note(self, *what):
        with self.lock:
            self.log.append(what)

    def prefetch(self, requests):
        self._note("prefetch", tuple(requests))
        if ("prefetch", None) in self.fail:
            raise RuntimeError("prefetch broke")

    def decide(self, request, queued):
        self.gate.wait()
        self._note("decide", request)
        if ("decide", request) in self.fail:
            raise ValueError(f"bad {request}")
        handover = f"h-{request}" if request in self.approve else None
        return Opened(request, f"answer-{request}", handover, None)

    def finish(self, opened):
        if ("finish", opened.request) in self.fail:
            raise OSError("publisher gone")
        self.publish(opened.decision)

    def respond(self, answer):
        self._note("respond", answer)
        if ("respond", answer) in self.fail:
            raise KeyError(answer)
        return True, f"done {answer}"

    def failed(self, request, why):
        return f"failed-{request}: {why}"

    def busy(self, request, waiting):
        return f"busy-{request} ({waiting} waiting)"

    def publish(self, decision):
        with self.lock:
            self.published.append(decision)

    def cancel(self, handover):
        self.cancelled.append(handover)

    def end_batch(self):
        self._note("end_batch")

    def answered(self):
        self._note("answered")

    def log_error(self, text):
        self.errors.append(text)


def wait_for(cond, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


@pytest.fixture
def rec():
    return Recorder()


@pytest.fixture
def queue(rec):
    q = DecisionQueue(rec, queue_size=1000, batch=8).start()
    yield q
    rec.gate.set()
    q.close()


def test_every_request_from_many_threads_is_answered_once_in_arrival_order(rec, queue):
    arrived: list[str] = []
    order = threading.Lock()

    def client(k):
        for i in range(50):
            with order:  # the arrival order is the order submit() is called in
                rid = f"r{k}-{i}"
                arrived.append(rid)
                queue.submit(rid)

    threads = [threading.Thread(target=client, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wait_for(lambda: len(rec.published) == 200)
    time.sleep(0.05)
    assert rec.published == [f"answer-{r}" for r in arrived]  # once each, in order
    assert not rec.errors


def test_a_full_queue_is_answered_busy_at_once_while_a_decision_runs(rec):
    q = DecisionQueue(rec, queue_size=3, batch=8).start()
    try:
        rec.gate.clear()  # the decision thread blocks in decide()
        q.submit("a")
        assert wait_for(lambda: q.waiting == 0)  # taken: being decided
        for r in ("b", "c", "d"):
            q.submit(r)
        q.submit("e")  # three waiting: no room
        q.submit("f")
        assert wait_for(lambda: len(rec.published) == 2)
        assert rec.published == ["busy-e (3 waiting)", "busy-f (3 waiting)"]
        assert q.busy_answers == 2
        rec.gate.set()
        assert wait_for(lambda: len(rec.published) == 6)
        assert rec.published[2:] == ["answer-a", "answer-b", "answer-c", "answer-d"]
    finally:
        rec.gate.set()
        q.close()


def test_batches_hold_at_most_batch_requests_with_one_prefetch_each(rec, queue):
    rec.gate.clear()
    queue.submit("first")
    assert wait_for(lambda: queue.waiting == 0)
    for i in range(20):
        queue.submit(i)
    rec.gate.set()
    assert wait_for(lambda: len(rec.published) == 21)
    prefetches = [e[1] for e in rec.log if e[0] == "prefetch"]
    assert prefetches == [("first",), tuple(range(8)), tuple(range(8, 16)), tuple(range(16, 20))]
    assert [e[0] for e in rec.log].count("end_batch") == 4
    # within a batch: one prefetch, then the decisions in order, then the end
    i = rec.log.index(("prefetch", tuple(range(8))))
    assert [e[1] for e in rec.log[i + 1 : i + 9]] == list(range(8))
    assert rec.log[i + 9] == ("end_batch",)


def test_an_answer_waits_for_the_decisions_opened_before_it(rec, queue):
    rec.gate.clear()
    queue.submit("blocker")
    assert wait_for(lambda: queue.waiting == 0)
    queue.submit("before")
    done = concurrent.futures.Future()
    queue.submit_answer("yes", done)
    queue.submit("after")
    rec.gate.set()
    assert done.result(10) == (True, "done yes")
    assert wait_for(lambda: len(rec.published) == 3)
    # "before" is decided and published before the answer is handled, "after" only then
    i_respond = rec.log.index(("respond", "yes"))
    assert ("decide", "before") in rec.log[:i_respond]
    assert ("decide", "after") in rec.log[i_respond:]
    assert rec.published == ["answer-blocker", "answer-before", "answer-after"]
    assert rec.log[i_respond + 1] == ("answered",)


def test_failures_of_the_handler_become_answers_and_the_threads_go_on(rec, queue):
    rec.fail |= {("decide", "x"), ("finish", "y"), ("respond", "no"), ("prefetch", None)}
    rec.approve.add("y")
    rec.gate.clear()
    queue.submit("blocker")
    assert wait_for(lambda: queue.waiting == 0)
    for r in ("x", "y", "z"):
        queue.submit(r)
    done = concurrent.futures.Future()
    queue.submit_answer("no", done)
    rec.gate.set()
    ok, message = done.result(10)
    assert not ok and "KeyError" in message
    assert wait_for(lambda: len(rec.published) == 4)
    assert rec.published[0] == "answer-blocker"
    assert rec.published[1].startswith("failed-x: the request could not be checked (ValueError")
    assert rec.published[1].endswith("nothing executed")
    assert rec.published[2].startswith("failed-y: the request could not be answered (OSError")
    assert rec.published[3] == "answer-z"
    assert rec.cancelled == ["h-y"]  # the executor may have taken it: stopped
    assert any(e.startswith("prefetch failed: RuntimeError") for e in rec.errors)
    queue.submit("later")  # still deciding
    assert wait_for(lambda: rec.published[-1:] == ["answer-later"])


def test_an_answer_completed_elsewhere_is_not_completed_twice(rec, queue):
    done = concurrent.futures.Future()
    done.set_result((False, "timed out at the caller"))
    queue.submit_answer("late", done)  # set_result again would raise InvalidStateError
    queue.submit("next")
    assert wait_for(lambda: rec.published == ["answer-next"])
    assert done.result() == (False, "timed out at the caller") and not rec.errors


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="queue_size and batch"):
        DecisionQueue(Recorder(), queue_size=0)


def test_run_decides_on_the_calling_thread_what_its_idle_step_took_in(rec):
    """The node's mode: the thread that spins (here: ``idle``) takes requests and decides."""
    q = DecisionQueue(rec, queue_size=3, batch=8).start(decisions=False)
    deciders: set[int] = set()
    decide = rec.decide

    def noting_decide(request, queued):
        deciders.add(threading.get_ident())
        return decide(request, queued)

    rec.decide = noting_decide
    arrivals = [["a", "b"], [], ["c", "d", "e", "f", "g"], [], ["ans"]]
    done = concurrent.futures.Future()
    calls = []

    def idle():  # what one spin of an executor would take in
        calls.append(len(rec.published))
        if arrivals:
            for rid in arrivals.pop(0):
                if rid == "ans":
                    q.submit_answer("ans", done)
                else:
                    q.submit(rid)
            return True
        time.sleep(0.01)
        return not (done.done() and wait_for(lambda: len(rec.published) == 7, 0.0))

    try:
        q.run(idle)  # returns once idle says so
        assert deciders == {threading.get_ident()}
        # a..e decided (3 fit the queue at once: f, g answered busy by the busy thread)
        assert wait_for(lambda: len(rec.published) == 7)
        decided = [p for p in rec.published if p.startswith("answer-")]
        assert decided == ["answer-a", "answer-b", "answer-c", "answer-d", "answer-e"]
        assert sorted(p for p in rec.published if p.startswith("busy-")) == [
            "busy-f (3 waiting)",
            "busy-g (3 waiting)",
        ]
        assert done.result(1) == (True, "done ans")
        assert calls[0] == 0 and len(calls) >= 5  # idle only while nothing waited
    finally:
        q.close()


def test_run_ends_when_the_queue_is_closed(rec):
    q = DecisionQueue(rec, queue_size=3).start(decisions=False)

    def idle():
        q.close()
        return True

    t = threading.Thread(target=q.run, args=(idle,))
    t.start()
    t.join(5)
    assert not t.is_alive()
