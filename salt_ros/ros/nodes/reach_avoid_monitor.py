"""reach_avoid_monitor: V(s; g) for the active goal, and batch evaluation of candidate goals.

Loads a monitor implementation by its ``monitor`` parameter, every model verified against its
manifest: ``salt`` (the reach-avoid value network ``model_dir``/``model_file``), or one of the
Table II baselines, ``ensemble`` (the 5 BC members' action variance against ``epsilon``) and
``rewardsum`` (the sparse-reward return against its threshold). It publishes /salt/monitor for
the goal the executor is running (for the open-loop ensemble this is its per-step check) and
serves /salt/evaluate_goals for the goal filter, always for the latest state and with that
state's stamp and age. It also serves /salt/evaluate_states, V at states a viewer names (the
operator page's value maps, at most ``max_states`` per call), so that what a page draws is the
value this monitor decides with. A baseline answers scores that flag above 0 and names itself
in the answer's ``monitor`` field; the filter then treats a flagged goal as unsafe and says
which monitor flagged it.
"""

from __future__ import annotations

import math
import threading
import time

import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.time import Time
from salt_msgs.msg import GoalRequest, MonitorStatus, StateStamped
from salt_msgs.srv import EvaluateGoals, EvaluateStates

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import ModelError
from salt_ros.ros import interfaces as names
from salt_ros.ros import trace
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    declare_state_timeout,
    declare_threshold,
    diagnostics,
    publisher_of,
    run,
)
from salt_ros.ros.conversions import age_seconds, request_from_msg, state_tensor
from salt_ros.safety.goal_filter import Evaluation, EvaluatorUnavailableError, goal_tensor
from salt_ros.safety.goal_values import GoalValues, StateSample, state_age
from salt_ros.safety.monitor import MonitorError, load_monitor, monitor_names


