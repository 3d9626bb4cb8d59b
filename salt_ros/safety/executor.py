"""The policy executor's state machine, free of ROS: when to command, when to stop, and why.

The ROS node (`salt_ros.ros.nodes.policy_executor`) only converts messages and publishes what this
machine returns. Rules, all enforced here:

- a goal is admitted (:meth:`ExecutionMachine.admit`) only if its hand-over token verifies, its
  deadline has not passed, it was not run before, a fresh state exists, the episode is not over
  and the state it was checked against is at most ``state_timeout`` older than the latest one;
  a refused goal never preempts the running one;
- one goal runs at a time; a newer admitted goal preempts the running one (PREEMPTED);
- at each state the ground-truth rule decides first: FAILED where h > 0, REACHED where l <= 0
  with h <= 0; then the episode's end (``done`` or the horizon) gives TIMED_OUT; otherwise the
  policy's action is commanded;
- a state that fails the environment's checks (NaN, wrong size) stops the run (STOPPED);
- no state for longer than ``state_timeout`` stops the run (STOPPED), whether the watchdog
  sees it first or the next state shows the gap (a stalled executor never resumes a run);
  a cancel stops it too (PREEMPTED);
- with ``monitor_timeout`` > 0, a run whose reach-avoid monitor has said nothing about it for
  longer than that stops (STOPPED): a robot cut off from its runtime monitor does not go on;
- every run that ends other than REACHED, or preempted by a newer goal (whose commands follow),
  is followed by the safe zero command.

Each run finishes exactly once, and its ``on_finish`` callback is called exactly once.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.outcome import Outcome, step_outcome
from salt_ros.envs.base import Environment

Policy = Callable[[torch.Tensor], torch.Tensor]


@dataclass(eq=False)
class Run:
    """One goal being executed, and, once finished, how it ended."""

    goal: torch.Tensor  # [goal_dim]
    request_id: str
    started: float  # clock time of the start (the watchdog's reference until a state comes)
    on_finish: Callable[[Run], None] | None = None
    tag: object = None  # the caller's handle for this run (the node's action goal handle)
    outcome: Outcome | None = None
    reason: str = ""
    steps: int = 0
    last_state: list[float] = field(default_factory=list)
    last_state_time: float = 0.0
    last_monitor_time: float = 0.0  # clock time of the monitor's latest word on this run

    @property
    def done(self) -> bool:
        """Whether the run has finished."""
        return self.outcome is not None


@dataclass
class LatestState:
    """The newest state the executor has seen, running or idle."""

    stamp_ns: int  # the sim_bridge's stamp
    step: int
    done: bool
    received: float  # machine clock time of its arrival


@dataclass
class Command:
    """What the node publishes after a state: an action, the zero command, or nothing."""

    action: torch.Tensor | None = None  # [action_dim], None: publish nothing
    finished: Run | None = None  # the run that ended at this state, if any

    @property
    def is_stop(self) -> bool:
        """Whether the action is the safe zero command."""
        return self.action is not None and not bool(self.action.abs().gt(0).any())


class ExecutionMachine:
    """Runs one goal at a time with the policy; thread-safe (the node's callbacks may race)."""

    def __init__(
        self,
        env: Environment,
        policy: Policy,
        state_timeout: float,
        clock: Callable[[], float] = time.monotonic,
        monitor_timeout: float = 0.0,
        watch_threshold: float = math.nan,
    ):
        if not state_timeout > 0:
            raise ValueError(f"state_timeout must be > 0 s, got {state_timeout}")
        if not monitor_timeout >= 0:
            raise ValueError(f"monitor_timeout must be >= 0 s (0: off), got {monitor_timeout}")
        if math.isinf(watch_threshold):
            raise ValueError(f"watch_threshold must be finite or NaN (off), got {watch_threshold}")
        self.monitor_timeout = float(monitor_timeout)
        #: Stop a run whose monitor value rises above this while it runs (NaN: never).
        self.watch_threshold = float(watch_threshold)
        self.env = env
        self.policy = policy
        self.state_timeout = float(state_timeout)
        self.clock = clock
        self._lock = threading.Lock()
        self.run: Run | None = None
        self.latest: LatestState | None = None
        #: Stamp of the first state after the step count went back (a reset): a goal checked
        #: against an earlier state was judged where the robot no longer is.
        self.episode_start_ns = 0
        self._executed: OrderedDict[str, None] = OrderedDict()  # request ids run, newest last

    def state_age(self) -> float:
        """Seconds since the latest state arrived (inf before the first)."""
        with self._lock:
            latest = self.latest
        return math.inf if latest is None else self.clock() - latest.received

    def admit(
        self,
        request_id: str,
        deadline_ns: int,
        state_stamp_ns: int,
        now_ns: int,
        token_ok: bool,
    ) -> str | None:
        """Why a handed-over goal must be refused, or None to run it.

        ``now_ns`` and ``deadline_ns`` are on the (synchronised) wall clock of the graph;
        ``state_stamp_ns`` is the stamp of the state the filter checked the goal against.
        """
        if not token_ok:
            return "not signed by the goal_filter (token missing or wrong): send goals to it"
        if now_ns > deadline_ns:
            late = (now_ns - deadline_ns) / 1e9
            return f"arrived {late:.3f} s after its hand-over deadline (the filter gave up)"
        return self.check_state(request_id, state_stamp_ns)

    def check_state(self, request_id: str, state_stamp_ns: int) -> str | None:
        """Why a goal checked at ``state_stamp_ns`` must not start now, or None.

        ``admit``'s checks of the robot's state, also made again when a held goal is released:
        a reset, a stale state or the episode's end in between refuses it then.
        """
        with self._lock:
            latest, seen = self.latest, request_id in self._executed
            start = self.episode_start_ns
        if seen:
            return f"request {request_id!r} was executed before (a replayed goal)"
        if latest is None:
            return "no state received yet"
        if latest.done or latest.step >= self.env.horizon:
            return f"the episode is over (step {latest.step}): reset the robot first"
        age = self.clock() - latest.received
        if not age <= self.state_timeout:
            return f"no state for {age:.2f} s"
        lag = (latest.stamp_ns - state_stamp_ns) / 1e9
        if not lag <= self.state_timeout:
            return f"checked against a state {lag:.3f} s older than the latest"
        if state_stamp_ns < start:
            return "checked against a state from before the robot was reset"
        return None

    def zero(self) -> torch.Tensor:
        """The safe zero command [action_dim]."""
        return torch.zeros(self.env.action_space.dim)

    # ------------------------------------------------------------------ lifecycle
    def _finish(self, run: Run, outcome: Outcome, reason: str) -> bool:
        """Finish ``run`` once (later calls do nothing); returns whether this call finished it."""
        with self._lock:
            if run.done:
                return False
            run.outcome, run.reason = outcome, reason
            if self.run is run:
                self.run = None
        if run.on_finish is not None:
            run.on_finish(run)
        return True

    def start(
        self,
        goal: torch.Tensor,
        request_id: str,
        on_finish: Callable[[Run], None] | None = None,
        tag: object = None,
    ) -> Run:
        """Start executing ``goal``, preempting the running goal; returns the new run."""
        run = Run(goal.reshape(-1), request_id, self.clock(), on_finish, tag)
        run.last_state_time = run.last_monitor_time = run.started
        with self._lock:
            old, self.run = self.run, run
            self._executed[request_id] = None
            while len(self._executed) > 10000:
                self._executed.popitem(last=False)
        if old is not None:
            self._finish(old, Outcome.PREEMPTED, f"preempted by {request_id!r}")
        return run

    def cancel(self, tag: object) -> Command:
        """Cancel the running goal if ``tag`` names it (zero command and the run), else nothing."""
        with self._lock:
            run = self.run
        if run is None or run.tag is not tag:
            return Command()
        return self._end(run, Outcome.PREEMPTED, "cancelled")

    # ------------------------------------------------------------------ control
    def on_state(self, state: torch.Tensor, step: int, done: bool, stamp_ns: int = 0) -> Command:
        """Decide at a new state: the policy's action, a stop with an outcome, or nothing."""
        with self._lock:
            if self.latest is not None and int(step) < self.latest.step:
                self.episode_start_ns = int(stamp_ns)
            self.latest = LatestState(int(stamp_ns), int(step), bool(done), self.clock())
            run = self.run
        if run is None:
            return Command()
        gap = self.clock() - run.last_state_time
        if gap > self.state_timeout:  # the bridge or this process stalled: do not resume
            return self._end(run, Outcome.STOPPED, f"no state for {gap:.2f} s: stopped")
        s = state.reshape(1, -1)
        run.last_state = [float(v) for v in s[0]]
        run.last_state_time = self.clock()
        try:
            self.env.check_states(s)
        except InvalidInputError as exc:
            return self._end(run, Outcome.STOPPED, f"bad state: {exc}")
        g = run.goal.reshape(1, -1)
        now = int(step_outcome(self.env, s, g)[0])
        if now == Outcome.FAILED:
            return self._end(run, Outcome.FAILED, f"entered the failure set at step {step}")
        if now == Outcome.REACHED:
            return self._end(run, Outcome.REACHED, f"reached the goal at step {step}")
        if done or step >= self.env.horizon:
            return self._end(run, Outcome.TIMED_OUT, f"episode ended at step {step}")
        with torch.inference_mode():
            a = self.policy(self.env.augment(s, g)).reshape(-1)
        if not bool(torch.isfinite(a).all()):
            return self._end(run, Outcome.STOPPED, "the policy returned a non-finite action")
        run.steps += 1
        return Command(a.clone())

    def _end(self, run: Run, outcome: Outcome, reason: str) -> Command:
        if not self._finish(run, outcome, reason):
            return Command()  # finished meanwhile (preempted, cancelled): nothing to add
        return Command(None if outcome == Outcome.REACHED else self.zero(), run)

    def on_monitor(self, request_id: str, value: float = math.nan) -> Command:
        """The monitor's value of ``request_id`` at the latest state (the heartbeat of a run).

        With a ``watch_threshold``, a value above it stops the run (STOPPED, the zero command):
        the monitor watching the execution, as Table II's 'any step' rows score it. A value
        that is not a number says nothing about safety and stops nothing (the heartbeat
        still counts).
        """
        with self._lock:
            run = self.run
        if run is None or run.request_id != request_id:
            return Command()
        run.last_monitor_time = self.clock()
        if value > self.watch_threshold:  # False for NaN on either side
            return self._end(
                run,
                Outcome.STOPPED,
                f"the monitor's value of the running goal rose to V = {value:+.4f} > "
                f"{self.watch_threshold:+.4f} (watch_threshold): stopped",
            )
        return Command()

    def watchdog(self) -> Command:
        """Stop the running goal if its state, or its monitor, has been silent too long."""
        with self._lock:
            run = self.run
        if run is None:
            return Command()
        now = self.clock()
        age = now - run.last_state_time
        if age > self.state_timeout:
            return self._end(run, Outcome.STOPPED, f"no state for {age:.2f} s: stopped")
        quiet = now - run.last_monitor_time
        if self.monitor_timeout > 0 and quiet > self.monitor_timeout:
            return self._end(
                run,
                Outcome.STOPPED,
                f"no word from the reach_avoid_monitor for {quiet:.2f} s: stopped",
            )
        return Command()
