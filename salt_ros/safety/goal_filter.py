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
    #: Which monitor computed ``values``: "salt" (V, judged against the thresholds) or a
    #: Table II baseline ("ensemble", "rewardsum"), whose scores flag above 0.
    monitor: str = "salt"
    #: The monitor's operating point (from the value's calibration): a requested goal is
    #: approved when V <= approve_threshold, a goal is suggested when V <= suggest_threshold
    #: (-inf: nothing certified, nothing approved). NaN: none given; the filter then needs a
    #: threshold of its own (``ContinuousSearchConfig.threshold``) or answers UNAVAILABLE.
    approve_threshold: float = math.nan
    suggest_threshold: float = math.nan
    operating_point: str = ""  # what the thresholds rest on, quoted in every reason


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
        self._stamp = 0  # stamp of the state of the last evaluation
        self._monitor = "salt"  # which monitor made the last evaluation
        # The operating point of the last evaluation: (approve, suggest) thresholds and text.
        self._ta, self._tb, self._op = math.nan, math.nan, ""
        self._requested_v = math.nan  # V of the requested goal in the last evaluation
        self._last = (torch.zeros(0), torch.zeros(0))  # margins and values of the last call

    @property
    def operating_point(self) -> str:
        """What the last decision's thresholds rested on ("" before the first evaluation)."""
        return self._op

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

    def _enumerate(self, request: Request, evaluate: Evaluator | None):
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
        requested = torch.arange(len(ids)) == index
        return enumerate_goals(
            lambda g: self._evaluate(evaluate, g, requested),
            cands,
            index,
            lambda: similarity(ids, request.object_id, request.intent),
            0.0,  # on margins (see _evaluate)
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

    def _evaluate(
        self, evaluate: Evaluator | None, goals: torch.Tensor, requested: bool | torch.Tensor
    ) -> torch.Tensor:
        """Margins of ``goals`` (<= 0: feasible) for the current state, and the operating point.

        ``requested`` marks the requested goal's rows: they are judged against the approval
        threshold, every other row against the suggestion threshold. A baseline's score is its
        own margin (it flags above 0); SALT's margin is V minus the row's threshold.
        """
        if evaluate is None:
            raise EvaluatorUnavailableError("no reach-avoid monitor is available")
        ev = evaluate(goals)
        limit = self.config.state_timeout
        if not (ev.state_age <= limit):
            raise EvaluatorUnavailableError(
                f"state is {ev.state_age:.3f} s old (timeout {limit} s)"
            )
        if not (ev.state_age >= -limit):  # a stamp from the future: clocks disagree
            raise EvaluatorUnavailableError(
                f"state stamp is {-ev.state_age:.3f} s in the future: the clocks of the "
                "sim_bridge and the monitor are not synchronised"
            )
        self._stamp = int(ev.state_stamp_ns)
        v = ev.values.reshape(-1)
        if v.dtype not in (torch.float32, torch.float64):
            # an integer (or half) V would truncate the threshold it is compared with
            v = v.to(torch.float64)
        if v.shape[0] != goals.shape[0] or not bool(torch.isfinite(v).all()):
            raise EvaluatorUnavailableError(
                f"monitor returned {v.shape[0]} values for {goals.shape[0]} goals, or non-finite"
            )
        self._monitor = ev.monitor
        if ev.monitor != "salt":
            self._ta = self._tb = 0.0
            self._op = f"the {ev.monitor} baseline monitor flags above 0 (uncalibrated)"
            return v
        self._ta, self._tb, self._op = self._thresholds(ev)
        mask = torch.as_tensor(requested, dtype=torch.bool).expand(v.shape[0])
        if bool(mask.any()):  # kept as it is: a margin to -inf cannot give it back
            self._requested_v = float(v[mask][0])
        margins = v - torch.where(mask, self._ta, self._tb).to(v.dtype)
        self._last = (margins, v)  # to give back a margin's own V exactly (see _value)
        return margins

    def _thresholds(self, ev: Evaluation) -> tuple[float, float, str]:
        """(approve, suggest, basis): the filter's own threshold, else the monitor's."""
        own = self.config.search.threshold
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

    def _value(self, margin: float, requested: bool) -> float:
        """The monitor's own number behind a margin: V for SALT, the score for a baseline."""
        if self._monitor != "salt":
            return margin
        if requested:
            return self._requested_v
        margins, raw = self._last
        hit = torch.nonzero(margins == margin)
        return float(raw[hit[0, 0]]) if hit.numel() else margin + self._tb

    def _judged(self, margin: float, requested: bool) -> str:
        """How the monitor judged a goal: V against its threshold, or a baseline's score."""
        value = self._value(margin, requested)
        if self._monitor == "salt":
            t = self._ta if requested else self._tb
            return f"V = {value:.4f} {'<=' if margin <= 0 else '>'} {t:g}"
        verdict = "not flagged" if value <= 0 else "flagged"
        return f"{verdict} by the {self._monitor} baseline monitor (score {value:+.4f})"

    def decide(self, request: Request, evaluate: Evaluator | None) -> Decision:
        """Answer one request. Never raises on bad input: it becomes INVALID or UNAVAILABLE."""
        bad_id = id_problem(request)
        if bad_id:
            return Decision(request.request_id, Status.INVALID, request, reason=bad_id)
        rid = self._register_id(request)
        self._requested_v = math.nan  # this decision's, never the last one's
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
        calls = itertools.count()  # the continuous search asks for the requested goal first

        def margins(g: torch.Tensor) -> torch.Tensor:
            return self._evaluate(evaluate, g, next(calls) == 0)

        try:
            if request.kind == DISCRETE:
                res = self._enumerate(request, evaluate)
            else:
                on_margins = dataclasses.replace(self.config.search, threshold=0.0)
                res = search_goals(self.env, margins, goal, on_margins, self.generator)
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
        op = self._op
        d = Decision(
            rid,
            Status.NO_SAFE_GOAL,
            request,
            requested_value=self._value(res.requested_value, True),
            candidates_evaluated=res.candidates_evaluated,
        )
        if res.status == REQUESTED:
            d.status, d.proposed, d.proposed_goal = Status.APPROVED, request, res.goal
            d.proposed_value, d.distance = self._value(res.value, True), 0.0
            d.reason = f"{self._judged(res.value, True)}: executing; {op}"
            d.state_stamp_ns = self._stamp
        elif res.status == ALTERNATIVE:
            d.status = Status.ALTERNATIVE
            d.proposed = self.request_of(res.goal, request, rid)
            d.proposed_goal, d.distance = res.goal, res.distance
            d.proposed_value = self._value(res.value, False)
            d.reason = (
                f"requested goal {'has ' if self._monitor == 'salt' else ''}"
                f"{self._judged(res.requested_value, True)}; proposing the closest safe goal"
            )
            notes = getattr(self.similarity, "notes", ()) if request.kind == DISCRETE else ()
            if notes:  # what the measure had to guess, for the person to see
                d.reason += f" (similarity: {'; '.join(notes)})"
            d.reason += f"; {op}"
            self._expire()
            self._pending[rid] = _Pending(d, self.clock() + self.config.suggestion_ttl)
        elif self._monitor != "salt":
            d.reason = (
                f"no safe goal: the {self._monitor} baseline monitor flagged all "
                f"{res.candidates_evaluated} candidates evaluated"
            )
        else:
            others = (
                f"none of the other {res.candidates_evaluated - 1} objects"
                if request.kind == DISCRETE
                else f"none of {res.candidates_evaluated - 1} samples over {res.rounds} rounds"
            )
            d.reason = (
                f"no feasible goal: the request has {self._judged(res.requested_value, True)}, "
                f"and {others} has V <= {self._tb:g}; {op}"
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
        try:
            m = float(self._evaluate(evaluate, goal.reshape(1, -1), False)[0])
        except EvaluatorUnavailableError as exc:
            return False, f"cannot re-check the proposed goal: {exc}; nothing executed", None
        except Exception as exc:  # noqa: BLE001 - a bug below must not execute or crash
            return (
                False,
                f"cannot re-check the proposed goal ({type(exc).__name__}: {exc}); "
                "nothing executed",
                None,
            )
        if not m <= 0.0:
            return (
                False,
                f"proposed goal is no longer safe ({self._judged(m, False)}); nothing executed",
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
            self._value(m, False),
            d.distance,
            d.candidates_evaluated + 1,
            f"accepted; re-checked {self._judged(m, False)}: executing; {self._op}",
            self._stamp,
        )
        return True, checked.reason, checked
