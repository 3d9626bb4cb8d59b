"""How a node process stops: on every stop signal, at once, in order, with exit code 0.

Protects "Ctrl-C or SIGTERM stops a node cleanly, however it arrives": a burst of SIGINTs (a
person pressing Ctrl-C again while the node stops, or launch and a terminal both sending one)
ends it once, with no traceback; SIGTERM does the same; a node whose teardown hangs is ended
after ``common.TEARDOWN_LIMIT_S`` with every thread's stack printed instead of waiting for
SIGKILL. Real node processes on a ROS domain of their own, with the shipped models.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from salt_ros.ros import interfaces
from salt_ros.ros.client import GraphClient

pytestmark = pytest.mark.graph
PARAMS = "params/nav_graph.yaml"


def start(name, env):
    cmd = [sys.executable, "-m", f"salt_ros.ros.nodes.{name}", "--ros-args"]
    cmd += ["--params-file", PARAMS, "-r", f"__ns:={interfaces.NAMESPACE}"]
    return subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


@pytest.fixture
def working_pair():
    """sim_bridge publishing states and the monitor taking them, both spinning."""
    domain = str(160 + os.getpid() % 20)
    env = {**os.environ, "ROS_DOMAIN_ID": domain}
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = domain
    procs = {n: start(n, env) for n in ("sim_bridge", "reach_avoid_monitor")}
    import rclpy

    rclpy.init()
    client = GraphClient("salt_stop_client")
    try:
        # spinning: states flow and the monitor has them (its diagnostics say so)
        def monitor_fed():
            diag = client.status("reach_avoid_monitor")
            return float(diag.get("state_age_s", "inf")) < 1.0

        ready = client.spin_until(lambda: monitor_fed() and len(client.states) > 3, 90.0)
        assert ready, {n: p.poll() for n, p in procs.items()}
    finally:
        client.node.destroy_node()
        rclpy.shutdown()
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID")
        else:
            os.environ["ROS_DOMAIN_ID"] = old
    yield procs
    for p in procs.values():
        if p.poll() is None:
            p.kill()
            p.wait(10)


def ended(proc, timeout=30.0):
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


def test_a_burst_of_ctrl_c_stops_each_node_once_and_quietly(working_pair):
    # The second and later SIGINTs land while the node is stopping: with rclpy's handler and
    # Python's KeyboardInterrupt they raised inside the teardown and printed a traceback.
    for _ in range(6):
        for p in working_pair.values():
            p.send_signal(signal.SIGINT)
        time.sleep(0.02)
    for name, p in working_pair.items():
        code, out = ended(p)
        if code != 0:
            print(f"--- {name} exited {code}; its whole output:\n{out}")  # shown on failure
        assert code == 0, (name, out[-3000:])
        assert "Traceback" not in out and "KeyboardInterrupt" not in out, (name, out[-3000:])


def test_sigterm_stops_each_node_like_ctrl_c(working_pair):
    for p in working_pair.values():
        p.send_signal(signal.SIGTERM)
    for name, p in working_pair.items():
        code, out = ended(p)
        if code != 0:
            print(f"--- {name} exited {code}; its whole output:\n{out}")  # shown on failure
        assert code == 0, (name, out[-3000:])
        assert "Traceback" not in out, (name, out[-3000:])


def test_a_teardown_that_hangs_ends_with_its_stacks_instead_of_waiting_for_sigkill():
    script = (
        "import threading\n"
        "from salt_ros.ros import common\n"
        "common.TEARDOWN_LIMIT_S = 0.5\n"
        "common.begin_teardown()\n"
        "def destroy_node():\n"
        "    threading.Event().wait()  # a teardown that never finishes\n"
        "destroy_node()\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 1, proc.stderr
    assert "most recent call first" in proc.stderr, proc.stderr
    assert "in destroy_node" in proc.stderr, proc.stderr  # it says where it hung
