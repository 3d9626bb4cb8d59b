"""A client of the graph (requests, answers, resets; decisions and outcomes), for scripts.

Used by the session command, the replayer, the benchmark and the tests; it spins its own node
in the caller's thread.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from salt_msgs.msg import ExecutionOutcome, GoalRequest, GoalSuggestion, StateStamped
from salt_msgs.srv import EvaluateGoals, EvaluateStates, ResetState, RespondToSuggestion

from salt_ros.ros import interfaces as names
from salt_ros.ros import trace
from salt_ros.ros.base_node import SaltNode


class GraphClient:
    """Publishes goal requests and collects what the graph answers."""

    def __init__(self, name: str = "salt_client", namespace: str = names.NAMESPACE):
        self.node = SaltNode(name, namespace=namespace)
        self.namespace = namespace
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(GoalRequest, names.GOAL_REQUEST, names.REQUESTS)
        self.suggestions: list[GoalSuggestion] = []
        self.outcomes: list[ExecutionOutcome] = []
        self.states: list[StateStamped] = []
        self.node.create_subscription(
            GoalSuggestion, names.SUGGESTION, self._on_suggestion, names.SUGGESTIONS
        )
        self.node.create_subscription(ExecutionOutcome, names.OUTCOME, self.outcomes.append, 10)
        self.node.create_subscription(StateStamped, names.STATE, self.states.append, 10)
        self.reset_cli = self.node.create_client(ResetState, names.RESET)
        self.respond_cli = self.node.create_client(RespondToSuggestion, names.RESPOND)
        self.eval_cli = self.node.create_client(EvaluateGoals, names.EVALUATE_GOALS)
        self.states_cli = self.node.create_client(EvaluateStates, names.EVALUATE_STATES)
        self.diagnostics: dict[str, dict[str, str]] = {}  # latest key/values per status name
        self.node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diagnostics, 10)

    def status(self, node: str) -> dict[str, str]:
        """The latest diagnostic values of one of the graph's nodes ({} before the first)."""
        return self.diagnostics.get(names.status_name(node, self.namespace), {})

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diagnostics[st.name] = {kv.key: kv.value for kv in st.values}

    def spin_until(self, cond, timeout: float = 20.0) -> bool:
        """Spin until ``cond()`` holds or the timeout passes; returns whether it held."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            # One executor for the client's life: rclpy.spin_once(node) would build a new wait
            # set around the node on every call (milliseconds each).
            self.executor.spin_once(timeout_sec=0.02)
            if cond():
                return True
        return False

    def wait_ready(self, timeout: float = 60.0) -> bool:
        """States flowing, services up, the filter seeing both peers, monitor and executor linked.

        The last conditions matter: the filter discovers the executor's action server and the
        monitor the bridge's states on their own, and a request sent before that is answered
        UNAVAILABLE.
        """
        deadline = time.monotonic() + timeout

        def left() -> float:
            return max(0.0, deadline - time.monotonic())

        def filter_ready() -> bool:
            d = self.status("goal_filter")
            m = self.status("reach_avoid_monitor")
            e = self.status("policy_executor")
            peers = d.get("monitor_ready") == "True" and d.get("executor_ready") == "True"
            # The monitor and the executor have states (the executor refuses goals until then),
            # and hear each other: discovery goes pair by pair, and a run whose values do not
            # reach the executor is stopped after monitor_timeout (seen once in a replay).
            return (
                peers
                and float(m.get("state_age_s", "inf")) < 1.0
                and float(e.get("state_age_s", "inf")) < 1.0
                and m.get("executor_heard") == "True"
                and e.get("monitor_heard") == "True"
            )

        return (
            self.spin_until(lambda: len(self.states) > 3, left())
            and bool(self.respond_cli.wait_for_service(timeout_sec=left()))
            and bool(self.eval_cli.wait_for_service(timeout_sec=left()))
            and self.spin_until(filter_ready, left())
        )

    def call(self, client, req, timeout: float = 10.0):
        """Call a service and wait for its response (None on timeout)."""
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        fut = client.call_async(req)
        return fut.result() if self.spin_until(fut.done, timeout) else None

    def reset_seed(self, seed: int, timeout: float = 30.0) -> bool:
        """Start episode ``seed`` (robosuite) and wait for its first states."""
        # An idle bridge publishes step 0 as well: wait for a state stamped after the answer.
        resp = self.call(self.reset_cli, ResetState.Request(seed=int(seed)))
        if resp is None or not resp.ok:
            return False
        after = self.node.get_clock().now().nanoseconds

        def fresh() -> bool:
            if not self.states:
                return False
            m = self.states[-1]
            stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            return stamp > after and m.step == 0

        return self.spin_until(fresh, timeout)

    def request_object(self, rid: str, object_id: str, intent: str = "", timeout: float = 20.0):
        """Request an object goal; returns the suggestion for ``rid`` (None on timeout)."""
        msg = GoalRequest(
            request_id=rid, kind=GoalRequest.DISCRETE, object_id=object_id, intent=intent
        )
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = names.WORLD_FRAME
        return self.publish_and_wait(msg, timeout)

    def values(self, goals: list[list[float]], max_age: float = 0.5):
        """V of each goal at the monitor's latest state (None if the monitor cannot answer)."""
        flat = [float(v) for g in goals for v in g]
        req = EvaluateGoals.Request(goals=flat, goal_dim=len(goals[0]), max_state_age=max_age)
        resp = self.call(self.eval_cli, req)
        return list(resp.values) if resp is not None and resp.ok else None

    def state_values(self, states: list[list[float]], goals: list[list[float]]):
        """The monitor's answer for V at ``states`` (one goal, or one per state); None if none."""
        req = EvaluateStates.Request(
            states=[float(v) for s in states for v in s],
            state_dim=len(states[0]) if states else 0,
            goals=[float(v) for g in goals for v in g],
            goal_dim=len(goals[0]) if goals else 0,
        )
        return self.call(self.states_cli, req)

    def reset(self, state: list[float]) -> bool:
        """Reset the simulator to ``state`` and wait for a few states from it."""
        resp = self.call(self.reset_cli, ResetState.Request(state=[float(v) for v in state]))
        if resp is None or not resp.ok:
            return False
        target = [float(v) for v in state]

        def at_reset_state(m) -> bool:
            return m.step == 0 and all(
                abs(a - b) < 1e-4 for a, b in zip(m.state, target, strict=False)
            )

        # States published before the reset may still arrive: wait for ones from the reset
        # state, then a few more so that every subscriber has it.
        n = len(self.states)
        if not self.spin_until(lambda: any(at_reset_state(m) for m in self.states[n:]), 10):
            return False
        k = len(self.states)
        return self.spin_until(lambda: len(self.states) > k + 2, 10)

    def request(self, rid: str, position, intent: str = "", timeout: float = 10.0):
        """Publish a continuous goal request and wait for its suggestion (None on timeout)."""
        msg = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS, intent=intent)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = names.WORLD_FRAME
        msg.position.x, msg.position.y = float(position[0]), float(position[1])
        return self.publish_and_wait(msg, timeout)

    def publish_and_wait(self, msg: GoalRequest, timeout: float = 10.0):
        """Publish a request message and wait for the suggestion with its id."""
        trace.point("client_publish")
        self.pub.publish(msg)
        if not self.spin_until(lambda: self.suggestion(msg.request_id) is not None, timeout):
            return None
        return self.suggestion(msg.request_id)

    def _on_suggestion(self, msg: GoalSuggestion) -> None:
        trace.point("client_receive")
        self.suggestions.append(msg)

    def suggestion(self, rid: str):
        """The latest suggestion received for a request id."""
        return next((s for s in reversed(self.suggestions) if s.request_id == rid), None)

    def respond(self, rid: str, accept: bool):
        """Answer a suggestion on /salt/respond."""
        return self.call(
            self.respond_cli, RespondToSuggestion.Request(request_id=rid, accept=accept)
        )

    def outcome(self, rid: str, timeout: float = 30.0):
        """Wait for the execution outcome of a request id (None on timeout)."""

        def find():
            return next((o for o in self.outcomes if o.request_id == rid), None)

        self.spin_until(lambda: find() is not None, timeout)
        return find()

    def close(self) -> None:
        """Destroy the node and its executor."""
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()
