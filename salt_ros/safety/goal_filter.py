"""The goal filter's decision logic, free of ROS: what to do with each goal request.

The ROS node (`salt_ros.ros.nodes.goal_filter`) only converts messages to these types and back.
Fail-safe rules, all enforced here:

- a request is approved only with a value computed for a state younger than ``state_timeout``;
- a goal that was not checked is never handed on, and an accepted suggestion is checked again
  against the current state before it is executed;
- NaN, inf, out-of-range goals, unknown kinds and unknown objects are INVALID with a reason;
- a duplicate request id is INVALID; an unknown, expired or already answered one gets a clear
  answer; suggestions expire after ``suggestion_ttl`` seconds;
- no evaluator (monitor down), or one that fails, gives UNAVAILABLE: nothing is executed.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Environment
from salt_ros.safety.goal_search import (
    ALTERNATIVE,
    REQUESTED,
    ContinuousSearchConfig,
    enumerate_goals,
    search_goals,
)
from salt_ros.safety.monitor import baseline_operating_point
from salt_ros.similarity.base import SimilarityUnavailableError


class Status(IntEnum):
    """Decision codes; the same numbers as salt_msgs/GoalSuggestion."""

    APPROVED = 0
    ALTERNATIVE = 1
    NO_SAFE_GOAL = 2
    INVALID = 3
    UNAVAILABLE = 4


def status_name(code: int) -> str:
    """Name of a decision code (the number itself if unknown)."""
    return Status(code).name if code in Status._value2member_map_ else str(code)


CONTINUOUS, DISCRETE = 0, 1


class EvaluatorUnavailableError(RuntimeError):
    """The monitor could not evaluate goals (down, no state, stale state, bad answer)."""


@dataclass
class Request:
    """A goal request as the filter sees it (a GoalRequest without the ROS types)."""

    request_id: str
    kind: int
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_id: str = ""
    intent: str = ""
    frame_id: str = ""  # frame of ``position``; empty means the world frame


@dataclass
class Decision:
    """The filter's answer to one request (a GoalSuggestion without the ROS types)."""

    request_id: str
    status: Status
    requested: Request
    proposed: Request | None = None
    proposed_goal: torch.Tensor | None = None
    requested_value: float = math.nan
    proposed_value: float = math.nan
    distance: float = math.nan
    candidates_evaluated: int = 0
    reason: str = ""
    state_stamp_ns: int = 0  # stamp of the state an APPROVED goal was checked against


@dataclass
class Evaluation:
    """Values of candidate goals for one state, and how old that state was."""

    values: torch.Tensor
    state_age: float
    state_stamp_ns: int = 0  # the state's own stamp (the sim_bridge's clock)
    #: Which monitor computed ``values`` (its name, for the reasons).
    monitor: str = "salt"
    #: The monitor's operating point (from the value's calibration): a requested goal is
    #: approved when V <= approve_threshold, a goal is suggested when V <= suggest_threshold
    #: (-inf: nothing certified, nothing approved). NaN: none given; the filter then needs a
    #: threshold of its own (``ContinuousSearchConfig.threshold``) or answers UNAVAILABLE.
    approve_threshold: float = math.nan
    suggest_threshold: float = math.nan
    operating_point: str = ""  # what the thresholds rest on, quoted in every reason
    #: A baseline's scores (they fold its threshold in and flag above 0: no threshold of the
    #: filter's applies); False: a reach-avoid value V, judged against the thresholds.
    baseline: bool = False


#: evaluate(goals [M, goal_dim]) -> Evaluation, for the robot's current state.
Evaluator = Callable[[torch.Tensor], Evaluation]

#: similarity(candidate ids, requested id, intent) -> distances [M] (lower is more similar).
Similarity = Callable[[list[str], str, str], torch.Tensor]


@dataclass
class _Pending:
    decision: Decision
    expires: float
    answered: bool = False


@dataclass
class FilterConfig:
    """Parameters of the goal filter (declared as ROS parameters by the node)."""

    state_timeout: float = 0.5  # s: a value for an older state never approves anything
    suggestion_ttl: float = 30.0  # s: an unanswered suggestion expires
    search: ContinuousSearchConfig = field(default_factory=ContinuousSearchConfig)
    seed: int = 0
    history: int = 10000  # request ids remembered for duplicate detection
    world_frame: str = "world"  # the only frame goal positions are accepted in (or empty)

    def __post_init__(self):
        if not self.world_frame or not self.world_frame.isprintable():
            raise ValueError(f"world_frame must be a non-empty name, got {self.world_frame!r}")
        if not (self.state_timeout > 0 and self.suggestion_ttl > 0 and self.history > 0):
            raise ValueError(
                "state_timeout and suggestion_ttl must be > 0 s and history > 0, got "
                f"{self.state_timeout}, {self.suggestion_ttl}, {self.history}"
            )


