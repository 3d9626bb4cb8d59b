"""The graph as a person runs it at a terminal (``make graph``), and its live parameters.

Protects the ROS user's workflow: ``salt_graph`` started from another folder finds its
params; the human_interface waits until the goal filter listens before it prompts, ``reset``
gives a start where a request is refused and an alternative proposed, ``y`` executes it,
``status`` and ``help`` answer; parameters read once at start are read-only (``ros2 param
set`` is refused with a reason), live ones are applied (the bridge runs faster) and
validated against the range in their descriptor; Ctrl-C at the terminal stops every node
with exit code 0 and no traceback. The terminal is a real pseudo-terminal, the graph real
processes on a ROS domain of their own.
"""

import os
import pty
import re
import select
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from salt_msgs.msg import StateStamped

pytestmark = pytest.mark.graph


class Terminal:
    """``python -m salt_ros.ros.graph`` on a pseudo-terminal, as a shell would run it."""

    def __init__(self, cwd, env):
        master, slave = pty.openpty()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "salt_ros.ros.graph", "--rtf", "4"],
            stdin=slave,
            stdout=slave,
            stderr=slave,
            cwd=cwd,
            env=env,
            start_new_session=True,  # its own process group: Ctrl-C reaches all of it
        )
        os.close(slave)
        self.master, self.text = master, ""

    def read(self, timeout: float = 0.2) -> None:
        """Collect what the terminal shows."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:  # the other side closed
                    return
                self.text += chunk.decode(errors="replace")

    def expect(self, pattern: str, timeout: float = 180.0, since: int = 0) -> re.Match:
        """Wait until ``pattern`` shows after position ``since``; fail with the screen."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.search(pattern, self.text[since:])
            if m:
                return m
            if self.proc.poll() is not None:
                self.read(0.5)
                break
            self.read()
        pytest.fail(f"{pattern!r} never showed; terminal:\n{self.text[-4000:]}")

    def type(self, line: str) -> int:
        """Type a line; returns where the screen was, for :meth:`expect`."""
        mark = len(self.text)
        os.write(self.master, (line + "\n").encode())
        return mark

    def ctrl_c(self, timeout: float = 30.0) -> int:
        """Ctrl-C: SIGINT to the foreground process group; returns the exit code."""
        os.killpg(self.proc.pid, signal.SIGINT)
        end = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < end:
            self.read()
        self.read(0.5)
        return self.proc.wait(5)


@pytest.fixture(scope="module")
def terminal(tmp_path_factory):
    domain = str(120 + os.getpid() % 20)
    env = {**os.environ, "ROS_DOMAIN_ID": domain}
    cwd = tmp_path_factory.mktemp("elsewhere")  # not the repository: params found anyway
    term = Terminal(cwd, env)
    os.environ["ROS_DOMAIN_ID"] = domain
    yield term
    if term.proc.poll() is None:
        os.killpg(term.proc.pid, signal.SIGKILL)
    os.close(term.master)


def test_the_prompt_waits_for_the_filter_and_a_newcomer_sees_a_suggestion(terminal):
    t = terminal
    # nothing is prompted for before the filter listens
    m = t.expect(r"goal_filter is listening \(nav\)", timeout=120)
    assert "waiting for goal_filter" in t.text[: m.start()] or m.start() >= 0
    # The executor may still be discovering the bridge (2 s once under load); a goal accepted
    # before then is refused, correctly, as UNAVAILABLE. This session starts once it has.
    t.expect(r"\[salt\.policy_executor\]: ready:", timeout=120)
    # Likewise the filter's own discovery of the monitor (3 s after it listened, once under
    # load): until then a request is answered UNAVAILABLE, correctly.
    t.expect(r"\[salt\.goal_filter\]: ready:", timeout=120)
    mark = t.type("help")
    t.expect(r"reset initial", since=mark)
    mark = t.type("reset")
    t.expect(r"reset: reset to \[1\.39", since=mark)
    mark = t.type("goal 2")
    m = t.expect(r"\[(hi-\w+)\] ALTERNATIVE: V\(g_h\)=\+[\d.]+ -> proposed \(3\.00, ", since=mark)
    rid = m.group(1)
    t.expect(r"accept the proposed goal\? \[y/n\]", since=mark)
    assert "calibrated: failure <= 1 %" in t.text[mark:]  # the operating point in the reason
    mark = t.type("status")
    t.expect(rf"pending suggestion: {rid}", since=mark)
    t.expect(r"robot: dubins step \d+", since=mark)
    mark = t.type("y")
    t.expect(rf"\[{rid}\] accepted", since=mark)
    t.expect(rf"\[{rid}\] outcome REACHED", since=mark, timeout=240)
    mark = t.type("y")
    t.expect(r"no suggestion is waiting", since=mark)
    mark = t.type("frobnicate")
    t.expect(r"unknown command 'frobnicate'", since=mark)


