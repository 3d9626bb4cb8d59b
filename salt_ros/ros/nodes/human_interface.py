"""human_interface: a person's terminal to the goal filter, or a scripted stand-in for one.

Shows every suggestion and execution outcome. ``mode:=interactive`` reads commands from the
terminal: ``goal Y [intent...]`` requests the goal (3, Y), ``object ID [intent...]`` the object
ID (for example ``object red_mug drinking soup``); ``y``/``n`` answers the pending suggestion.
``mode:=accept`` / ``mode:=reject`` answer every suggestion so; ``mode:=file`` takes the answers
(``accept`` / ``reject``, one per line, in order) from ``answers_file``.
"""

from __future__ import annotations

import sys
import threading
import uuid
from collections import deque
from pathlib import Path

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from salt_msgs.msg import ExecutionOutcome, GoalRequest, GoalSuggestion
from salt_msgs.srv import RespondToSuggestion

from salt_ros.core.outcome import outcome_name
from salt_ros.ros import interfaces as names
from salt_ros.ros.common import ParameterError, declare, run
from salt_ros.safety.goal_filter import status_name

MODES = ("interactive", "accept", "reject", "file")


class HumanInterface(Node):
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
        io = ReentrantCallbackGroup()
        self.client = self.create_client(RespondToSuggestion, names.RESPOND, callback_group=io)
        self.pub = self.create_publisher(GoalRequest, names.GOAL_REQUEST, 10)
        self.create_subscription(GoalSuggestion, names.SUGGESTION, self.on_suggestion, 10)
        self.create_subscription(ExecutionOutcome, names.OUTCOME, self.on_outcome, 10)
        self.pending: str | None = None
        if self.mode == "interactive":
            threading.Thread(target=self.read_terminal, daemon=True).start()
            self.say(
                "type `goal Y [intent]` to request (3, Y) or `object ID [intent]` an object; "
                "answer suggestions with y / n"
            )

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

    def read_terminal(self) -> None:
        """Interactive mode: goals and answers from stdin."""
        for raw in sys.stdin:
            words = raw.split()
            if not words:
                continue
            if words[0] in ("y", "n") and self.pending:
                rid, self.pending = self.pending, None
                self.answer(rid, words[0] == "y")
            elif words[0] == "goal" and len(words) >= 2:
                try:
                    y = float(words[1])
                except ValueError:
                    self.say(f"not a number: {words[1]!r}")
                    continue
                msg = GoalRequest(
                    request_id=f"hi-{uuid.uuid4().hex[:8]}", intent=" ".join(words[2:])
                )
                msg.header.stamp = self.get_clock().now().to_msg()
                msg.position.x, msg.position.y = 3.0, y
                self.pub.publish(msg)
            elif words[0] == "object" and len(words) >= 2:
                msg = GoalRequest(
                    request_id=f"hi-{uuid.uuid4().hex[:8]}",
                    kind=GoalRequest.DISCRETE,
                    object_id=words[1],
                    intent=" ".join(words[2:]),
                )
                msg.header.stamp = self.get_clock().now().to_msg()
                self.pub.publish(msg)
            else:
                self.say("commands: `goal Y [intent]`, `object ID [intent]`, `y`, `n`")


def main() -> None:
    """Entry point: ``ros2 run salt_ros human_interface``."""
    run(HumanInterface)


if __name__ == "__main__":
    main()
