"""human_interface: a person's terminal to the goal filter, or a scripted stand-in for one.

Shows every suggestion and execution outcome. ``mode:=interactive`` reads commands from the
terminal, once the goal filter is listening (it says so): ``goal Y [intent...]`` requests the
goal (3, Y) and ``goal X Y [intent...]`` the goal (X, Y); ``object ID [intent...]`` the object
ID (for example ``object red_mug drinking soup``); ``y``/``n`` answers the pending suggestion;
``reset`` starts from a state where a request is refused and an alternative proposed (the
task's ``try_start``), ``reset initial`` from the bridge's initial state, ``reset X Y PHI`` from
that state, ``reset SEED`` the episode SEED (tabletop); ``status`` shows the robot, the pending
suggestion and the last decision and outcome; ``help`` lists the commands. Run it where a
person can type: ``ros2 run salt_ros human_interface`` in a terminal of its own (the launch
files start the rest of the graph and say so).
``mode:=accept`` / ``mode:=reject`` answer every suggestion so; ``mode:=file`` takes the answers
(``accept`` / ``reject``, one per line, in order) from ``answers_file``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
import uuid
from collections import deque
from pathlib import Path

from rclpy.callback_groups import ReentrantCallbackGroup
from salt_msgs.msg import ExecutionOutcome, GoalRequest, GoalSuggestion, StateStamped
from salt_msgs.srv import EvaluateGoals, ResetState, RespondToSuggestion

from salt_ros.core.outcome import outcome_name
from salt_ros.ros import interfaces as names
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    describing,
    publisher_of,
    run,
    server_of,
)
from salt_ros.safety.goal_filter import status_name
from salt_ros.tasks import get_task

MODES = ("interactive", "accept", "reject", "file")

HELP = """commands:
  goal Y [intent]        request the goal (3, Y) (navigation); goal X Y [intent]: (X, Y)
  object ID [intent]     request an object (tabletop), e.g. object red_mug drinking soup
  y / n                  accept / reject the pending suggestion
  reset                  a start where a request is refused and an alternative proposed
  reset initial          the bridge's initial state; reset X Y PHI: that state;
                         reset SEED: the tabletop episode SEED
  status                 the robot, the pending suggestion, the last decision and outcome
  help                   this list; Ctrl-C or Ctrl-D ends"""


def _floats(words: list[str]) -> list[float] | None:
    """The words as finite floats, or None if any is not one."""
    try:
        values = [float(w) for w in words]
    except ValueError:
        return None
    return values if all(math.isfinite(v) for v in values) else None


class HumanInterface(SaltNode):
    """The human interface node."""

    def __init__(self):
        super().__init__("human_interface", namespace=names.NAMESPACE)
        self.mode = declare(
            self,
            "mode",
            "interactive",
            f"one of {MODES}",
            lambda v: None if v in MODES else f"must be one of {MODES}",
        )
        self.answers: deque[bool] = deque()
        if self.mode == "file":
            path = Path(declare(self, "answers_file", "", "answers, one per line"))
            if not path.is_file():
                raise ParameterError(f"parameter 'answers_file': no such file {str(path)!r}")
            for line in path.read_text().split():
                if line not in ("accept", "reject"):
                    raise ParameterError(f"answers_file: {line!r} is not accept or reject")
                self.answers.append(line == "accept")
        self.env = declare_env(self)
        self.task = get_task(self.env.name)
        io = ReentrantCallbackGroup()
        self.client = self.create_client(RespondToSuggestion, names.RESPOND, callback_group=io)
        self.reset_cli = self.create_client(ResetState, names.RESET, callback_group=io)
        self.eval_cli = self.create_client(EvaluateGoals, names.EVALUATE_GOALS, callback_group=io)
        self.pub = self.create_publisher(GoalRequest, names.GOAL_REQUEST, names.REQUESTS)
        suggestion_sub = self.create_subscription(
            GoalSuggestion, names.SUGGESTION, self.on_suggestion, 10
        )
        self.create_subscription(ExecutionOutcome, names.OUTCOME, self.on_outcome, 10)
        self.create_subscription(StateStamped, names.STATE, self.on_state, 10)
        self.pending: str | None = None
        self.state: StateStamped | None = None
        self.state_wall = -math.inf
        self.last_decision = "none yet"
        self.last_outcome = "none yet"
        Needs(
            self,
            dict(
                [
                    publisher_of(suggestion_sub, "goal_filter"),
                    server_of(self.client, "goal_filter"),
                ]
            ),
            "no request can be decided and no suggestion answered",
            group=io,
        )
        self.closing = False  # set before the node's entities go (destroy_node)
        if self.mode == "interactive" and not describing():  # --help reads no terminal
            threading.Thread(target=self.read_terminal, daemon=True).start()

    def destroy_node(self):
        """Destroy the node, telling the terminal thread first.

        Its next look at the graph would find a destroyed publisher or client (rclpy's
        InvalidHandle) and print a traceback at a Ctrl-C.
        """
        self.closing = True
        return super().destroy_node()

    def filter_listening(self) -> bool:
        """Whether the goal filter takes requests and answers (so nothing typed is lost)."""
        return self.pub.get_subscription_count() > 0 and self.client.service_is_ready()

    def on_state(self, m: StateStamped) -> None:
        """Keep the latest state for ``status``."""
        self.state, self.state_wall = m, time.monotonic()

    def say(self, text: str) -> None:
        """Print for the person (stdout, flushed)."""
        print(text, flush=True)

    def on_suggestion(self, m: GoalSuggestion) -> None:
        """Show a decision; answer it in scripted modes."""
        name = status_name(m.status)
        line = f"[{m.request_id}] {name}: V(g_h)={m.requested_value:+.4f}"
        if m.status == GoalSuggestion.ALTERNATIVE:
            p = m.proposed.position
            what = (
                m.proposed.object_id
                if m.proposed.kind == GoalRequest.DISCRETE
                else f"({p.x:.2f}, {p.y:.2f})"
            )
            line += f" -> proposed {what} V={m.proposed_value:+.4f} d={m.distance:.3f}"
        self.say(f"{line}  ({m.reason})")
        self.last_decision = line
        if m.status != GoalSuggestion.ALTERNATIVE:
            return
        if self.mode == "interactive":
            self.pending = m.request_id
            self.say("accept the proposed goal? [y/n]")
        elif self.mode == "file":
            if self.answers:
                self.answer(m.request_id, self.answers.popleft())
            else:
                self.say("no answers left in the file; leaving it unanswered")
        else:
            self.answer(m.request_id, self.mode == "accept")

    def on_outcome(self, m: ExecutionOutcome) -> None:
        """Show how an execution ended."""
        self.last_outcome = f"[{m.request_id}] {outcome_name(m.outcome)}: {m.reason}"
        self.say(f"[{m.request_id}] outcome {outcome_name(m.outcome)}: {m.reason}")

    def answer(self, request_id: str, accept: bool) -> None:
        """Send the answer to /salt/respond and show the filter's reply."""
        if not self.client.wait_for_service(timeout_sec=2.0):
            self.say("goal_filter is not available: answer not sent")
            return
        future = self.client.call_async(
            RespondToSuggestion.Request(request_id=request_id, accept=accept)
        )
        future.add_done_callback(
            lambda f: self.say(
                f"[{request_id}] {'accepted' if accept else 'rejected'}: "
                f"{f.result().message if f.result() else 'no reply'}"
            )
        )

    def monitor_judges(self) -> bool:
        """Whether the monitor answers a probe evaluation on a fresh state (the graph is up)."""
        if not self.eval_cli.service_is_ready():
            return False
        import torch

        goal = self.env.sample_goals(1, torch.Generator().manual_seed(0))[0].tolist()
        req = EvaluateGoals.Request(goals=goal, goal_dim=len(goal), max_state_age=1.0)
        done = threading.Event()
        future = self.eval_cli.call_async(req)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(2.0):
            return False
        return bool(future.result() is not None and future.result().ok)

    def wait_for_filter(self) -> bool:
        """Block until the graph can decide (saying so while not); False on shutdown.

        Ready means the goal filter takes requests and answers, and the monitor judges a probe
        goal on a fresh state: a request typed before that would be lost or refused.
        """
        told = False
        while not (self.filter_listening() and self.monitor_judges()):
            if not told:
                self.say("waiting for goal_filter (requests typed now would be lost) ...")
                told = True
            if self.closing or not self.context.ok():
                return False
            time.sleep(0.2)
        hint = f"; try `reset`: {self.task.try_hint}" if self.task.try_hint else ""
        self.say(f"goal_filter is listening ({self.task.name}){hint}. Type `help` for commands.")
        return True

    def read_terminal(self) -> None:
        """Interactive mode: goals, answers and commands from stdin, once the filter listens."""
        try:
            self._read_terminal()
        except Exception:  # noqa: BLE001 - only while stopping; a bug otherwise, raised
            if not self.closing:
                raise

    def _read_terminal(self) -> None:
        if not sys.stdin.isatty():
            self.say(
                "human_interface: stdin is not a terminal (started by `ros2 launch`?). To type "
                "requests, run `ros2 run salt_ros human_interface` in a terminal of its own."
            )
        if not self.wait_for_filter():
            return
        for raw in sys.stdin:
            words = raw.split()
            if words:
                self.command(words)
        self.say("stdin closed: no more commands (decisions and outcomes are still shown)")

    def command(self, words: list[str]) -> None:
        """Carry out one typed command."""
        head, rest = words[0].lower(), words[1:]
        if head in ("y", "n"):
            if self.pending:
                rid, self.pending = self.pending, None
                self.answer(rid, head == "y")
            else:
                self.say("no suggestion is waiting for an answer")
        elif head == "goal" and rest:
            two = _floats(rest[:2]) if len(rest) >= 2 else None
            xy, intent = (two, rest[2:]) if two else (_floats(rest[:1]), rest[1:])
            if xy is None:
                self.say(f"not a number: {rest[0]!r} (goal Y or goal X Y)")
                return
            x, y = (3.0, xy[0]) if len(xy) == 1 else xy
            msg = GoalRequest(request_id=f"hi-{uuid.uuid4().hex[:8]}", intent=" ".join(intent))
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = names.WORLD_FRAME
            msg.position.x, msg.position.y = float(x), float(y)
            self.pub.publish(msg)
            self.say(f"[{msg.request_id}] requested ({x:.2f}, {y:.2f})")
        elif head == "object" and rest:
            msg = GoalRequest(
                request_id=f"hi-{uuid.uuid4().hex[:8]}",
                kind=GoalRequest.DISCRETE,
                object_id=rest[0],
                intent=" ".join(rest[1:]),
            )
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = names.WORLD_FRAME
            self.pub.publish(msg)
            self.say(f"[{msg.request_id}] requested object {rest[0]}")
        elif head == "reset":
            self.reset(rest)
        elif head == "status":
            self.say(self.status())
        else:
            if head != "help":
                self.say(f"unknown command {' '.join(words)!r}")
            self.say(HELP)

    def reset(self, rest: list[str]) -> None:
        """Ask the sim_bridge to restart the episode (and show its answer)."""
        req = ResetState.Request()
        if not rest:
            if self.task.try_start:
                req.state = list(self.task.try_start)
            # a seeded task: the next episode (seed -1)
        elif rest[0] != "initial":
            values = _floats(rest)
            if values is None:
                self.say("reset, reset initial, reset X Y PHI or reset SEED")
                return
            if len(values) == 1 and not self.task.try_start:
                req.seed = int(values[0])
            else:
                req.state = values
        if not self.reset_cli.wait_for_service(timeout_sec=2.0):
            self.say("sim_bridge is not available: not reset")
            return
        future = self.reset_cli.call_async(req)
        hint = f" ({self.task.try_hint})" if not rest and self.task.try_hint else ""
        future.add_done_callback(
            lambda f: self.say(
                f"reset: {f.result().message}{hint}"
                if f.result() and f.result().ok
                else f"reset refused: {f.result().message if f.result() else 'no reply'}"
            )
        )

    def status(self) -> str:
        """What ``status`` shows."""
        if self.state is None:
            robot = "no state received yet"
        else:
            m = self.state
            values = ", ".join(f"{n}={v:.3f}" for n, v in zip(m.names, m.state, strict=False))
            age = time.monotonic() - self.state_wall
            robot = f"{m.env} step {m.step}{' (done)' if m.done else ''}, {values[:200]} "
            robot += f"({age:.1f} s ago)"
        filt = "listening" if self.filter_listening() else "NOT listening"
        return (
            f"robot: {robot}\ngoal_filter: {filt}\npending suggestion: "
            f"{self.pending or 'none'}\nlast decision: {self.last_decision}\n"
            f"last outcome: {self.last_outcome}"
        )


def main() -> None:
    """Entry point: ``ros2 run salt_ros human_interface``."""
    run(HumanInterface)


if __name__ == "__main__":
    main()
