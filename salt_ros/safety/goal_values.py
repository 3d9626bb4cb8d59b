"""Values of candidate goals at the robot's newest state: the rules of one evaluation.

The reach_avoid_monitor node answers ``evaluate_goals`` with these rules, and so does a
goal_filter that runs in the monitor's process (``filter_with_monitor``), which calls them
directly instead of over DDS. Either way one object holds the newest state and the monitor,
and a request is answered from the state as it is when the request is served:

- no state yet, a finished episode, a state older than the request's age limit or stamped in
  the future: no values, the reason instead (:class:`EvaluatorUnavailableError`);
- otherwise the monitor's scores with the state's stamp and age, and the operating point the
  scores are judged at (approve and suggest thresholds and what they rest on).

Nothing here imports ROS: stamps are integer nanoseconds of the bridge's clock.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import torch

from salt_ros.core.calibration import OperatingPoint
from salt_ros.core.errors import InvalidInputError
from salt_ros.safety.goal_filter import Evaluation, EvaluatorUnavailableError
from salt_ros.safety.monitor import Monitor, MonitorError


@dataclass(frozen=True)
class StateSample:
    """One state as the bridge stamped it."""

    state: torch.Tensor  # [state_dim]
    stamp_ns: int  # 0: unstamped (its age is infinite)
    step: int
    done: bool  # the episode is over (the bridge said so, or the horizon is reached)


def state_age(now_ns: int, stamp_ns: int) -> float:
    """Seconds from a stamp to now (inf for a zero stamp)."""
    return math.inf if stamp_ns == 0 else (now_ns - stamp_ns) * 1e-9


class GoalValues:
    """The newest state and the monitor that scores goals at it (thread-safe)."""

    def __init__(self, monitor: Monitor, op: OperatingPoint):
        self.monitor, self.op = monitor, op
        self._lock = threading.Lock()
        self._sample: StateSample | None = None

    def observe(self, sample: StateSample) -> None:
        """Keep ``sample`` as the newest state."""
        with self._lock:
            self._sample = sample

    @property
    def sample(self) -> StateSample | None:
        """The newest state, or None before the first."""
        with self._lock:
            return self._sample

    def fresh(self, now_ns: int, max_state_age: float) -> tuple[StateSample, float]:
        """The newest state and its age in s, if goals may be judged at it.

        Raises EvaluatorUnavailableError with the reason otherwise.
        """
        s = self.sample
        if s is None:
            raise EvaluatorUnavailableError("no state received yet")
        if s.done:  # nothing can be executed: say so rather than approve a goal that times out
            raise EvaluatorUnavailableError(
                f"the episode is over (step {s.step}): reset the robot first"
            )
        age = state_age(now_ns, s.stamp_ns)
        if not -max_state_age <= age <= max_state_age:
            raise EvaluatorUnavailableError(
                f"state is {age:.3f} s old (limit {max_state_age} s)"
                if not age < -max_state_age
                else f"state stamp is {-age:.3f} s in the future: clocks not synchronised"
            )
        return s, age

    def at(self, sample: StateSample, age: float, goals: torch.Tensor) -> Evaluation:
        """Scores of goals [M, goal_dim] at ``sample`` (EvaluatorUnavailableError if bad)."""
        try:
            # a copy outside inference mode: the caller may change it in place
            values = self.monitor.values_at(sample.state, goals).clone()
        except (InvalidInputError, MonitorError) as exc:
            raise EvaluatorUnavailableError(str(exc)) from exc
        return Evaluation(
            values,
            age,
            sample.stamp_ns,
            self.monitor.name,
            self.op.approve,
            self.op.suggest,
            self.op.text,
            bool(self.monitor.baseline),
        )

    def evaluate(self, goals: torch.Tensor, now_ns: int, max_state_age: float) -> Evaluation:
        """Scores of goals [M, goal_dim] at the newest state, no older than ``max_state_age``.

        Raises EvaluatorUnavailableError with the reason when nothing may be evaluated.
        """
        return self.at(*self.fresh(now_ns, max_state_age), goals)
