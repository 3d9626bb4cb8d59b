"""The goal filter's request scheduler, without ROS: one decision thread, batches, busy answers.

Goal requests and a person's answers to suggestions are taken in arrival order by one decision
thread. A batch is everything waiting (up to ``batch``): the handler may prefetch the requests'
values in one monitor call, then each request is decided in turn as if alone and its hand-over
(if approved) sent without waiting; the hand-overs are then confirmed and the answers published
in order. An answer to a suggestion is handled in its turn: the decisions opened before it are
finished first, so a person's accept never overtakes a request sent before it. A request that
finds ``queue_size`` requests waiting is answered at once, by a thread of its own, as busy.

The decisions run on a thread of the queue's own (:meth:`start`), or on the caller's
(:meth:`run`) with an ``idle`` step called whenever nothing waits: the node passes one that
spins its rclpy executor, so the thread that takes a request or a peer's answer is the one that
decides on it, and no decision waits for another thread to hand it the interpreter.

Every request gets exactly one answer, whatever the handler raises: a decision that fails
becomes the handler's ``failed`` answer, a hand-over whose confirmation fails is cancelled and
answered as failed, and an answer to a suggestion always completes its future. The node
(:mod:`salt_ros.ros.nodes.goal_filter`) converts messages and implements :class:`Handler`; the
rules are tested here under real threads (``test/test_scheduler.py``).
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

#: Requests decided at one state, with one prefetch call, at most.
BATCH = 64


@dataclass
class Opened:
    """A decided request, its hand-over (None unless approved) and its stage times."""

    request: Any
    decision: Any
    handover: Any = None
    stamps: tuple | None = None


class Completable(Protocol):
    """A future the answer to a suggestion completes (rclpy's or concurrent.futures')."""

    def done(self) -> bool:
        """Whether a result was set."""

    def set_result(self, result) -> None:
        """Set the result (once)."""


class Handler(Protocol):
    """What the scheduler asks of its owner (the node): from the decision thread unless noted."""

    def prefetch(self, requests: list) -> None:
        """Prepare a batch's requests (one monitor call for all); may raise."""

    def decide(self, request, queued: float) -> Opened:
        """Decide one request and send its hand-over if approved; may raise."""

    def finish(self, opened: Opened) -> None:
        """Confirm a decision's hand-over and publish its answer; may raise."""

    def respond(self, answer) -> tuple[bool, str]:
        """Handle a person's answer to a suggestion: (ok, message); may raise."""

    def failed(self, request, why: str):
        """The answer to a request whose decision could not be made (never raises)."""

    def busy(self, request, waiting: int):
        """The answer to a request with no room (called from the busy thread)."""

    def publish(self, decision) -> None:
        """Send an answer (from either thread)."""

    def cancel(self, handover) -> None:
        """Cancel a hand-over that may have been taken."""

    def end_batch(self) -> None:
        """A batch is done (forget its prefetched values)."""

    def answered(self) -> None:
        """An answer to a suggestion was completed (wake whoever sends it)."""

    def log_error(self, text: str) -> None:
        """Report a failure that was turned into an answer."""


@dataclass
class _Item:
    message: Any
    queued: float = 0.0  # time.perf_counter() when it arrived (requests)
    done: Completable | None = None  # set for answers to suggestions


