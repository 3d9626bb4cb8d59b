"""End-to-end decision latency of the graph against a bare DDS ping-pong, in one run.

Latency: from publishing a GoalRequest to receiving its GoalSuggestion in this process, with
the goal filter and the monitor in their own processes (safe and unsafe requests mixed, one at
a time). Baseline: a GoalRequest bounced by an echo node in another process (round trip).
Prints p50 and p99 of both and their ratios (goal: p99 < 10 ms, p50 within 3x of the ping-pong).

    .venv/bin/python bench/graph_latency.py [--n 1000]
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np

ECHO = """
import rclpy
from rclpy.node import Node
from salt_msgs.msg import GoalRequest
rclpy.init()
n = Node("salt_bench_echo")
pub = n.create_publisher(GoalRequest, "/bench/pong", 10)
n.create_subscription(GoalRequest, "/bench/ping", pub.publish, 10)
try:
    rclpy.spin(n)
except BaseException:
    pass
"""


def percentiles(ms):
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    args = ap.parse_args()
    os.environ["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    import rclpy
    from salt_msgs.msg import GoalRequest
    from tqdm import tqdm

    from salt_ros.ros.client import GraphClient
    from salt_ros.ros.graph import Graph

    echo = subprocess.Popen([sys.executable, "-c", ECHO])
    graph = Graph(
        "params/nav_graph.yaml",
        nodes=("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"),
    )
    rclpy.init()
    client = GraphClient("salt_bench")
    try:
        assert client.wait_ready(60), graph.alive()
        # Ping-pong baseline.
        got = []
        client.node.create_subscription(GoalRequest, "/bench/pong", got.append, 10)
        ping = client.node.create_publisher(GoalRequest, "/bench/ping", 10)
        client.spin_until(lambda: False, 1.0)
        rtt = []
        for i in tqdm(range(args.n + 20), desc="ping-pong"):
            k = len(got)
            t0 = time.perf_counter()
            ping.publish(GoalRequest(request_id=f"p{i}"))
            if not client.spin_until(lambda k=k: len(got) > k, 2.0):
                continue
            if i >= 20:
                rtt.append(1e3 * (time.perf_counter() - t0))
        # Decisions: goals from safe to unsafe from the default start.
        client.reset([-3.0, 0.0, 1.5707963])
        ys = np.linspace(-3.0, 3.0, 13)
        lat, statuses = [], {}
        for i in tqdm(range(args.n + 20), desc="decisions"):
            if i % 50 == 0:
                client.reset([-3.0, 0.0, 1.5707963])
            t0 = time.perf_counter()
            s = client.request(f"b{i}", (3.0, float(ys[i % len(ys)])), timeout=5.0)
            if s is None or i < 20:
                continue
            lat.append(1e3 * (time.perf_counter() - t0))
            statuses[s.status] = statuses.get(s.status, 0) + 1
    finally:
        client.close()
        rclpy.shutdown()
        graph.stop()
        echo.terminate()
        echo.wait(5)
    p50, p99 = percentiles(lat)
    b50, b99 = percentiles(rtt)
    print(f"decisions: {len(lat)} (status counts {statuses}); ping-pongs: {len(rtt)}")
    print(f"request -> suggestion   p50 {p50:7.3f} ms   p99 {p99:7.3f} ms")
    print(f"DDS ping-pong round trip p50 {b50:7.3f} ms   p99 {b99:7.3f} ms")
    print(f"ratio p50 {p50 / b50:6.2f}x (goal <= 3)   p99 {p99 / b99:6.2f}x   p99 goal < 10 ms")


if __name__ == "__main__":
    main()