class ReachAvoidMonitor(SaltNode):
    """The monitor node."""

    def __init__(self):
        super().__init__("reach_avoid_monitor", namespace=names.NAMESPACE)
        kind = declare(
            self,
            "monitor",
            "salt",
            "monitor implementation: salt, a Table II baseline (ensemble, rewardsum), or one "
            "registered under the entry points salt_ros.monitors",
            lambda v: (
                None
                if v in monitor_names()
                else f"unknown monitor; known: {', '.join(monitor_names())}"
            ),
        )
        model_dir = declare(self, "model_dir", "", "model folder; empty: the shipped models")
        model_file = declare(self, "model_file", "value.pt", "value network file in model_dir")
        epsilon = declare(
            self,
            "epsilon",
            -1.0,
            "ensemble: flag when the action variance exceeds this; < 0: the task's (paper) value",
            lambda v: None if v == v else "must be a number",
        )
        rs_threshold = declare(
            self,
            "rewardsum_threshold",
            float("nan"),
            "rewardsum: flag when the return is below this; NaN: the one in its manifest",
        )
        self.max_states = declare(
            self,
            "max_states",
            50_000,
            "evaluate_states: the most states one call may ask for (each call holds the node "
            "for about 1 ms per 1,000 states)",
            bounds=(1, 1000000),
        )
        threshold = declare_threshold(self)
        self.state_timeout = declare_state_timeout(self)
        self.env = declare_env(self)
        try:
            self.monitor = load_monitor(
                kind,
                self.env,
                model_dir or None,
                value_file=model_file,
                threshold=0.0,  # set below, from the operating point
                epsilon=None if epsilon < 0 else epsilon,
                rewardsum_threshold=None if math.isnan(rs_threshold) else rs_threshold,
            )
        except (ModelError, InvalidInputError, KeyError) as exc:
            raise ParameterError(f"cannot load the {kind} monitor's models: {exc}") from exc
        try:  # the monitor states it: a value's calibration, a baseline's 0
            self.op = self.monitor.operating_point(threshold)
        except ValueError as exc:
            raise ParameterError(f"cannot use the value model's calibration: {exc}") from exc
        self.monitor.flag_threshold = self.op.approve  # /salt/monitor flags above tau_a
        self.get_logger().info(f"operating point: {self.op.text}")
        for n in (1, 100, 1, 100):  # TorchScript optimises on first calls: not on a request
            self.monitor.values(self.env.sample_states(n), self.env.sample_goals(n))
        sha = getattr(self.monitor, "info", {}).get("sha256", "?")[:12]
        self.model = f"{self.monitor.describe()}: {self.monitor.source or kind} sha256:{sha}"
        self.lock = threading.Lock()
        # The newest state and the rules every evaluation follows (salt_ros.safety.goal_values;
        # a goal_filter in this process calls them directly: filter_with_monitor).
        self.values = GoalValues(self.monitor, self.op)
        self.state_stamp = None
        self.goal_msg: GoalRequest | None = None
        self.goal: torch.Tensor | None = None
        self.loop_ms = math.nan
        self.pub = self.create_publisher(MonitorStatus, names.MONITOR, 10)
        self.diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        # Keep only the newest state: rclpy takes one message per subscription before serving
        # a request, so after a long callback (a value map) a deeper queue would have a request
        # judged on the oldest waiting state, which may predate a reset.
        self.state_sub = self.create_subscription(StateStamped, names.STATE, self.on_state, 1)
        self.goal_sub = self.create_subscription(
            GoalRequest, names.ACTIVE_GOAL, self.on_goal, names.LATCHED
        )
        self.create_service(EvaluateGoals, names.EVALUATE_GOALS, self.on_evaluate)
        self.create_service(EvaluateStates, names.EVALUATE_STATES, self.on_evaluate_states)
        self.create_timer(1.0, self.publish_diagnostics)
        Needs(
            self,
            dict([publisher_of(self.state_sub, "sim_bridge or robot_adapter")]),
            "every evaluation is answered 'no state received yet' (not ok)",
        )

    def on_goal(self, msg: GoalRequest) -> None:
        """Track the goal being executed (an empty request_id means none)."""
        goal = None
        if msg.request_id:
            try:
                goal = goal_tensor(self.env, request_from_msg(msg))
            except InvalidInputError as exc:
                self.get_logger().warn(f"ignoring active goal: {exc}")
        with self.lock:
            self.goal_msg, self.goal = (msg, goal) if goal is not None else (None, None)

    def on_state(self, msg: StateStamped) -> None:
        """Keep the latest state; publish V for the active goal."""
        self.report(msg, self.observe(msg))

    def observe(self, msg: StateStamped) -> torch.Tensor:
        """Keep a state as the latest; returns it as a tensor."""
        s = state_tensor(msg.state)
        done = bool(msg.done) or msg.step >= self.env.horizon
        self.values.observe(
            StateSample(s, Time.from_msg(msg.header.stamp).nanoseconds, int(msg.step), done)
        )
        with self.lock:
            self.state_stamp = msg.header.stamp
        return s

    def report(self, msg: StateStamped, s: torch.Tensor) -> None:
        """Publish V for the active goal at the state ``msg`` (``s``), if a goal is active."""
        with self.lock:
            goal, goal_msg = self.goal, self.goal_msg
        if goal is None:
            return
        t0 = time.perf_counter()
        out = MonitorStatus()
        out.header.stamp = self.get_clock().now().to_msg()
        out.header.frame_id = names.WORLD_FRAME  # of the state it judged
        out.state_stamp = msg.header.stamp
        out.goal = goal_msg
        out.threshold = self.op.approve
        out.model = self.model
        try:
            out.value = float(self.monitor.values_at(s, goal.reshape(1, -1))[0])
        except (InvalidInputError, MonitorError) as exc:
            self.get_logger().warn(f"cannot evaluate the active goal: {exc}")
            out.value = math.nan
        out.safe = bool(out.value <= self.op.approve)
        self.pub.publish(out)
        self.loop_ms = 1e3 * (time.perf_counter() - t0)

    def on_evaluate(self, req: EvaluateGoals.Request, resp: EvaluateGoals.Response):
        """Values of candidate goals for the latest state; ok=False with a reason otherwise."""
        trace.point("monitor_request")
        resp.ok, resp.values, resp.monitor = False, [], self.monitor.name
        resp.baseline = bool(self.monitor.baseline)
        resp.approve_threshold, resp.suggest_threshold = self.op.approve, self.op.suggest
        resp.operating_point = self.op.text
        now = self.get_clock().now().nanoseconds
        try:
            sample, age = self.values.fresh(now, self.limit(req.max_state_age))
        except EvaluatorUnavailableError as exc:
            resp.message = str(exc)
            s = self.values.sample
            if s is not None and not s.done:
                resp.state_stamp = Time(nanoseconds=s.stamp_ns).to_msg()
                resp.state_age = state_age(now, s.stamp_ns)
            return resp
        resp.state_stamp, resp.state_age = Time(nanoseconds=sample.stamp_ns).to_msg(), age
        dim = int(req.goal_dim)
        n = len(req.goals)
        if dim != self.env.goal_space.dim or n == 0 or n % dim:
            resp.message = f"need a non-empty multiple of goal_dim {self.env.goal_space.dim}"
            return resp
        goals = torch.tensor(list(req.goals), dtype=torch.float32).reshape(-1, dim)
        try:
            trace.point("monitor_values")
            resp.values = self.values.at(sample, age, goals).values.tolist()  # floats at once
        except EvaluatorUnavailableError as exc:
            resp.message = str(exc)
            return resp
        resp.ok, resp.message = True, ""
        trace.point("monitor_answer")
        return resp

    def limit(self, max_state_age: float) -> float:
        """The age limit of a request: its own if positive, else this node's state_timeout."""
        return max_state_age if max_state_age > 0 else self.state_timeout

    def evaluate(
        self, goals: torch.Tensor, max_state_age: float = 0.0, take_state: bool = True
    ) -> Evaluation:
        """Values of goals [M, goal_dim] at the newest state (EvaluatorUnavailableError: why).

        The same rules as the evaluate_goals service, without DDS: a goal_filter in this
        process calls it directly (filter_with_monitor). ``take_state=False``: at the state
        held now, which the filter has handed a goal over at (its ``pin``).
        """
        if take_state:
            self.take_waiting_state()
        now = self.get_clock().now().nanoseconds
        return self.values.evaluate(goals, now, self.limit(max_state_age))

    def take_waiting_state(self, report: bool = True):
        """Take a state that waits in the subscription now, as its callback would.

        A goal_filter in this process decides on the thread that runs this node's callbacks:
        a state that arrived during the filter's own callback (a reset's, just before the
        request) would otherwise wait for the executor's next turn, after the decision. Only
        from that thread: the executor takes from the same subscription.

        ``report=False``: the active goal's value at it is left to the caller, who gets a
        function that publishes it (or None when no state waited).
        """
        sub = self.state_sub
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            return None
        msg = taken[0]
        s = self.observe(msg)
        if report:
            self.report(msg, s)
            return None
        return lambda: self.report(msg, s)

    def on_evaluate_states(self, req: EvaluateStates.Request, resp: EvaluateStates.Response):
        """V at the states asked for (a viewer's); ok=False with a reason for bad input."""
        resp.ok, resp.values, resp.monitor = False, [], self.monitor.name
        resp.approve_threshold, resp.suggest_threshold = self.op.approve, self.op.suggest
        resp.operating_point = self.op.text
        sdim, gdim = int(req.state_dim), int(req.goal_dim)
        ns, ng = len(req.states), len(req.goals)
        if sdim != self.env.state_space.dim or ns == 0 or ns % sdim:
            resp.message = f"need a non-empty multiple of state_dim {self.env.state_space.dim}"
            return resp
        if gdim != self.env.goal_space.dim or ng == 0 or ng % gdim:
            resp.message = f"need a non-empty multiple of goal_dim {self.env.goal_space.dim}"
            return resp
        n = ns // sdim
        if n > self.max_states:
            resp.message = f"{n} states asked for; at most {self.max_states} (max_states)"
            return resp
        states = torch.tensor(list(req.states), dtype=torch.float32).reshape(n, sdim)
        goals = torch.tensor(list(req.goals), dtype=torch.float32).reshape(-1, gdim)
        if goals.shape[0] == 1:
            goals = goals.expand(n, -1)
        elif goals.shape[0] != n:
            resp.message = f"{n} states but {goals.shape[0]} goals: one goal, or one per state"
            return resp
        try:
            with torch.no_grad():
                resp.values = self.monitor.values(states, goals).to(torch.float64).tolist()
        except (InvalidInputError, MonitorError) as exc:
            resp.message = str(exc)
            return resp
        resp.ok, resp.message = True, ""
        return resp

    def publish_diagnostics(self) -> None:
        """Data age, loop time and model, once a second."""
        with self.lock:
            stamp = self.state_stamp
        age = age_seconds(self.get_clock().now(), stamp) if stamp is not None else math.inf
        stale = not age <= self.state_timeout
        level = DiagnosticStatus.WARN[0] if stale else DiagnosticStatus.OK[0]
        msg = "no fresh state" if stale else "ok"
        self.diag.publish(
            diagnostics(
                self,
                level,
                msg,
                {
                    "state_age_s": f"{age:.3f}",
                    # the executor's active goal: without it no running goal gets its value
                    "executor_heard": self.goal_sub.get_publisher_count() > 0,
                    "loop_ms": f"{self.loop_ms:.3f}",
                    "model_loaded": True,
                    "model": self.model,
                    "monitor": self.monitor.name,
                    "operating_point": self.op.text,
                    "calibrated": self.op.calibrated,
                    "approve_threshold": f"{self.op.approve:g}",
                    "suggest_threshold": f"{self.op.suggest:g}",
                },
            )
        )


def main() -> None:
    """Entry point: ``ros2 run salt_ros reach_avoid_monitor``."""
    run(ReachAvoidMonitor, threads=1)


if __name__ == "__main__":
    main()
