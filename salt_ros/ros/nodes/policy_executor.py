"""policy_executor: runs the TorchScript policy towards goals the goal filter hands it.

Serves the /salt/execute_goal action, publishes the commands on /salt/action and reports each
outcome as the action result and on /salt/outcome. It accepts only goals the goal filter signed
(``salt_ros.safety.handover``: token, deadline, checked state); anyone else's goal, a late or
replayed one is rejected and the reason logged and counted in /diagnostics. A goal handed over
held waits, admitted but not running, for the filter's signed release on /salt/release_goal (a
cancel drops it; one not released within HELD_FOR_S of its deadline is dropped with a STOPPED
outcome). When to admit, command, stop or finish is decided by the ROS-free
`salt_ros.safety.executor.ExecutionMachine`; this node is plumbing.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future
from rclpy.time import Time
from salt_msgs.action import ExecuteGoal
from salt_msgs.msg import (
    ActionStamped,
    ExecutionOutcome,
    GoalRelease,
    GoalRequest,
    MonitorStatus,
    StateStamped,
)

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import ModelError, load_model
from salt_ros.ros import interfaces as names
from salt_ros.ros import trace
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    declare_handover_secret,
    declare_state_timeout,
    diagnostics,
    positive,
    publisher_of,
    quick_goal_ids,
    run,
)
from salt_ros.ros.conversions import request_from_msg, state_tensor
from salt_ros.safety.executor import Command, ExecutionMachine, Run
from salt_ros.safety.goal_filter import goal_tensor
from salt_ros.safety.handover import Release, Ticket, verify
from salt_ros.tasks import get_task

R = ExecuteGoal.Result
#: s after its hand-over deadline that a held goal waits for its release (the filter sends it
#: at once after its approval, which it publishes by the deadline plus HANDOVER_SLACK, 0.5 s).
HELD_FOR_S = 1.0


@dataclass
class _Held:
    """An admitted goal waiting for its release: ``done`` gets None (run) or why not."""

    done: Future
    request_id: str
    state_stamp_ns: int
    expires_ns: int  # on the graph's clock: the deadline plus HELD_FOR_S


class PolicyExecutor(SaltNode):
    """The executor node."""

    def __init__(self):
        super().__init__("policy_executor", namespace=names.NAMESPACE)
        model_dir = declare(self, "model_dir", "", "model folder; empty: the shipped models")
        model_file = declare(self, "model_file", "policy.pt", "policy file in model_dir")
        self.state_timeout = declare_state_timeout(self)
        self.env = declare_env(self)
        self.secret = declare_handover_secret(self)
        self.refused = 0
        self.last_refusal = ""
        #: Held goals by action goal id (16 bytes), admitted and waiting for their release.
        self.held: dict[bytes, _Held] = {}
        folder = model_dir or get_task(self.env.name).model_dir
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
        monitor_timeout = declare(
            self,
            "monitor_timeout",
            1.0,
            "s without the monitor's value for the running goal before it stops (0: off)",
            lambda v: None if v >= 0 else "must be >= 0 s",
            bounds=(0.0, 60.0),
        )
        watch = declare(
            self,
            "watch_threshold",
            float("nan"),
            "stop a run when the monitor's value of it rises above this while it runs "
            "(Table II's 'any step' monitor); NaN: never",
            lambda v: None if v != v or abs(v) < float("inf") else "must be finite or NaN",
        )
        self.machine = ExecutionMachine(
            self.env,
            self.policy,
            self.state_timeout,
            monitor_timeout=monitor_timeout,
            watch_threshold=watch,
        )
        self.last_outcome = ""
        group = None  # one thread: execute() is a coroutine that awaits the run's outcome
        self.action_pub = self.create_publisher(ActionStamped, names.ACTION, 10)
        self.active_pub = self.create_publisher(GoalRequest, names.ACTIVE_GOAL, names.LATCHED)
        self.outcome_pub = self.create_publisher(ExecutionOutcome, names.OUTCOME, 10)
        state_sub = self.create_subscription(
            StateStamped, names.STATE, self.on_state, 10, callback_group=group
        )
        self.monitor_sub = monitor_sub = self.create_subscription(
            MonitorStatus,
            names.MONITOR,
            lambda m: self.publish_command(self.machine.on_monitor(m.goal.request_id, m.value)),
            10,
            callback_group=group,
        )
        self.server = ActionServer(
            self,
            ExecuteGoal,
            names.EXECUTE_GOAL,
            execute_callback=self.execute,
            goal_callback=self.on_goal,
            handle_accepted_callback=self.on_accepted,
            cancel_callback=self.on_cancel,
            callback_group=group,
            goal_service_qos_profile=names.HANDOVER,
            # Every status message carries every goal still kept, and each client decodes it
            # in Python: at rclpy's 900 s, a filter taking goals for minutes spent half its
            # time decoding statuses. Outcomes are on /salt/outcome; results need not linger.
            result_timeout=declare(
                self,
                "result_timeout",
                1,
                "s a finished goal's result stays available to get_result (rounded to s)",
                positive,
                bounds=(1, 3600),
            ),
        )
        self.create_subscription(
            GoalRelease, names.RELEASE_GOAL, self.on_release, names.RELEASES, callback_group=group
        )
        self.create_timer(0.05, self.watchdog, callback_group=group)
        self.diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.create_timer(1.0, self.publish_diagnostics, callback_group=group)
        self.active_pub.publish(GoalRequest())  # idle
        Needs(
            self,
            dict(
                [
                    publisher_of(state_sub, "sim_bridge or robot_adapter"),
                    publisher_of(monitor_sub, "reach_avoid_monitor"),
                ]
            ),
            "every goal is refused (no fresh state) and a run stops without the monitor",
        )

    def on_goal(self, goal) -> GoalResponse:
        """Admit a handed-over goal only if the filter signed it and it is still current."""
        trace.point("executor_goal")
        g = goal.goal
        p = g.position
        ticket = Ticket(
            g.request_id,
            int(g.kind),
            (p.x, p.y, p.z),
            g.object_id,
            Time.from_msg(goal.deadline).nanoseconds,
            Time.from_msg(goal.state_stamp).nanoseconds,
            bool(goal.hold),
        )
        why = self.machine.admit(
            g.request_id,
            ticket.deadline_ns,
            ticket.state_stamp_ns,
            self.get_clock().now().nanoseconds,
            verify(self.secret, ticket, goal.token),
        )
        if why is None:
            try:
                goal_tensor(self.env, request_from_msg(g))
            except InvalidInputError as exc:
                why = f"bad goal: {exc}"
        if why is None:
            trace.point("executor_accept")
            return GoalResponse.ACCEPT
        self.refuse(g.request_id, why)
        return GoalResponse.REJECT

    def publish_diagnostics(self) -> None:
        """Running goal, refusals and the last refusal's reason, once a second."""
        run_ = self.machine.run
        level = DiagnosticStatus.OK[0]
        self.diag.publish(
            diagnostics(
                self,
                level,
                f"executing {run_.request_id!r}" if run_ is not None else "idle",
                {
                    "state_age_s": f"{self.machine.state_age():.3f}",
                    # Discovery goes pair by pair: a run approved before this hears the
                    # monitor would be stopped for the monitor's silence.
                    "monitor_heard": self.monitor_sub.get_publisher_count() > 0,
                    "refused_goals": self.refused,
                    "last_refusal": self.last_refusal,
                    "last_outcome": self.last_outcome,
                },
            )
        )

    def publish_command(self, cmd: Command, state_stamp=None) -> None:
        """Publish the machine's command (the policy's action or the zero command), if any."""
        if cmd.action is None:
            return
        out = ActionStamped()
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = names.BODY_FRAME
        if state_stamp is not None:
            out.state_stamp = state_stamp
        out.action = [float(v) for v in cmd.action]
        self.action_pub.publish(out)

    def on_accepted(self, handle) -> None:
        """An admitted goal: a held one waits for its release from now on, then it executes.

        Called as the acceptance is sent, before any other callback: a release that follows
        the acceptance at once finds its goal held.
        """
        trace.point("executor_answered")
        req = handle.request
        if req.hold:
            self.held[bytes(handle.goal_id.uuid)] = _Held(
                Future(),
                req.goal.request_id,
                Time.from_msg(req.state_stamp).nanoseconds,
                Time.from_msg(req.deadline).nanoseconds + int(HELD_FOR_S * 1e9),
            )
        handle.execute()

    def on_release(self, msg: GoalRelease) -> None:
        """The filter's release of a held goal: run it if signed and the state still allows."""
        key = bytes(msg.goal_id)
        h = self.held.get(key)
        if not verify(self.secret, Release(key, msg.request_id, msg.approved_value), msg.token):
            self.refuse(msg.request_id, "release not signed by the goal_filter")
        elif h is None or h.done.done() or h.request_id != msg.request_id:
            self.refuse(msg.request_id, "release of no held goal (run, dropped or expired)")
        else:
            trace.point("executor_release")
            why = self.machine.check_state(h.request_id, h.state_stamp_ns)
            if why is not None:
                self.refuse(msg.request_id, f"at its release: {why}")
            h.done.set_result(None if why is None else (f"refused at its release: {why}", True))

    def refuse(self, request_id: str, why: str) -> None:
        """Count and log a refused goal or release (last one in /diagnostics)."""
        self.refused += 1
        self.last_refusal = f"{request_id!r}: {why}"
        self.get_logger().warn(f"refused goal {self.last_refusal}")

    def on_cancel(self, handle):
        """A cancel stops the run at once with the safe zero command (a held goal: dropped)."""
        h = self.held.get(bytes(handle.goal_id.uuid))
        if h is not None and not h.done.done():
            h.done.set_result(("cancelled before its release", False))
        else:
            self.publish_command(self.machine.cancel(handle))
        return CancelResponse.ACCEPT

    async def execute(self, handle):
        """Run one checked goal to its outcome (preempting any goal still running).

        A held goal first waits for its release, and runs only then.
        """
        req = handle.request
        try:
            goal = goal_tensor(self.env, request_from_msg(req.goal))
        except InvalidInputError as exc:
            self.held.pop(bytes(handle.goal_id.uuid), None)
            handle.abort()
            return R(outcome=R.STOPPED, reason=f"bad goal: {exc}")
        h = self.held.get(bytes(handle.goal_id.uuid))
        if h is not None:
            await h.done
            del self.held[bytes(handle.goal_id.uuid)]
            if h.done.result() is not None:
                return self.dropped(handle, *h.done.result())
        future = Future()
        run_ = self.machine.start(
            goal, req.goal.request_id, on_finish=lambda r: future.set_result(r), tag=handle
        )
        self.active_pub.publish(req.goal)
        await future
        if self.machine.run is None:
            self.active_pub.publish(GoalRequest())  # idle
        return self.report(handle, run_)

    def dropped(self, handle, why: str, tell: bool):
        """Close a held goal that never ran; ``tell``: its approval was published, so say why."""
        req = handle.request
        if tell:
            out = ExecutionOutcome(
                request_id=req.goal.request_id, goal=req.goal, outcome=R.STOPPED, reason=why
            )
            out.header.stamp = self.get_clock().now().to_msg()
            out.header.frame_id = names.WORLD_FRAME
            self.outcome_pub.publish(out)
            self.last_outcome = f"{req.goal.request_id!r}: STOPPED ({why})"
        if handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return R(outcome=R.STOPPED if tell else R.PREEMPTED, reason=why)

    def report(self, handle, run_: Run):
        """Publish a finished run's outcome and close its action goal."""
        req = handle.request
        outcome = int(run_.outcome)
        out = ExecutionOutcome(
            request_id=req.goal.request_id,
            goal=req.goal,
            outcome=outcome,
            reason=run_.reason,
            steps=run_.steps,
            final_state=run_.last_state,
        )
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = names.WORLD_FRAME  # of final_state
        self.outcome_pub.publish(out)
        self.last_outcome = f"{req.goal.request_id!r}: {run_.outcome.name} ({run_.reason})"
        if handle.is_cancel_requested:
            handle.canceled()
        elif outcome == R.REACHED:
            handle.succeed()
        else:
            handle.abort()
        return R(
            outcome=outcome, reason=run_.reason, steps=run_.steps, final_state=run_.last_state
        )

    def on_state(self, msg: StateStamped) -> None:
        """Pass a state to the machine; publish its command and the run's progress."""
        stamp = Time.from_msg(msg.header.stamp).nanoseconds
        cmd = self.machine.on_state(state_tensor(msg.state), int(msg.step), bool(msg.done), stamp)
        self.publish_command(cmd, msg.header.stamp)
        run_ = self.machine.run
        if cmd.finished is None and cmd.action is not None and run_ is not None:
            feedback = ExecuteGoal.Feedback(steps=run_.steps, state=run_.last_state)
            run_.tag.publish_feedback(feedback)

    def watchdog(self) -> None:
        """Safe stop when the state goes stale during an execution; drop unreleased goals."""
        self.publish_command(self.machine.watchdog())
        if self.held:
            now = self.get_clock().now().nanoseconds
            for h in self.held.values():
                if now > h.expires_ns and not h.done.done():
                    why = f"not released within {HELD_FOR_S} s of its hand-over deadline"
                    self.refuse(h.request_id, why)
                    h.done.set_result((why, True))


def main() -> None:
    """Entry point: ``ros2 run salt_ros policy_executor``."""
    quick_goal_ids()  # rclpy's action server prints every goal's id, debug level or not
    run(PolicyExecutor, threads=1)


if __name__ == "__main__":
    main()
