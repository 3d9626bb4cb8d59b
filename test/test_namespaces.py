"""A graph under another namespace: its names, including its /diagnostics statuses, move."""

import os
import time

import pytest
import rclpy

from salt_ros.ros.graph import Graph

pytestmark = pytest.mark.graph


def test_a_graph_in_another_namespace_reports_under_its_own_names(tmp_path):
    """Two robots' graphs share /diagnostics: statuses carry the namespace, so none collide."""
    from diagnostic_msgs.msg import DiagnosticArray

    domain = str(70 + os.getpid() % 20)
    env = {**os.environ, "ROS_DOMAIN_ID": domain}
    os.environ["ROS_DOMAIN_ID"] = domain
    g = Graph(
        "params/nav_graph.yaml", nodes=("reach_avoid_monitor",), env=env, namespace="/robot1"
    )
    rclpy.init()
    node = rclpy.create_node("salt_ns_probe")
    seen = set()
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: seen.update(s.name for s in m.status), 10
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "/robot1/reach_avoid_monitor" not in seen:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert "/robot1/reach_avoid_monitor" in seen, seen
        assert not any(s.startswith("/salt/") for s in seen), seen
    finally:
        node.destroy_node()
        rclpy.shutdown()
        g.stop(timeout=15.0)
