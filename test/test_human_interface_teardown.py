"""human_interface's terminal thread ends quietly when the node is destroyed under it.

The thread polls the graph for the goal filter; a stop request destroys the node, and the next
poll used to meet a destroyed publisher and print rclpy's InvalidHandle traceback (seen in CI as
a Traceback in a node's Ctrl-C output). Run in a process of its own (rclpy is initialised once
per process).
"""

import os
import subprocess
import sys

SCRIPT = """
import sys, threading, time
import rclpy
from salt_ros.ros.nodes.human_interface import HumanInterface

sys.stdin.isatty = lambda: False
errors = []
threading.excepthook = lambda args: errors.append(repr(args.exc_value))
rclpy.init(args=["--ros-args", "-p", "env:=dubins", "-p", "mode:=interactive"])
node = HumanInterface()
time.sleep(0.5)  # the terminal thread now polls for the filter every 0.2 s
node.destroy_node()
time.sleep(0.8)
rclpy.try_shutdown()
print("thread errors:", errors)
"""


def test_the_terminal_thread_ends_quietly_when_the_node_is_destroyed():
    env = {**os.environ, "ROS_DOMAIN_ID": str(60 + os.getpid() % 30)}
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "thread errors: []" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
