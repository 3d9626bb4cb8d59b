"""goal_filter: answers every goal request with a checked decision; executes only checked goals.

Subscribes goal_request (and goal_pose, a viewer's PoseStamped goal), decides with the core
GoalFilter (continuous Gaussian search over the reach_avoid_monitor's evaluate_goals), publishes
suggestion, serves respond for the person's answer, and hands approved goals to the
policy_executor's execute_goal action (names relative to the graph's namespace, /salt by
default), signed and with a deadline (salt_ros.safety.handover). A hand-over
that is not confirmed in time is answered UNAVAILABLE ("nothing executed"): the executor
refuses the goal after its deadline, and a confirmation that still arrives later is cancelled
at once. The decision rules live in salt_ros.safety.goal_filter.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import statistics
import threading
import time
import uuid
from collections.abc import Callable

import torch
from action_msgs.msg import GoalInfo
from action_msgs.srv import CancelGoal
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import GoalRelease, GoalRequest, GoalSuggestion
from salt_msgs.srv import EvaluateGoals, RespondToSuggestion
from unique_identifier_msgs.msg import UUID

from salt_ros.core.errors import InvalidInputError
from salt_ros.ros import interfaces as names
from salt_ros.ros import trace
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    STOP_POLL_S,
    Needs,
    ParameterError,
    QuickLog,
    declare,
    declare_env,
    declare_handover_secret,
    declare_state_timeout,
    declare_threshold,
    diagnostics,
    non_negative,
    positive,
    run,
    server_of,
    spin,
)
from salt_ros.ros.conversions import (
    decision_to_msg,
    request_from_msg,
    request_from_pose,
    request_to_msg,
)
from salt_ros.safety.goal_filter import (
    Decision,
    Evaluation,
    EvaluatorUnavailableError,
    FilterConfig,
    GoalFilter,
    Status,
    goal_tensor,
    id_problem,
)
from salt_ros.safety.goal_search import ContinuousSearchConfig
from salt_ros.safety.handover import Release, Ticket, sign
from salt_ros.safety.scheduler import DecisionQueue, Opened
from salt_ros.similarity import MEASURES, SimilarityConfigError, measure_for_env


def declare_similarity(node: Node, env):
    """The ``similarity.*`` parameters and the measure they select (ParameterError if unusable)."""

    def one_of(value):
        return None if value in MEASURES else f"must be one of {', '.join(MEASURES)}"

    name = declare(node, "similarity.measure", "euclidean", "measure of goal similarity", one_of)
    catalog = declare(node, "similarity.catalog", "", "object catalog YAML ('' = shipped)")
    sirl = declare(node, "similarity.sirl_model", "", "SIRL encoder .pt ('' = shipped)")
    cosine = declare(
        node, "similarity.cosine_model_path", "", "sentence model folder ('' = packaged)"
    )
    llm = {
        "url": declare(node, "similarity.llm.url", "", "chat-completions base URL"),
        "model": declare(node, "similarity.llm.model", "gpt-4o", "LLM model name"),
        "api_key_env": declare(
            node, "similarity.llm.api_key_env", "OPENAI_API_KEY", "env var holding the key"
        ),
        "timeout": declare(
            node,
            "similarity.llm.timeout",
            10.0,
            "s per LLM attempt",
            positive,
            bounds=(0.01, 600.0),
        ),
        "retries": declare(
            node, "similarity.llm.retries", 2, "LLM retries", non_negative, bounds=(0, 20)
        ),
        "backoff": declare(
            node, "similarity.llm.backoff", 0.5, "s before the first retry, doubled", non_negative
        ),
    }
    options = {"cosine_model_path": cosine or None, "sirl_model": sirl or None}
    if name == "llm":
        options["llm"] = llm
    try:
        return measure_for_env(env, name, catalog or None, **options)
    except SimilarityConfigError as exc:
        raise ParameterError(f"similarity.measure {name!r}: {exc}") from exc


#: s the executor's answer to a hand-over may take to travel back after its deadline.
HANDOVER_SLACK = 0.5


@dataclasses.dataclass
class _Handover:
    """A goal sent to the executor, awaiting its answer."""

    future: Future
    goal_id: UUID
    done: threading.Event
    give_up: float  # time.monotonic() of the deadline plus HANDOVER_SLACK
    #: Sent held (run only once released): what it names, (request id, kind, position,
    #: object id), and the state stamp it was admitted at; None when sent to run at once.
    held: tuple | None = None


class MonitorInProcess:
    """A reach_avoid_monitor node in this process, asked by a function call.

    filter_with_monitor: the same rules as its evaluate_goals service, without DDS.
    """

    peers: tuple = ()  # nothing to discover

    def __init__(self, monitor_node):
        self.node = monitor_node

    def up(self) -> bool:
        """Always: it lives and dies with this process."""
        return True

    def ready(self) -> bool:
        """Always (see ``up``)."""
        return True

    def pin(self) -> tuple[int | None, Callable[[], None] | None]:
        """Take a waiting state: the stamp of the state evaluations will now use (or None).

        Known before any value is, so a goal can be handed over held while its value is
        computed; ``values(..., take_state=False)`` then keeps to that state. Also returns
        what publishes the active goal's value at a state just taken (None: none taken), for
        the caller to run once the hand-over is on its way.
        """
        report = self.node.take_waiting_state(report=False)
        sample = self.node.values.sample
        return (None if sample is None or sample.done else int(sample.stamp_ns)), report

    def values(
        self, goals: torch.Tensor, max_state_age: float, take_state: bool = True
    ) -> Evaluation:
        """Values of goals [M, goal_dim] at its newest state (EvaluatorUnavailableError: why).

        ``take_state=False``: at the state it holds, without taking one that waits (``pin``).
        """
        try:
            return self.node.evaluate(goals, max_state_age, take_state)
        except EvaluatorUnavailableError as exc:
            raise EvaluatorUnavailableError(f"reach_avoid_monitor: {exc}") from exc


class MonitorService:
    """The evaluate_goals service of a reach_avoid_monitor in another process.

    Its waits spin the filter's executor, out of the decision's budget for waiting on peers.
    """

    def __init__(self, filt: GoalFilterNode, callback_group):
        self.filt = filt
        self.client = filt.create_client(
            EvaluateGoals, names.EVALUATE_GOALS, callback_group=callback_group
        )
        self.peers = (server_of(self.client, "reach_avoid_monitor"),)

    def up(self) -> bool:
        """Whether the service is there now."""
        return self.client.service_is_ready()

    def ready(self) -> bool:
        """Whether the service is there, waiting once for its first discovery."""
        return self.filt.found("reach_avoid_monitor", self.client)

    def pin(self) -> tuple[None, None]:
        """None: which state the service will answer at is known only from its answer."""
        return None, None

    def values(
        self, goals: torch.Tensor, max_state_age: float, take_state: bool = True
    ) -> Evaluation:
        """Values of goals [M, goal_dim] at the monitor's latest state, over its service.

        ``take_state`` has no say here: the service always answers at its newest state.
        """
        filt = self.filt
        req = EvaluateGoals.Request(
            goals=goals.reshape(-1).tolist(),  # floats at once (iterating makes a tensor each)
            goal_dim=filt.goal_dim,
            max_state_age=max_state_age,
        )
        done = threading.Event()
        trace.point("filter_monitor_call")
        future = self.client.call_async(req)
        future.add_done_callback(lambda _: (trace.point("filter_monitor_answer"), done.set()))
        if not filt.wait_for(done.is_set, filt.wait_left()):
            self.client.remove_pending_request(future)
            if filt.stopping():
                raise EvaluatorUnavailableError("goal_filter is stopping")
            # Silent for a whole timeout: not asked again in this batch (one wait, not one
            # per request), asked afresh in the next.
            filt.silent = f"reach_avoid_monitor did not answer within {filt.service_timeout} s"
            raise EvaluatorUnavailableError(filt.silent)
        trace.point("filter_monitor_resume")
        resp = future.result()
        if filt.wait_until is not None:  # it answered: only silence is budgeted, not work
            filt.begin_wait()
        if resp is None or not resp.ok:
            raise EvaluatorUnavailableError(
                f"reach_avoid_monitor: {resp.message if resp else 'no response'}"
            )
        return Evaluation(
            torch.tensor(list(resp.values)),
            resp.state_age,
            Time.from_msg(resp.state_stamp).nanoseconds,
            resp.monitor or "salt",
            resp.approve_threshold,
            resp.suggest_threshold,
            resp.operating_point,
            bool(resp.baseline),
        )


class GoalFilterNode(SaltNode):
    """The goal filter node."""

    def __init__(self, local_monitor=None):
        """``local_monitor``: a reach_avoid_monitor node in this process, asked directly."""
        super().__init__("goal_filter", namespace=names.NAMESPACE)
        env = declare_env(self)
        try:
            search = ContinuousSearchConfig(
                samples=declare(
                    self,
                    "search.samples",
                    100,
                    "candidates per round",
                    positive,
                    bounds=(1, 100000),
                ),
                sigma2=declare(
                    self,
                    "search.sigma2",
                    0.1,
                    "initial variance, m^2",
                    positive,
                    bounds=(1e-6, 100.0),
                ),
                max_rounds=declare(
                    self,
                    "search.max_rounds",
                    6,
                    "variance doublings",
                    positive,
                    bounds=(1, 30),
                ),
                threshold=declare_threshold(self),
                one_call=declare(
                    self, "search.one_call", True, "every round's candidates in one monitor call"
                ),
                inset=declare(
                    self,
                    "search.inset",
                    0.0,
                    "m: propose a continuous goal this far inside the predicted safe set (the "
                    "suggestion threshold holds for the setting it was calibrated with)",
                    bounds=(0.0, 100.0),
                ),
            )
            cfg = FilterConfig(
                state_timeout=declare_state_timeout(self),
                suggestion_ttl=declare(
                    self,
                    "suggestion_ttl",
                    30.0,
                    "s a suggestion awaits an answer",
                    positive,
                    bounds=(0.1, 3600.0),
                ),
                search=search,
                seed=declare(self, "seed", 0, "seed of the goal sampler"),
                world_frame=declare(
                    self, "world_frame", "world", "the frame goal positions must be given in"
                ),
            )
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self.handover_timeout = declare(
            self,
            "handover_timeout",
            1.0,
            "s the executor has to take a goal",
            positive,
            bounds=(0.01, 60.0),
            live=lambda v: setattr(self, "handover_timeout", v),
        )
        self.queue_size = declare(
            self,
            "queue_size",
            200,
            "requests waiting for a decision at most; more are answered UNAVAILABLE (busy)",
            positive,
            bounds=(1, 100000),
        )
        self.late_cancelled = 0
        # each decision's line: rclpy's own logger spends up to 1 ms finding its caller
        self.log = QuickLog(self)
        self.core_lock = threading.Lock()  # the core decides one thing at a time
        self.pub_lock = threading.Lock()
        self.seen_ready: set[str] = set()
        # At most one service_timeout of silence per decision (a discovery wait and the wait
        # for the monitor's next answer share it; each answer restarts it), and none more in
        # a batch once the monitor stayed silent in it.
        self.wait_until: float | None = None  # time.monotonic() past which nothing waits
        self.silent: str | None = None  # why the monitor is taken as silent for this batch
        self.stages: collections.deque = collections.deque(maxlen=1000)  # per-decision ms
        self.intake: collections.deque = collections.deque(maxlen=1000)  # request stamp -> here
        self.service_timeout = declare(
            self,
            "service_timeout",
            1.0,
            "s to wait for the monitor",
            positive,
            bounds=(0.01, 60.0),
            live=lambda v: setattr(self, "service_timeout", v),
        )
        self.measure = declare_similarity(self, env)
        self.secret = declare_handover_secret(self)
        self.core = GoalFilter(env, cfg, similarity=self.measure)
        self.goal_dim = env.goal_space.dim
        self.serial = MutuallyExclusiveCallbackGroup()
        intake = MutuallyExclusiveCallbackGroup()  # only queues requests: never waits
        io = ReentrantCallbackGroup()
        # How the monitor is asked, chosen once: in this process or over its service
        self.monitor = (
            MonitorInProcess(local_monitor)
            if local_monitor is not None
            else MonitorService(self, callback_group=io)
        )
        # The action's own send_goal and cancel_goal services, not an rclpy ActionClient: the
        # filter needs neither feedback nor status, and a client decodes every status message
        # (each lists every goal the executor keeps), in Python, on the thread that takes
        # requests. The executor serves the action as usual to any other client.
        self.exec_client = self.create_client(
            ExecuteGoal.Impl.SendGoalService,
            f"{names.EXECUTE_GOAL}/_action/send_goal",
            qos_profile=names.HANDOVER,
            callback_group=io,
        )
        self.cancel_client = self.create_client(
            CancelGoal, f"{names.EXECUTE_GOAL}/_action/cancel_goal", callback_group=io
        )
        self.release_pub = self.create_publisher(GoalRelease, names.RELEASE_GOAL, names.RELEASES)
        self.release_topic = self.release_pub.topic_name
        self.held_sent = self.held_run = 0
        self.pub = self.create_publisher(GoalSuggestion, names.SUGGESTION, names.SUGGESTIONS)
        self.diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.create_subscription(
            GoalRequest, names.GOAL_REQUEST, self.on_request, names.REQUESTS, callback_group=intake
        )
        # A viewer's goal tool (RViz, Foxglove: PoseStamped): request ids goal_pose-1, -2, ...
        self.poses = 0
        self.create_subscription(
            PoseStamped, names.GOAL_POSE, self.on_goal_pose, 10, callback_group=intake
        )
        self.create_service(
            RespondToSuggestion, names.RESPOND, self.on_respond, callback_group=self.serial
        )
        self.create_timer(1.0, self.publish_diagnostics, callback_group=io)
        Needs(
            self,
            dict([*self.monitor.peers, server_of(self.exec_client, "policy_executor", "action")]),
            "every request is answered UNAVAILABLE and nothing is executed",
            group=io,
        )
        self.decisions = 0
        self.last_ms = float("nan")
        self.last_age = float("nan")
        self.monitor_ms = 0.0
        self.nudge = self.create_guard_condition(lambda: None)
        self.prefetched = None  # (values by goal, evaluation, time) of the batch's one call
        # The queue, batches, busy answers and hand-over order (salt_ros.safety.scheduler):
        # this node only converts messages and talks to its peers. Its decisions run on the
        # thread that spins the executor (spin_in), and their waits for a peer spin it too: a
        # request or an answer is taken and decided on by one thread, with no hand-off
        # between threads (each cost 0.3-1.2 ms while the other thread still held the GIL:
        # bench/graph_latency.py --trace, docs/graph.md).
        self.queue = DecisionQueue(self, self.queue_size).start(decisions=False)
        self._executor = None  # set by spin_in
        self._stop = None

    def spin_in(self, executor, stop) -> None:
        """Spin ``executor`` and decide, in this thread, until a stop is requested."""
        self._executor, self._stop = executor, stop
        spin(executor, stop, drive=self.queue.run)

    def stopping(self) -> bool:
        """Whether the node was asked to stop (a wait for a peer then ends)."""
        return self._stop is not None and self._stop.requested

    def wait_for(self, ready, timeout: float, poll: float | None = None) -> bool:
        """Spin the executor until ``ready()``, ``timeout`` s pass or a stop; True if ready.

        ``poll`` bounds each spin for a condition that no callback signals (discovery).
        """
        end = time.monotonic() + timeout
        while not ready():
            left = end - time.monotonic()
            if left <= 0 or self.stopping():
                return False
            # bounded, so that a stop request is seen within STOP_POLL_S as in the idle spin
            self._executor.spin_once(timeout_sec=min(left, poll or STOP_POLL_S))
        return True

    def begin_wait(self) -> None:
        """Start a decision's budget for waiting on peers: one ``service_timeout`` in all."""
        self.wait_until = time.monotonic() + self.service_timeout

    def wait_left(self) -> float:
        """Seconds the current decision may still wait for a peer (its budget's rest)."""
        if self.wait_until is None:
            return self.service_timeout
        return max(0.0, self.wait_until - time.monotonic())

    def found(self, peer: str, client) -> bool:
        """Whether a peer's service is up: a cheap check, with one wait for its first discovery.

        Discovery of a peer can lag its start by a moment: that is waited for once, out of the
        decision's budget (a peer never found leaves no budget for another wait; one found
        ended its silence, as an answer does).
        """
        up = client.service_is_ready()
        if not up and peer not in self.seen_ready and self.wait_left() > 0:
            up = self.wait_for(client.service_is_ready, self.wait_left(), poll=0.05)
            if up and self.wait_until is not None:
                self.begin_wait()
        if up:
            self.seen_ready.add(peer)
        return up

    def evaluate(self, goals: torch.Tensor, take_state: bool = True) -> Evaluation:
        """Values of candidate goals at the monitor's latest state.

        From the batch's one call when it holds them all and is young, else a call of their own
        (``take_state=False``: at the state a monitor in this process holds, see ``pin``).
        """
        cached = self.from_prefetch(goals)
        if cached is not None:
            return cached
        return self.call_monitor(goals, take_state)

    def from_prefetch(self, goals: torch.Tensor) -> Evaluation | None:
        """The batch's prefetched values of ``goals``, with the state's age now; or None."""
        pre = self.prefetched
        if pre is None:
            return None
        values, ev, at = pre
        age = ev.state_age + (time.perf_counter() - at)
        if age > self.core.config.state_timeout / 2:  # too old: ask afresh
            return None
        try:
            v = [values[tuple(row)] for row in goals.reshape(goals.shape[0], -1).tolist()]
        except KeyError:
            return None
        return dataclasses.replace(ev, values=torch.tensor(v), state_age=age)

    def prefetch(self, msgs: list[GoalRequest]) -> None:
        """One monitor call for the requested goals of a whole batch (decided at one state)."""
        with self.core_lock:
            self._prefetch(msgs)

    def _prefetch(self, msgs: list[GoalRequest]) -> None:
        self.prefetched = None
        goals = []
        for msg in msgs:
            try:
                goals.append(goal_tensor(self.core.env, request_from_msg(msg)).reshape(-1))
            except InvalidInputError:
                continue  # INVALID without evaluation
        unique = {tuple(g.tolist()): g for g in goals}
        if len(msgs) < 2 or not unique:
            return
        stack = torch.stack(list(unique.values()))
        self.begin_wait()
        try:
            ev = self.call_monitor(stack)
        except EvaluatorUnavailableError:
            return  # each request then asks on its own and gets its own answer
        values = dict(zip(unique, ev.values.tolist(), strict=True))
        self.prefetched = (values, ev, time.perf_counter())

    def call_monitor(self, goals: torch.Tensor, take_state: bool = True) -> Evaluation:
        """Ask the monitor for the values of candidate goals at its latest state."""
        if self.silent is not None:
            raise EvaluatorUnavailableError(f"{self.silent} (asked once for this batch)")
        if not self.monitor.ready():
            raise EvaluatorUnavailableError("reach_avoid_monitor is not available")
        t0 = time.perf_counter()
        ev = self.monitor.values(goals, self.core.config.state_timeout, take_state)
        self.last_age = ev.state_age
        self.monitor_ms += 1e3 * (time.perf_counter() - t0)
        return ev

    def on_request(self, msg: GoalRequest) -> None:
        """Queue a request for a decision, or answer at once that there is no room."""
        trace.point("filter_take")
        stamp = Time.from_msg(msg.header.stamp).nanoseconds
        if stamp > 0:  # the client's stamp: transport and intake delay, same-clock hosts only
            self.intake.append(1e-6 * (self.get_clock().now().nanoseconds - stamp))
        self.queue.submit(msg)

    def on_goal_pose(self, msg: PoseStamped) -> None:
        """A goal from a viewer's goal tool: a continuous request with the next goal_pose id."""
        self.poses += 1
        self.on_request(request_from_pose(msg, f"goal_pose-{self.poses}"))

    # ------------------------------------- the scheduler's Handler (on the thread that spins)
    def failed(self, msg: GoalRequest, why: str) -> Decision:
        """The answer to a request whose decision could not be made."""
        return self.core.failed(request_from_msg(msg), why)

    def busy(self, msg: GoalRequest, waiting: int) -> Decision:
        """The answer to a request with no room (the busy thread; only the id registry)."""
        return self.core.busy(request_from_msg(msg), waiting)

    def end_batch(self) -> None:
        """Forget the batch's prefetched values and its budget for waiting on the monitor."""
        self.prefetched = None
        self.silent = self.wait_until = None

    def answered(self) -> None:
        """Wake the executor to send the answer to /salt/respond."""
        self.nudge.trigger()

    def log_error(self, text: str) -> None:
        """A failure the scheduler turned into an answer."""
        self.log.error(text)

    def decide(self, msg: GoalRequest, queued: float) -> Opened:
        """Decide on one request and send its hand-over if approved; never raises on content.

        Returns what ``finish`` needs to confirm and publish the answer.
        """
        trace.point("filter_decide")
        t0 = time.perf_counter()
        request = request_from_msg(msg)
        self.monitor_ms = 0.0
        self.begin_wait()
        held = None
        with self.core_lock:
            if not self.found("policy_executor", self.exec_client):
                # Never approve what nobody can execute: the suggestion would promise motion.
                missing = ["policy_executor"]
                if not self.monitor.up():
                    missing.insert(0, "reach_avoid_monitor")
                decision = self.core.unavailable(request, missing)
            else:
                held = self.hold(request)
                evaluate = self.evaluate
                if held is not None:  # keep to the state the held goal was admitted at
                    evaluate = functools.partial(self.evaluate, take_state=False)
                decision = self.core.decide(request, evaluate)
        trace.point("filter_decided")
        t1 = time.perf_counter()
        handover = None
        if decision.status == Status.APPROVED:
            # APPROVED promises execution: publish it only once the executor took the goal.
            if held is not None and held.held == self.held_key(decision):
                handover = held  # released once the approval is published (finish)
            else:
                if held is not None:
                    self.drop(held)
                handover = self.send_goal(decision)
        elif held is not None:
            self.drop(held)  # never released: dropped without touching the running goal
        return Opened(msg, decision, handover, (queued, t0, t1, self.monitor_ms))

    def hold(self, request) -> _Handover | None:
        """Hand the requested goal over held, before its value is known; None if not now.

        Only with a monitor in this process (which tells the state its values will be at
        before computing them) and an executor that hears releases; only a well-formed goal.
        The executor admits it as usual but runs it only on ``release``.
        """
        if self.release_pub.get_subscription_count() < max(
            1, self.count_subscribers(self.release_topic)
        ):
            return None  # the executor may not hear the release yet (discovery is per pair)
        if self.prefetched is not None:
            stamp, report = self.prefetched[1].state_stamp_ns, None
        else:
            stamp, report = self.monitor.pin()
        try:
            if not stamp or id_problem(request) is not None:
                return None
            try:
                goal_tensor(self.core.env, request)
            except InvalidInputError:
                return None
            self.held_sent += 1
            return self.send_goal(
                Decision(
                    request.request_id, Status.APPROVED, request, request, state_stamp_ns=stamp
                ),
                held=True,
            )
        finally:
            if report is not None:  # the monitor's value of the running goal, after the send
                report()

    @staticmethod
    def held_key(d: Decision) -> tuple:
        """What an approved decision hands over and at which state (compared with ``held``)."""
        p = d.proposed
        return (p.request_id, int(p.kind), tuple(map(float, p.position)), p.object_id), int(
            d.state_stamp_ns
        )

    def release(self, d: Decision, h: _Handover) -> None:
        """Release a held goal whose approval is published: the executor now runs it."""
        goal_id = bytes(h.goal_id.uuid)
        value = float(d.proposed_value)
        msg = GoalRelease(
            goal_id=list(goal_id),
            request_id=d.request_id,
            approved_value=value,
            token=sign(self.secret, Release(goal_id, d.request_id, value)),
        )
        trace.point("filter_release")
        self.release_pub.publish(msg)
        self.held_run += 1

    def finish(self, opened: Opened) -> None:
        """Confirm a decision's hand-over (if any), publish it, and record its stage times."""
        decision = opened.decision
        if opened.handover is not None:
            decision = self.confirm(decision, opened.handover)
        t2 = time.perf_counter()
        self.publish(decision)
        if (
            opened.handover is not None
            and opened.handover.held
            and decision.status == Status.APPROVED
        ):
            self.release(decision, opened.handover)  # approved and said so: now it may move
        if opened.stamps is None:
            return
        queued, t0, t1, monitor_ms = opened.stamps
        t3 = time.perf_counter()
        self.last_ms = 1e3 * (t3 - t0)
        self.stages.append(
            (
                1e3 * (t0 - queued),
                monitor_ms,
                1e3 * (t1 - t0),
                1e3 * (t2 - t1),
                1e3 * (t3 - t2),
            )
        )

    async def on_respond(self, req, resp):
        """The person's answer, decided in its turn (this coroutine awaits it)."""
        done = Future()
        self.queue.submit_answer(req, done)
        resp.ok, resp.message = await done
        return resp

    def respond(self, req) -> tuple[bool, str]:
        """Re-check an accepted suggestion, then execute or stay idle: (ok, message)."""
        self.begin_wait()
        with self.core_lock:
            ok, message, run_ = self.core.respond(req.request_id, bool(req.accept), self.evaluate)
        if run_ is not None:
            run_ = self.confirm(run_, self.send_goal(run_))
            self.publish(run_)
            if run_.status != Status.APPROVED:
                ok, message = False, run_.reason
        return ok, message

    def publish(self, d: Decision) -> None:
        """Publish a decision on /salt/suggestion."""
        frame = self.core.config.world_frame
        msg = decision_to_msg(d, self.get_clock().now().to_msg(), frame)
        with self.pub_lock:
            self.decisions += 1
            trace.point("filter_publish")
            self.pub.publish(msg)
        # repr: an id or reason with a newline cannot forge a log line
        self.log.info(f"{d.request_id!r}: {Status(d.status).name} ({d.reason!r})")

    def send_goal(self, d: Decision, held: bool = False) -> _Handover:
        """Send a checked goal to the executor, signed and with a deadline; does not wait.

        ``held``: to be run only on a release (``hold``), its value not yet known (NaN).
        """
        now = self.get_clock().now()
        deadline = now + Duration(seconds=self.handover_timeout)
        msg = request_to_msg(d.proposed, now.to_msg(), self.core.config.world_frame)
        p = msg.position
        ticket = Ticket(
            msg.request_id,
            int(msg.kind),
            (p.x, p.y, p.z),
            msg.object_id,
            deadline.nanoseconds,
            int(d.state_stamp_ns),
            held,
        )
        goal = ExecuteGoal.Goal(
            goal=msg,
            approved_value=float("nan") if held else float(d.proposed_value),
            deadline=deadline.to_msg(),
            state_stamp=Time(nanoseconds=int(d.state_stamp_ns)).to_msg(),
            token=sign(self.secret, ticket),
            hold=held,
        )
        req = ExecuteGoal.Impl.SendGoalService.Request(
            goal_id=UUID(uuid=list(uuid.uuid4().bytes)), goal=goal
        )
        done = threading.Event()
        trace.point("filter_handover_call")
        future = self.exec_client.call_async(req)
        future.add_done_callback(lambda _: (trace.point("filter_handover_answer"), done.set()))
        # The executor decides before the deadline; its answer gets HANDOVER_SLACK to arrive.
        give_up = time.monotonic() + self.handover_timeout + HANDOVER_SLACK
        return _Handover(future, req.goal_id, done, give_up, self.held_key(d) if held else None)

    def confirm(self, d: Decision, h: _Handover) -> Decision:
        """Wait for the executor's answer to a hand-over; returns the decision to publish."""
        # A common deadline per goal, so the waits of a batch's hand-overs overlap.
        if not self.wait_for(h.done.is_set, max(0.0, h.give_up - time.monotonic())):
            h.future.add_done_callback(lambda f: self._cancel_late(f, h.goal_id))
            why = (
                f"policy_executor did not confirm the goal within {self.handover_timeout} s "
                "(it refuses the goal after that deadline; a later confirmation is cancelled)"
            )
            if self.stopping():
                why = "goal_filter is stopping (a later confirmation is cancelled)"
            return self.core.handover_failed(d, why)
        trace.point("filter_handover_resume")
        resp = h.future.result()
        if resp is None or not resp.accepted:
            why = (
                "policy_executor refused the goal (its log and /diagnostics say why: a stale "
                "state or one from before a reset, a finished episode, a late or unsigned goal)"
            )
            return self.core.handover_failed(d, why)
        return d

    def drop(self, held: _Handover) -> None:
        """Have the executor drop a held goal that will not be released (the running goal runs on).

        Once it has answered: a cancel sent at once could overtake the goal (another service)
        and find nothing to cancel.
        """
        held.future.add_done_callback(lambda f: self._drop_admitted(f, held.goal_id))

    def _drop_admitted(self, future, goal_id: UUID) -> None:
        resp = future.result()
        if resp is not None and resp.accepted:
            self.cancel_goal(goal_id)

    def cancel(self, handover: _Handover) -> None:
        """Cancel a hand-over the executor may have taken (an answer that could not go out)."""
        self.cancel_goal(handover.goal_id)

    def cancel_goal(self, goal_id: UUID) -> None:
        """Ask the executor to cancel a handed-over goal (it stops with the zero command)."""
        self.cancel_client.call_async(CancelGoal.Request(goal_info=GoalInfo(goal_id=goal_id)))

    def _cancel_late(self, future, goal_id: UUID) -> None:
        """A hand-over confirmed after the filter gave up: cancel it at once."""
        resp = future.result()
        if resp is not None and resp.accepted:
            self.late_cancelled += 1
            self.cancel_goal(goal_id)
            self.get_logger().error(
                "a hand-over was confirmed after the filter answered UNAVAILABLE: cancelled"
            )

    def stage_medians(self) -> dict:
        """Median ms of each stage over the last 1,000 decisions (diagnostics keys)."""
        rows = list(self.stages)
        out = {f"median_{name}_ms": _median_ms(rows, i) for i, name in enumerate(STAGES)}
        intake = list(self.intake)
        out["median_intake_ms"] = f"{statistics.median(intake):.3f}" if intake else "nan"
        return out

    def publish_diagnostics(self) -> None:
        """Decision count, last decision time, state age and peer readiness, once a second."""
        monitor = self.monitor.up()
        executor = self.exec_client.service_is_ready()
        missing = [
            n
            for n, ok in (("reach_avoid_monitor", monitor), ("policy_executor", executor))
            if not ok
        ]
        level = DiagnosticStatus.ERROR[0] if missing else DiagnosticStatus.OK[0]
        self.diag.publish(
            diagnostics(
                self,
                level,
                f"{' and '.join(missing)} unavailable" if missing else "ok",
                {
                    "decisions": self.decisions,
                    "last_decision_ms": f"{self.last_ms:.3f}",
                    "state_age_s": f"{self.last_age:.3f}",
                    "monitor_ready": monitor,
                    "executor_ready": executor,
                    "late_handovers_cancelled": self.late_cancelled,
                    # goals handed over held while V was computed, and those released
                    "held_handovers": self.held_sent,
                    "held_released": self.held_run,
                    "waiting": self.queue.waiting,
                    "busy_answers": self.queue.busy_answers,
                    "operating_point": self.core.operating_point or "not known yet (no decision)",
                    **self.stage_medians(),
                },
            )
        )


STAGES = ("queue", "monitor", "decide", "handover", "publish")


def _median_ms(rows, i: int) -> str:
    return f"{statistics.median(r[i] for r in rows):.3f}" if rows else "nan"


def main() -> None:
    """Entry point: ``ros2 run salt_ros goal_filter``."""
    # One thread spins and decides (spin_in): callbacks only queue work, and a waiting
    # answer on /salt/respond is a coroutine, so nothing blocks it.
    run(GoalFilterNode, threads=1)


if __name__ == "__main__":
    main()
