"""policy_executor: runs the TorchScript policy towards goals the goal filter hands it.

Serves the /salt/execute_goal action (only the filter calls it). For each new state it checks
the outcome with the environment's margins (reached: l <= 0 with h <= 0; failed: h > 0;
timed out: the episode's horizon), or commands the policy's action on /salt/action. It stops
with the safe zero command when the state goes stale, the goal is preempted or cancelled, or
the episode ends, and reports the outcome as the action result and on /salt/outcome.
"""

from __future__ import annotations

import threading
import time

import torch
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.task import Future
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import ActionStamped, ExecutionOutcome, GoalRequest, StateStamped

from salt_ros.envs import InvalidInputError
from salt_ros.evaluation.rollout import FAILED, REACHED, step_outcome
from salt_ros.model_store import ModelError, load_model, shipped_model_dir
from salt_ros.nodes.common import ParameterError, declare, declare_env, positive, run
from salt_ros.nodes.conversions import request_from_msg, state_tensor
from salt_ros.safety.goal_filter import goal_tensor

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
R = ExecuteGoal.Result


class _Run:
    """One goal being executed."""

    def __init__(self, handle, goal: torch.Tensor, msg: GoalRequest):
        self.handle, self.goal, self.msg = handle, goal, msg
        self.done = threading.Event()
        self.future = Future()
        self.outcome, self.reason, self.steps = R.STOPPED, "", 0
        self.last_state: list[float] = []
        self.last_state_wall = time.monotonic()

    def finish(self, outcome: int, reason: str) -> None:
        if not self.done.is_set():
            self.outcome, self.reason = outcome, reason
            self.done.set()
            self.future.set_result(outcome)


class PolicyExecutor(Node):
    """The executor node."""

    def __init__(self):
        super().__init__("policy_executor")
        model_dir = declare(self, "model_dir", "", "model folder; empty: the shipped models")
        model_file = declare(self, "model_file", "policy.pt", "policy file in model_dir")
        self.state_timeout = declare(
            self, "state_timeout", 0.5, "wall s without state before a safe stop", positive
        )
        self.env = declare_env(self)
        folder = model_dir or shipped_model_dir(self.env.name)
        try:
            self.policy, _ = load_model(
                folder, model_file, kind="policy", env_description=self.env.describe()
            )
        except ModelError as exc:
            raise ParameterError(f"cannot load the policy: {exc}") from exc
        # TorchScript optimises a module on its first calls (hundreds of ms): do it now, not
        # in the control loop.
        with torch.inference_mode():
            for _ in range(3):
                self.policy(torch.zeros(1, self.env.aug_dim))
        self.lock = threading.Lock()
        self.run: _Run | None = None
        group = None  # one thread: execute() is a coroutine that awaits the run's outcome
        self.action_pub = self.create_publisher(ActionStamped, "/salt/action", 10)
        self.active_pub = self.create_publisher(GoalRequest, "/salt/active_goal", LATCHED)
        self.outcome_pub = self.create_publisher(ExecutionOutcome, "/salt/outcome", 10)
        self.create_subscription(
            StateStamped, "/salt/state", self.on_state, 10, callback_group=group
        )
        self.server = ActionServer(
            self,
            ExecuteGoal,
            "/salt/execute_goal",
            execute_callback=self.execute,
            goal_callback=lambda _: GoalResponse.ACCEPT,
            cancel_callback=self.on_cancel,
            callback_group=group,
        )
        self.create_timer(0.05, self.watchdog, callback_group=group)
        self.active_pub.publish(GoalRequest())  # idle

    def stop(self) -> None:
        """The safe zero command."""
        msg = ActionStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.action = [0.0] * self.env.action_space.dim
        self.action_pub.publish(msg)

    def on_cancel(self, handle):
        """A cancel stops the run at once (the safe zero command follows)."""
        with self.lock:
            run_ = self.run
        if run_ is not None and run_.handle is handle:
            run_.finish(R.PREEMPTED, "cancelled")
        return CancelResponse.ACCEPT

    async def execute(self, handle):
        """Run one checked goal to its outcome (preempting any goal still running)."""
        req = handle.request
        try:
            goal = goal_tensor(self.env, request_from_msg(req.goal))
        except InvalidInputError as exc:
            handle.abort()
            return R(outcome=R.STOPPED, reason=f"bad goal: {exc}")
        run_ = _Run(handle, goal, req.goal)
        with self.lock:
            old, self.run = self.run, run_
        if old is not None:
            old.finish(R.PREEMPTED, f"preempted by {req.goal.request_id!r}")
        self.active_pub.publish(req.goal)
        await run_.future
        with self.lock:
            if self.run is run_:
                self.run = None
                self.active_pub.publish(GoalRequest())
        if run_.outcome != R.REACHED:
            self.stop()
        result = R(
            outcome=run_.outcome,
            reason=run_.reason,
            steps=run_.steps,
            final_state=run_.last_state,
        )
        out = ExecutionOutcome(
            request_id=req.goal.request_id,
            goal=req.goal,
            outcome=run_.outcome,
            reason=run_.reason,
            steps=run_.steps,
            final_state=run_.last_state,
        )
        out.header.stamp = self.get_clock().now().to_msg()
        self.outcome_pub.publish(out)
        if handle.is_cancel_requested:
            handle.canceled()
        elif run_.outcome == R.REACHED:
            handle.succeed()
        else:
            handle.abort()
        return result

    def on_state(self, msg: StateStamped) -> None:
        """Check the outcome at this state, else command the policy's action."""
        with self.lock:
            run_ = self.run
        if run_ is None or run_.done.is_set():
            return
        s = state_tensor(msg.state).reshape(1, -1)
        run_.last_state, run_.last_state_wall = list(msg.state), time.monotonic()
        try:
            self.env.check_states(s)
        except InvalidInputError as exc:
            run_.finish(R.STOPPED, f"bad state: {exc}")
            return
        g = run_.goal.reshape(1, -1)
        now = int(step_outcome(self.env, s, g)[0])
        if now == FAILED:
            run_.finish(R.FAILED, f"entered the failure set at step {msg.step}")
            return
        if now == REACHED:
            run_.finish(R.REACHED, f"reached the goal at step {msg.step}")
            return
        if msg.done or msg.step >= self.env.horizon:
            run_.finish(R.TIMED_OUT, f"episode ended at step {msg.step}")
            return
        with torch.inference_mode():
            a = self.policy(self.env.augment(s, g)).reshape(-1)
        out = ActionStamped()
        out.header.stamp = self.get_clock().now().to_msg()
        out.state_stamp = msg.header.stamp
        out.action = [float(v) for v in a]
        self.action_pub.publish(out)
        run_.steps += 1
        run_.handle.publish_feedback(ExecuteGoal.Feedback(steps=run_.steps, state=run_.last_state))

    def watchdog(self) -> None:
        """Safe stop when the state goes stale during an execution."""
        with self.lock:
            run_ = self.run
        if run_ is not None and not run_.done.is_set():
            age = time.monotonic() - run_.last_state_wall
            if age > self.state_timeout:
                run_.finish(R.STOPPED, f"no state for {age:.2f} s: stopped")


def main() -> None:
    """Entry point: ``ros2 run salt_ros policy_executor``."""
    run(PolicyExecutor, threads=1)


if __name__ == "__main__":
    main()