def goal_tensor(env: Environment, request: Request) -> torch.Tensor:
    """The goal [goal_dim] a request names (a position or an object); InvalidInputError if bad.

    The one reading of a request's goal: the filter, the monitor and the executor all use it.
    """
    if request.kind == CONTINUOUS:
        return env.goal_from_position(request.position)
    if request.kind == DISCRETE:
        if not request.object_id:
            raise InvalidInputError("discrete goal without an object_id")
        return env.goal_from_object(request.object_id)
    raise InvalidInputError(f"unknown goal kind {request.kind} (0 continuous, 1 discrete)")


MAX_ID_LENGTH = 256


MAX_INTENT_LENGTH = 4096


def id_problem(request: Request) -> str | None:
    """Why a request's strings are unusable (control characters in the id, too long), or None."""
    rid = request.request_id
    if len(rid) > MAX_ID_LENGTH:
        return f"request_id is {len(rid)} characters long (at most {MAX_ID_LENGTH})"
    if not rid.isprintable():
        return f"request_id {rid!r} holds control characters (newline, tab, ...)"
    if len(request.object_id) > MAX_ID_LENGTH:
        return f"object_id is {len(request.object_id)} characters long (at most {MAX_ID_LENGTH})"
    if len(request.intent) > MAX_INTENT_LENGTH:
        return f"intent is {len(request.intent)} characters long (at most {MAX_INTENT_LENGTH})"
    if len(request.frame_id) > MAX_ID_LENGTH:
        return f"frame_id is {len(request.frame_id)} characters long (at most {MAX_ID_LENGTH})"
    return None


class _Judge:
    """One decision's evaluations: checked, with the operating point the first one stated.

    Every evaluation of a decision must state the same operating point (monitor and
    thresholds): the search runs at the first one's, and a monitor that changes within a
    decision cannot be judged by it (UNAVAILABLE). Nothing here outlives the decision.
    """

    def __init__(self, evaluate: Evaluator | None, state_timeout: float, own_threshold: float):
        self.evaluate, self.state_timeout, self.own = evaluate, state_timeout, own_threshold
        self.monitor = ""  # which monitor judged ("" before the first evaluation)
        self.is_baseline = False  # whether its scores are a baseline's (flag above 0)
        self.approve = self.suggest = math.nan
        self.op = ""  # what the thresholds rest on, quoted in the reason
        self.stamp = 0  # the first evaluation's state stamp

    @property
    def baseline(self) -> bool:
        """Whether a baseline judged (its score flags above 0), not a reach-avoid value V."""
        return self.is_baseline

    def values(self, goals: torch.Tensor) -> torch.Tensor:
        """The monitor's values of ``goals`` (float64), checked; EvaluatorUnavailableError."""
        if self.evaluate is None:
            raise EvaluatorUnavailableError("no reach-avoid monitor is available")
        ev = self.evaluate(goals)
        limit = self.state_timeout
        if not (ev.state_age <= limit):
            raise EvaluatorUnavailableError(
                f"state is {ev.state_age:.3f} s old (timeout {limit} s)"
            )
        if not (ev.state_age >= -limit):  # a stamp from the future: clocks disagree
            raise EvaluatorUnavailableError(
                f"state stamp is {-ev.state_age:.3f} s in the future: the clocks of the "
                "sim_bridge and the monitor are not synchronised"
            )
        # In float64: compared in V's own dtype, a threshold would be rounded (float32, half)
        # or truncated (an integer V) first
        v = ev.values.reshape(-1).to(torch.float64)
        if v.shape[0] != goals.shape[0] or not bool(torch.isfinite(v).all()):
            raise EvaluatorUnavailableError(
                f"monitor returned {v.shape[0]} values for {goals.shape[0]} goals, or non-finite"
            )
        point = (ev.monitor, bool(ev.baseline), *self._thresholds(ev))
        if not self.monitor:
            self.monitor, self.is_baseline, self.approve, self.suggest, self.op = point
            self.stamp = int(ev.state_stamp_ns)
        elif point != (self.monitor, self.is_baseline, self.approve, self.suggest, self.op):
            raise EvaluatorUnavailableError(
                f"the monitor changed within one decision ({self.monitor} at "
                f"{self.approve:g} / {self.suggest:g}, then {point[0]} at "
                f"{point[2]:g} / {point[3]:g}): nothing can be judged"
            )
        return v

    def _thresholds(self, ev: Evaluation) -> tuple[float, float, str]:
        """(approve, suggest, basis): a baseline's 0, the filter's own threshold, the monitor's."""
        if ev.baseline:
            b = baseline_operating_point(ev.monitor)
            return b.approve, b.suggest, b.text
        own = self.own
        if math.isfinite(own):
            return (
                own,
                own,
                f"uncalibrated: threshold {own:g} set by parameter, no failure bound holds",
            )
        ta, tb = float(ev.approve_threshold), float(ev.suggest_threshold)
        if math.isnan(ta) or math.isnan(tb) or ta == math.inf or tb == math.inf:
            raise EvaluatorUnavailableError(
                "the monitor stated no usable operating point (thresholds "
                f"{ta:g}, {tb:g}) and the filter has no threshold of its own"
            )
        return ta, tb, ev.operating_point or "operating point not stated by the monitor"

    def judged(self, value: float, requested: bool) -> str:
        """How the monitor judged a goal: V against its threshold, or a baseline's score."""
        if not self.baseline:
            t = self.approve if requested else self.suggest
            return f"V = {value:.4f} {'<=' if value <= t else '>'} {t:g}"
        verdict = "not flagged" if value <= 0 else "flagged"
        return f"{verdict} by the {self.monitor} baseline monitor (score {value:+.4f})"


