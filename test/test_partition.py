"""A network partition between the robot and the decision side, in two network namespaces.

The robot side (sim_bridge, policy_executor) and the decision side (reach_avoid_monitor,
goal_filter and the client) run in two network namespaces joined by a veth pair with its own
addresses; DDS goes over UDP only (no shared memory, which would bridge the namespaces). The
client cuts the link mid-execution and restores it 3 s later: the car stops (the executor
hears nothing from its monitor), requests are UNAVAILABLE, and everything recovers. Needs root
(CAP_NET_ADMIN); skipped with the reason where namespaces cannot be made.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from salt_msgs.msg import GoalSuggestion

from salt_ros.ros.graph import Graph

pytestmark = pytest.mark.graph

ROBOT = ("sim_bridge", "policy_executor")
DECISION = ("reach_avoid_monitor", "goal_filter")


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@pytest.fixture
def namespaces():
    tag = os.getpid() % 100000
    robot, decide = f"salt_r{tag}", f"salt_d{tag}"
    vr, vd = f"sr{tag}", f"sd{tag}"
    try:
        ip("netns", "add", robot)
        ip("netns", "add", decide)
        ip("link", "add", vr, "type", "veth", "peer", "name", vd)
        for ns, dev, addr in ((robot, vr, "10.213.7.1/24"), (decide, vd, "10.213.7.2/24")):
            ip("link", "set", dev, "netns", ns)
            ip("-n", ns, "addr", "add", addr, "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)  # DDS discovery
    except (OSError, subprocess.CalledProcessError) as exc:
        for ns in (robot, decide):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        why = getattr(exc, "stderr", "") or str(exc)
        pytest.skip(f"cannot create network namespaces here (needs root): {why.strip()}")
    try:
        yield robot, decide, vd
    finally:
        for ns in (robot, decide):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_a_cut_link_stops_the_car_refuses_requests_and_recovers(namespaces, tmp_path):
    robot, decide, link = namespaces
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(40 + os.getpid() % 30),
        "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",  # no shared memory across the namespaces
    }
    prefix = {n: ["ip", "netns", "exec", robot] for n in ROBOT}
    prefix.update({n: ["ip", "netns", "exec", decide] for n in DECISION})
    g = Graph("params/nav_graph.yaml", nodes=ROBOT + DECISION, env=env, prefix=prefix)
    out = tmp_path / "partition.json"
    try:
        client = subprocess.run(
            ["ip", "netns", "exec", decide, sys.executable, "test/partition_client.py"]
            + ["--link", link, "--out", str(out)],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        alive = g.alive()
    finally:
        g.stop(timeout=15.0)
    assert out.is_file(), client.stdout[-3000:] + client.stderr[-3000:]
    r = json.loads(out.read_text())
    Path("artifacts/faults").mkdir(parents=True, exist_ok=True)
    Path("artifacts/faults/partition.json").write_text(json.dumps(r, indent=2))
    assert "error" not in r, r
    assert r["before"] == GoalSuggestion.APPROVED
    assert r["cut_answer"] == GoalSuggestion.UNAVAILABLE, r  # no approval while cut off
    assert r["states_during_cut"] == 0, r  # the link really was cut
    # Cut off from its monitor, the executor stopped the car: 1 s of silence, then the zero
    # command (0.35 s hold) at 1 m/s; without it the car would have driven on for 3 s.
    assert "STOPPED" in r["executor_last_outcome"], r
    assert "reach_avoid_monitor" in r["executor_last_outcome"], r
    assert r["moved_after_cut_m"] < 2.5, r
    assert r["states_back"] and r["recovered_outcome"] == "REACHED", r
    assert all(alive.values()), alive
