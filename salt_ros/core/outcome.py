"""How a rollout or an execution ends: one enum, and the one ground-truth rule.

The numbers are those of salt_msgs (``ExecuteGoal`` result and ``ExecutionOutcome``), so an
outcome travels from a batched rollout to a message unchanged. ``RUNNING`` marks a rollout that
has not ended yet; it never appears in a message.

Ground truth (shared with the value's definition): success if some step tau has ``l <= 0``
while ``h <= 0`` at every step up to and including tau; failure if ``h > 0`` comes first; a
timeout if neither happens within the horizon. Timeouts count as failures.
"""

from __future__ import annotations

from enum import IntEnum

import torch


class Outcome(IntEnum):
    """Outcome codes; the same numbers as salt_msgs/ExecuteGoal result codes."""

    REACHED = 0
    FAILED = 1  # entered the failure set
    TIMED_OUT = 2  # the episode ended before the target was reached
    PREEMPTED = 3  # a newer goal or a cancel replaced it
    STOPPED = 4  # the state went stale or the run could not go on; zero command sent
    RUNNING = -1  # not ended yet (rollouts only; never in a message)


def outcome_name(code: int) -> str:
    """Name of an outcome code (the number itself if unknown)."""
    return Outcome(code).name if code in Outcome._value2member_map_ else str(code)


def step_outcome(env, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
    """Outcome decided at these states, int8 [N]: the one definition of the ground-truth rule.

    FAILED where h > 0, REACHED where l <= 0 with h <= 0, RUNNING where neither. ``env`` is any
    environment (its ``margin_pair``: ``target_margin`` and ``failure_margin``).
    """
    lm, h = env.margin_pair(states, goals)
    out = torch.full((states.shape[0],), int(Outcome.RUNNING), dtype=torch.int8)
    out[h > 0] = Outcome.FAILED
    out[(h <= 0) & (lm <= 0)] = Outcome.REACHED
    return out