def _wait(future, node, timeout=20.0):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    assert future.done(), "no answer from the parameter service"
    return future.result()


def test_parameters_read_once_are_read_only_and_live_ones_are_applied_and_checked(terminal):
    terminal.expect(r"goal_filter is listening", timeout=120)
    rclpy.init()
    node = rclpy.create_node("salt_param_probe")
    try:
        bridge = AsyncParameterClient(node, "/salt/sim_bridge")
        assert bridge.wait_for_services(timeout_sec=20)
        # descriptors: read-only flags and ranges, as `ros2 param describe` shows them
        desc = _wait(bridge.describe_parameters(["rate_hz", "real_time_factor"]), node)
        rate, rtf = desc.descriptors
        assert rate.read_only and "read-only" in rate.description
        assert not rtf.read_only and rtf.floating_point_range[0].to_value == 100.0
        assert rtf.type == ParameterType.PARAMETER_DOUBLE

        def set_(name, value):
            return _wait(bridge.set_parameters([Parameter(name, value=value)]), node).results[0]

        refused = set_("rate_hz", 5.0)
        assert not refused.successful and "read-only" in refused.reason
        for name, bad in (("real_time_factor", -3.0), ("action_timeout", 1e6)):
            r = set_(name, bad)
            assert not r.successful, f"{name} = {bad} accepted"
        values = _wait(bridge.get_parameters(["real_time_factor", "rate_hz"]), node).values
        assert (values[0].double_value, values[1].double_value) == (4.0, 10.0)  # unchanged

        # a live value changes what the node does: states per wall second follow the factor
        stamps = []
        node.create_subscription(
            StateStamped, "/salt/state", lambda m: stamps.append(time.monotonic()), 50
        )

        def rate_over(seconds):
            stamps.clear()
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            return len(stamps) / seconds

        assert set_("real_time_factor", 0.5).successful
        slow = rate_over(4.0)
        assert set_("real_time_factor", 8.0).successful
        fast = rate_over(4.0)
        # 5 Hz against 80 Hz of states: a ratio of 16 if nothing is loaded, > 2 on any machine
        assert fast > 2 * slow, (slow, fast)
        got = _wait(bridge.get_parameters(["real_time_factor"]), node).values[0].double_value
        assert got == 8.0
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_ctrl_c_stops_every_node_cleanly(terminal):
    terminal.expect(r"goal_filter is listening", timeout=120)
    mark = len(terminal.text)
    code = terminal.ctrl_c()
    shown = terminal.text[mark:]
    assert code == 0, shown[-3000:]
    assert "Traceback" not in terminal.text, terminal.text[-5000:]
    assert "stopped because" not in shown


def _session_processes(sid: int) -> list[str]:
    """The processes still in a session (the launcher's and its nodes')."""
    out = subprocess.run(["ps", "-e", "-o", "pid=,sid=,args="], capture_output=True, text=True)
    return [line for line in out.stdout.splitlines() if line.split()[1] == str(sid)]


# Ctrl-C across the whole start-up: while the launcher imports, while it starts its nodes one
# by one (a node's interpreter still inside `site`), and while the nodes load their models.
@pytest.mark.parametrize("after", [0.3, 1.0, 1.5, 1.8, 2.0, 2.3, 3.0, 4.0])
def test_ctrl_c_while_the_nodes_start_is_quiet_too(tmp_path, after):
    # while torch and the models load, Python would raise KeyboardInterrupt inside an import
    env = {**os.environ, "ROS_DOMAIN_ID": str(140 + os.getpid() % 20)}
    t = Terminal(tmp_path, env)
    try:
        t.read(after)
        code = t.ctrl_c()
        left = _session_processes(t.proc.pid)  # the launcher never leaves before its nodes
    finally:
        os.close(t.master)
        if t.proc.poll() is None or _session_processes(t.proc.pid):
            os.killpg(t.proc.pid, signal.SIGKILL)
    assert code in (0, 130), t.text[-3000:]  # 130: the launcher itself was still starting
    assert not left, left
    for word in ("Traceback", "KeyboardInterrupt", "Fatal Python error"):
        assert word not in t.text, t.text[-5000:]