class _Served:
    """An evaluator whose first call, of ``goals``, is answered from values already taken."""

    def __init__(self, judge: _Judge, goals: torch.Tensor, values: torch.Tensor):
        self.judge, self.first = judge, (goals, values)

    def __call__(self, goals: torch.Tensor) -> torch.Tensor:
        first, self.first = self.first, None
        if first is not None and torch.equal(goals, first[0]):
            return first[1]
        return self.judge.values(goals)


class GoalFilter:
    """Decides on requests and answers, given an evaluator of goals at the current state."""

    def __init__(
        self,
        env: Environment,
        config: FilterConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
        similarity: Similarity | None = None,
    ):
        self.env = env
        self.config = config or FilterConfig()
        self.clock = clock
        self.similarity = similarity
        self.generator = torch.Generator().manual_seed(self.config.seed)
        self._seen: OrderedDict[str, None] = OrderedDict()
        self._pending: dict[str, _Pending] = {}
        self._ids = itertools.count(1)
        self._id_lock = threading.Lock()
        self._last_op = ""  # for diagnostics only: no decision reads it

    @property
    def operating_point(self) -> str:
        """What the last decision's thresholds rested on ("" before the first evaluation)."""
        return self._last_op

    def _judge(self, evaluate: Evaluator | None) -> _Judge:
        return _Judge(evaluate, self.config.state_timeout, self.config.search.threshold)

    # ---------------------------------------------------------------- requests
    def goal_of(self, request: Request) -> torch.Tensor:
        """The goal tensor a request names; InvalidInputError with the reason if it is bad."""
        return goal_tensor(self.env, request)

    def request_of(self, goal: torch.Tensor, like: Request, request_id: str) -> Request:
        """A request message body for a goal found by the search."""
        if like.kind == DISCRETE:
            obj = self.env.object_ids()[int(goal.reshape(-1)[0])]
            return Request(request_id, like.kind, like.position, obj, like.intent)
        return Request(
            request_id=request_id,
            kind=like.kind,
            position=self.env.position_of_goal(goal),
            object_id=like.object_id,
            intent=like.intent,
        )

    def _enumerate(self, request: Request, judge: _Judge):
        """Discrete goals: every object, ranked by the configured similarity to the request."""
        if self.similarity is None:
            raise InvalidInputError("no similarity measure is configured for discrete goals")
        check = getattr(self.similarity, "check", None)
        if check is not None:
            check(request.object_id, request.intent)  # a bad intent is INVALID even when safe
        ids = self.env.object_ids()
        cands = torch.stack([self.env.goal_from_object(i) for i in ids])
        similarity = self.similarity
        index = ids.index(request.object_id)
        values = judge.values(cands)  # first: the operating point the search runs at
        return enumerate_goals(
            _Served(judge, cands, values),
            cands,
            index,
            lambda: similarity(ids, request.object_id, request.intent),
            approve=judge.approve,
            suggest=judge.suggest,
        )

    def _search(self, goal: torch.Tensor, judge: _Judge):
        """Continuous goals: the requested goal first, then the Gaussian search around it."""
        requested = self.env.check_goals(goal.reshape(1, -1)).to(torch.float32)
        values = judge.values(requested)  # first: the operating point the search runs at
        return search_goals(
            self.env,
            _Served(judge, requested, values),
            goal,
            self.config.search,
            self.generator,
            approve=judge.approve,
            suggest=judge.suggest,
        )

    def _register_id(self, request: Request) -> str | None:
        """Assign an id if empty (one never seen); return None if the id was seen before."""
        with self._id_lock:  # busy() may assign ids while a decision runs
            rid = request.request_id
            if not rid:
                rid = f"salt-{next(self._ids)}"
                while rid in self._seen:  # a client already used it
                    rid = f"salt-{next(self._ids)}"
            elif rid in self._seen:
                return None
            self._seen[rid] = None
            while len(self._seen) > self.config.history:
                self._seen.popitem(last=False)
            return rid

    def decide(self, request: Request, evaluate: Evaluator | None) -> Decision:
        """Answer one request. Never raises on bad input: it becomes INVALID or UNAVAILABLE."""
        bad_id = id_problem(request)
        if bad_id:
            return Decision(request.request_id, Status.INVALID, request, reason=bad_id)
        rid = self._register_id(request)
        if rid is None:
            return Decision(
                request.request_id,
                Status.INVALID,
                request,
                reason=f"duplicate request_id {request.request_id!r}: choose a new id",
            )
        request = dataclasses.replace(request, request_id=rid)
        if request.kind == CONTINUOUS and request.frame_id not in ("", self.config.world_frame):
            return Decision(
                rid,
                Status.INVALID,
                request,
                reason=(
                    f"goal frame {request.frame_id!r} is not the world frame "
                    f"{self.config.world_frame!r} (or empty): transform the goal first"
                ),
            )
        try:
            goal = self.goal_of(request)
        except InvalidInputError as exc:
            return Decision(rid, Status.INVALID, request, reason=str(exc))
        judge = self._judge(evaluate)
        try:
            if request.kind == DISCRETE:
                res = self._enumerate(request, judge)
            else:
                res = self._search(goal, judge)
        except (EvaluatorUnavailableError, SimilarityUnavailableError) as exc:
            return Decision(rid, Status.UNAVAILABLE, request, reason=str(exc))
        except InvalidInputError as exc:
            return Decision(rid, Status.INVALID, request, reason=str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug below must not approve or crash
            return Decision(
                rid,
                Status.UNAVAILABLE,
                request,
                reason=f"the request could not be checked ({type(exc).__name__}: {exc})",
            )
        op = self._last_op = judge.op
        d = Decision(
            rid,
            Status.NO_SAFE_GOAL,
            request,
            requested_value=res.requested_value,
            candidates_evaluated=res.candidates_evaluated,
        )
        if res.status == REQUESTED:
            d.status, d.proposed, d.proposed_goal = Status.APPROVED, request, res.goal
            d.proposed_value, d.distance = res.value, 0.0
            d.reason = f"{judge.judged(res.value, True)}: executing; {op}"
            d.state_stamp_ns = judge.stamp
        elif res.status == ALTERNATIVE:
            d.status = Status.ALTERNATIVE
            d.proposed = self.request_of(res.goal, request, rid)
            d.proposed_goal, d.distance = res.goal, res.distance
            d.proposed_value = res.value
            d.reason = (
                f"requested goal {'' if judge.baseline else 'has '}"
                f"{judge.judged(res.requested_value, True)}; proposing the closest safe goal"
            )
            inset = self.config.search.inset
            if inset > 0 and request.kind != DISCRETE:
                d.reason += f", moved up to {inset:g} m into the safe set"
            notes = getattr(self.similarity, "notes", ()) if request.kind == DISCRETE else ()
            if notes:  # what the measure had to guess, for the person to see
                d.reason += f" (similarity: {'; '.join(notes)})"
            d.reason += f"; {op}"
            self._expire()
            self._pending[rid] = _Pending(d, self.clock() + self.config.suggestion_ttl)
        elif judge.baseline:
            d.reason = (
                f"no safe goal: the {judge.monitor} baseline monitor flagged all "
                f"{res.candidates_evaluated} candidates evaluated"
            )
        else:
            others = (
                f"none of the other {res.candidates_evaluated - 1} objects"
                if request.kind == DISCRETE
                else f"none of {res.candidates_evaluated - 1} samples over {res.rounds} rounds"
            )
            d.reason = (
                f"no feasible goal: the request has {judge.judged(res.requested_value, True)}, "
                f"and {others} has V <= {judge.suggest:g}; {op}"
            )
        return d

    def unavailable(self, request: Request, missing: list[str]) -> Decision:
        """Answer a request while peers are down: INVALID if it is bad, else UNAVAILABLE.

        The reason names the missing peers; nothing is evaluated or approved.
        """
        verb = "is" if len(missing) == 1 else "are"
        why = f"{' and '.join(missing)} {verb} not available; nothing executed"

        def down(goals: torch.Tensor) -> Evaluation:
            raise EvaluatorUnavailableError(why)

        return self.decide(request, down)

    def busy(self, request: Request, waiting: int) -> Decision:
        """The answer to a request the filter has no room for: UNAVAILABLE, nothing evaluated.

        The client's id is not remembered, so the same request may be sent again as it is.
        Safe to call while another thread decides (it only touches the id registry, locked).
        """
        return self.failed(
            request, f"busy: {waiting} requests waiting; nothing executed, send it again"
        )

    def failed(self, request: Request, why: str) -> Decision:
        """UNAVAILABLE with ``why``, for a request that could not be decided; nothing executed.

        An empty id gets a fresh one (so the answer can be matched); a given id is not
        remembered, so the request may be sent again as it is.
        """
        rid = request.request_id
        if not rid:
            with self._id_lock:
                rid = f"salt-{next(self._ids)}"
                while rid in self._seen:
                    rid = f"salt-{next(self._ids)}"
                self._seen[rid] = None
        return Decision(
            rid, Status.UNAVAILABLE, dataclasses.replace(request, request_id=rid), reason=why
        )

    def handover_failed(self, decision: Decision, why: str) -> Decision:
        """The decision to publish when an approved goal could not be handed to the executor."""
        return dataclasses.replace(
            decision, status=Status.UNAVAILABLE, reason=f"{why}; nothing executed"
        )

    # ---------------------------------------------------------------- answers
    def _expire(self) -> None:
        now = self.clock()
        for rid in [r for r, p in self._pending.items() if p.expires < now - 3600]:
            del self._pending[rid]  # forget long-expired suggestions entirely

    def respond(
        self, request_id: str, accept: bool, evaluate: Evaluator | None
    ) -> tuple[bool, str, Decision | None]:
        """The person's answer. Returns (ok, message, decision to execute or None).

        Accepting re-checks the proposed goal against the current state; only a goal that
        passes is returned for execution.
        """
        p = self._pending.get(request_id)
        if p is None:
            return False, f"unknown request_id {request_id!r}: no suggestion awaits it", None
        if p.answered:
            return False, f"suggestion {request_id!r} was already answered", None
        if self.clock() > p.expires:
            p.answered = True
            return False, f"suggestion {request_id!r} expired; request the goal again", None
        p.answered = True
        if not accept:
            return True, "suggestion rejected; the robot stays idle", None
        goal = p.decision.proposed_goal
        judge = self._judge(evaluate)
        try:
            v = float(judge.values(goal.reshape(1, -1))[0])
        except EvaluatorUnavailableError as exc:
            return False, f"cannot re-check the proposed goal: {exc}; nothing executed", None
        except Exception as exc:  # noqa: BLE001 - a bug below must not execute or crash
            return (
                False,
                f"cannot re-check the proposed goal ({type(exc).__name__}: {exc}); "
                "nothing executed",
                None,
            )
        self._last_op = judge.op
        if not v <= judge.suggest:
            return (
                False,
                f"proposed goal is no longer safe ({judge.judged(v, False)}); nothing executed",
                None,
            )
        d = p.decision
        checked = Decision(
            d.request_id,
            Status.APPROVED,
            d.requested,
            d.proposed,
            goal,
            d.requested_value,
            v,
            d.distance,
            d.candidates_evaluated + 1,
            f"accepted; re-checked {judge.judged(v, False)}: executing; {judge.op}",
            judge.stamp,
        )
        return True, checked.reason, checked
