"""sim_bridge: steps the simulated environment at the control rate and publishes its state.

Applies the latest command from /salt/action with a zero-order hold; a command older than
``action_timeout`` is dropped and the robot is held still (the safe stop: for the Dubins car,
which has no brake in the model, the bridge stops stepping). ``real_time_factor`` runs the
control loop faster than real time for demos and tests. With ``lockstep`` the bridge steps only
with a command computed for the state it last published (matched by the command's
``state_stamp``), and uses each command once: the simulation then waits for a slow executor
instead of replaying its stale commands, so a run does not depend on the machine's load (tests
use it; a real robot has no such luxury). /salt/reset restarts an episode: from
a given state (``env:=dubins``) or from an episode seed (``env:=robosuite``, the Panda
tabletop, whose scene state is 30D: see salt_ros.envs.tabletop_spec), and publishes the new
state before it answers.
"""

from __future__ import annotations

import math
import time

import torch
from rclpy.time import Time
from salt_msgs.msg import ActionStamped, StateStamped
from salt_msgs.srv import ResetState

from salt_ros.core.errors import InvalidInputError
from salt_ros.ros import interfaces as names
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    positive,
    publisher_of,
    run,
)
from salt_ros.ros.conversions import state_to_msg
from salt_ros.tasks import get_task


class SimBridge(SaltNode):
    """The simulator bridge node."""

    def __init__(self):
        super().__init__("sim_bridge", namespace=names.NAMESPACE)
        self.env = declare_env(self)
        self.env_name = self.env.name
        self.rate = declare(
            self,
            "rate_hz",
            1.0 / self.env.dt,
            "control rate in simulated Hz",
            positive,
            bounds=(0.1, 1000.0),
        )
        self.rtf = declare(
            self,
            "real_time_factor",
            1.0,
            "simulated s per wall s",
            positive,
            bounds=(0.01, 100.0),
            live=self.set_real_time_factor,
        )
        self.action_timeout = declare(
            self,
            "action_timeout",
            0.35,
            "simulated s a command is held before it is dropped",
            positive,
            bounds=(0.001, 60.0),
            live=lambda v: setattr(self, "action_timeout", v),
        )
        self.lockstep = declare(
            self, "lockstep", False, "step only with a command for the latest state, once"
        )
        horizon = self.env.horizon
        self.episode_steps = declare(
            self,
            "episode_steps",
            0,
            "steps after which an episode ends (0: the task's horizon)",
            lambda v: None if 0 <= v <= horizon else f"must be in [0, {horizon}]",
            bounds=(0, horizon),
        )
        init = declare(self, "initial_state", [-3.0, 0.0, math.pi / 2], "state after reset")
        seed = declare(self, "seed", 0, "first episode seed (robosuite)")
        task = get_task(self.env.name)
        distribution = declare(
            self,
            "distribution",
            "",
            f"start distribution of seeded episodes ({', '.join(task.distributions) or 'none'}; "
            f"'': {task.default_distribution or 'none'})",
        )
        try:
            self.sim = task.make_simulator(self.env, init, seed, distribution)
        except InvalidInputError as exc:
            raise ParameterError(f"parameter 'initial_state': {exc}") from exc
        except ValueError as exc:  # the task owns its distributions and says which it has
            raise ParameterError(f"parameter 'distribution': {exc}") from exc
        self.state = self.sim.state
        self.step_count = 0
        self.done = False
        self.action: torch.Tensor | None = None
        self.action_wall = -math.inf
        self.action_for = 0  # ns: stamp of the state the held command was computed for
        self.state_since = 0  # ns: stamp of the first publication of the current state
        self.pub = self.create_publisher(StateStamped, names.STATE, 10)
        action_sub = self.create_subscription(ActionStamped, names.ACTION, self.on_action, 10)
        self.create_service(ResetState, names.RESET, self.on_reset)
        self.period = 1.0 / (self.rate * self.rtf)
        self.timer = self.create_timer(self.period, self.tick)
        Needs(
            self,
            dict([publisher_of(action_sub, "policy_executor")]),
            f"the robot is held still and its state published on {self.pub.topic_name}",
        )

    def set_real_time_factor(self, rtf: float) -> None:
        """Apply a new real-time factor: the step timer's wall period changes with it."""
        self.rtf = rtf
        self.period = 1.0 / (self.rate * rtf)
        self.timer.timer_period_ns = int(self.period * 1e9)
        self.timer.reset()

    def on_action(self, msg: ActionStamped) -> None:
        """Hold the latest command; refuse malformed ones (and say so)."""
        a = torch.tensor(list(msg.action), dtype=torch.float32).reshape(1, -1)
        if a.shape[1] != self.env.action_space.dim or not bool(torch.isfinite(a).all()):
            self.get_logger().warn(f"dropping malformed action {list(msg.action)}")
            return
        self.action = a
        self.action_wall = time.monotonic()
        self.action_for = Time.from_msg(msg.state_stamp).nanoseconds

    def on_reset(self, req: ResetState.Request, resp: ResetState.Response):
        """Restart the episode from the given state (or the initial state, or a seed)."""
        try:
            self.state = self.sim.reset(list(req.state), int(req.seed))
        except InvalidInputError as exc:
            resp.ok, resp.message = False, str(exc)
            return resp
        self.step_count, self.done, self.action = 0, False, None
        self.state_since = 0
        # Published at once, before the answer: a goal asked for after the reset is then
        # judged at the new state, not at the one before it (fresh for up to a control period)
        self.publish()
        what = self.state[0].tolist() if self.sim.settable else f"episode seed {self.sim.seed}"
        resp.ok, resp.message = True, f"reset to {what}"
        return resp

    def tick(self) -> None:
        """Step with a fresh command (if any), then publish the state."""
        fresh = (time.monotonic() - self.action_wall) * self.rtf <= self.action_timeout
        usable = fresh and self.action is not None and not self.done
        if self.lockstep:
            usable = usable and self.state_since > 0 and self.action_for >= self.state_since
        if usable:
            self.state = self.sim.step(self.action)
            self.step_count += 1
            limit = self.episode_steps or self.env.horizon
            self.done = self.sim.ended(self.step_count) or self.step_count >= limit
            self.state_since = 0
            if self.lockstep:
                self.action = None  # each command once
        self.publish()

    def publish(self) -> None:
        """Publish the current state (stamped now; the first publication starts its stamp)."""
        now = self.get_clock().now()
        if self.state_since == 0:
            self.state_since = now.nanoseconds
        self.pub.publish(
            state_to_msg(self.env, self.state[0], now.to_msg(), self.step_count, self.done)
        )


def main() -> None:
    """Entry point: ``ros2 run salt_ros sim_bridge``."""
    run(SimBridge, threads=1)


if __name__ == "__main__":
    main()