class DecisionQueue:
    """One decision thread over a queue of requests and answers, and one busy-answer thread."""

    def __init__(self, handler: Handler, queue_size: int, batch: int = BATCH):
        if queue_size < 1 or batch < 1:
            raise ValueError(f"queue_size and batch must be >= 1, got {queue_size}, {batch}")
        self.handler, self.queue_size, self.batch = handler, queue_size, batch
        self.busy_answers = 0  # requests answered busy since the last read (diagnostics)
        self._waiting: collections.deque[_Item] = collections.deque()
        self._wake = threading.Condition()
        self._busy: collections.deque = collections.deque()
        self._busy_wake = threading.Condition()
        self._closed = False
        self._idle: Callable[[], bool] | None = None
        self._threads = [
            threading.Thread(target=self._decide_loop, name="decisions", daemon=True),
            threading.Thread(target=self._busy_loop, name="busy", daemon=True),
        ]

    def start(self, decisions: bool = True) -> DecisionQueue:
        """Start the busy thread, and the decision thread unless :meth:`run` will decide."""
        for t in self._threads if decisions else self._threads[1:]:
            t.start()
        return self

    def run(self, idle: Callable[[], bool]) -> None:
        """Decide in the calling thread until ``idle`` returns False or the queue is closed.

        ``idle`` is called whenever nothing waits; it should block briefly for new work (what
        it runs may submit requests and answers) and return whether to go on.
        """
        self._idle = idle
        self._decide_loop()

    def close(self, timeout: float = 5.0) -> None:
        """Stop taking work; the threads end after what they are doing (for tests)."""
        self._closed = True
        for cond in (self._wake, self._busy_wake):
            with cond:
                cond.notify_all()
        for t in self._threads:
            if t.is_alive() and t is not threading.current_thread():
                t.join(timeout)

    @property
    def waiting(self) -> int:
        """Requests and answers waiting for the decision thread."""
        return len(self._waiting)

    def submit(self, request) -> None:
        """Queue a request, or have it answered busy at once if the queue is full.

        Never blocks on a decision: the thread that takes requests stays free.
        """
        with self._wake:
            waiting = len(self._waiting)
            if waiting < self.queue_size:
                self._waiting.append(_Item(request, time.perf_counter()))
                self._wake.notify()
                return
        with self._busy_wake:
            self._busy.append((request, waiting))
            self._busy_wake.notify()

    def submit_answer(self, answer, done: Completable) -> None:
        """Queue a person's answer to a suggestion; ``done`` gets (ok, message) in its turn.

        Answers are never refused for room: each refers to a suggestion already made.
        """
        with self._wake:
            self._waiting.append(_Item(answer, done=done))
            self._wake.notify()

    # ---------------------------------------------------------------- the decision thread
    def _take(self) -> list[_Item] | None:
        if self._idle is not None:
            while True:
                with self._wake:
                    if self._closed:
                        return None
                    if self._waiting:
                        return self._pop_batch()
                if not self._idle():  # outside the lock: what it runs may submit
                    return None
        with self._wake:
            while not self._waiting and not self._closed:
                self._wake.wait()
            if self._closed:
                return None
            return self._pop_batch()

    def _pop_batch(self) -> list[_Item]:
        """Up to ``batch`` waiting items, oldest first (with ``_wake`` held)."""
        n = min(self.batch, len(self._waiting))
        return [self._waiting.popleft() for _ in range(n)]

    def _decide_loop(self) -> None:
        h = self.handler
        while (batch := self._take()) is not None:
            try:
                h.prefetch([i.message for i in batch if i.done is None])
            except Exception as exc:  # noqa: BLE001 - each request then asks on its own
                h.log_error(f"prefetch failed: {type(exc).__name__}: {exc}")
            opened: list[Opened] = []
            for item in batch:
                if item.done is not None:  # an answer to a suggestion: in its turn
                    self._finish_all(opened)
                    self._respond(item)
                else:
                    opened.append(self._decide(item))
            self._finish_all(opened)
            try:
                h.end_batch()
            except Exception as exc:  # noqa: BLE001 - the thread must go on
                h.log_error(f"end of batch failed: {type(exc).__name__}: {exc}")

    def _decide(self, item: _Item) -> Opened:
        """One request's decision; a bug becomes its failed answer (nothing executed)."""
        try:
            return self.handler.decide(item.message, item.queued)
        except Exception as exc:  # noqa: BLE001 - a bug must not lose the answer or stop
            self.handler.log_error(f"decision failed: {type(exc).__name__}: {exc}")
            why = (
                f"the request could not be checked ({type(exc).__name__}: {exc}); nothing executed"
            )
            return Opened(item.message, self.handler.failed(item.message, why))

    def _finish_all(self, opened: list[Opened]) -> None:
        """Confirm the hand-overs of decided requests and publish their answers, in order."""
        h = self.handler
        for op in opened:
            try:
                h.finish(op)
            except Exception as exc:  # noqa: BLE001 - the answer must still go out
                h.log_error(f"answer failed: {type(exc).__name__}: {exc}")
                if op.handover is not None:  # the executor may have taken it: stop it
                    try:
                        h.cancel(op.handover)
                    except Exception as cancel_exc:  # noqa: BLE001
                        h.log_error(f"cancel failed: {type(cancel_exc).__name__}: {cancel_exc}")
                why = f"the request could not be answered ({type(exc).__name__}: {exc})"
                try:
                    h.publish(h.failed(op.request, f"{why}; nothing executed"))
                except Exception as pub_exc:  # noqa: BLE001 - nothing more can be done
                    h.log_error(f"failed answer lost: {type(pub_exc).__name__}: {pub_exc}")
        opened.clear()

    def _respond(self, item: _Item) -> None:
        """A person's answer: handled, and its future completed exactly once."""
        result = (False, "the answer could not be handled")
        try:
            result = self.handler.respond(item.message)
        except Exception as exc:  # noqa: BLE001 - the caller must get an answer
            self.handler.log_error(f"answer to a suggestion failed: {type(exc).__name__}: {exc}")
            result = (False, f"the answer could not be handled ({type(exc).__name__}: {exc})")
        finally:
            if not item.done.done():
                item.done.set_result(result)
            try:
                self.handler.answered()
            except Exception as exc:  # noqa: BLE001
                self.handler.log_error(f"wake-up failed: {type(exc).__name__}: {exc}")

    # ---------------------------------------------------------------- the busy thread
    def _busy_loop(self) -> None:
        """Answers the requests that found the queue full, in order."""
        h = self.handler
        while True:
            with self._busy_wake:
                while not self._busy and not self._closed:
                    self._busy_wake.wait()
                if self._closed:
                    return
                request, waiting = self._busy.popleft()
            try:
                h.publish(h.busy(request, waiting))
                self.busy_answers += 1
            except Exception as exc:  # noqa: BLE001 - a bug must not stop the busy answers
                h.log_error(f"busy answer failed: {type(exc).__name__}: {exc}")
