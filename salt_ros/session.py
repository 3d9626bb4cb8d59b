"""A scripted session on the node graph: the main job on the shipped navigation models.

Starts the five nodes and the bag recorder as separate processes, sends goal requests (one
safe, one out of distribution that the policy would collide on, one malformed), lets the
human interface accept the suggestion in scripted mode, waits for each outcome, records
everything to MCAP and stops the graph cleanly.

    python -m salt_ros.session [--bag bags/nav_session.mcap] [--rtf 4]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from salt_ros.safety.goal_filter import outcome_name, status_name

#: (label, start state, requested goal position): the Fig. 3 start for the unsafe request.
REQUESTS = [
    ("safe", [-3.0, 0.0, 1.5707963], (3.0, 0.0)),
    ("out_of_distribution", [-1.604, 0.639, 5.718], (3.0, 2.0)),
    ("malformed", [-3.0, 0.0, 1.5707963], (2.0, 1.0)),
]


def main(argv: list[str] | None = None) -> int:
    """Run the session; returns 0 when every request got its expected kind of answer."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params/nav_graph.yaml")
    ap.add_argument("--bag", default="bags/nav_session.mcap")
    ap.add_argument("--rtf", type=float, default=4.0, help="simulated s per wall s")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: own)")
    args = ap.parse_args(argv)
    os.environ["ROS_DOMAIN_ID"] = str(
        args.domain if args.domain is not None else os.getpid() % 100 + 100
    )
    import rclpy

    from salt_ros.bags import bag_summary
    from salt_ros.graph import NODES, Graph
    from salt_ros.nodes.client import GraphClient

    bag = Path(args.bag)
    if bag.exists():
        bag.unlink()
    t_start = time.monotonic()
    graph = Graph(
        args.params,
        nodes=(*NODES, "bag_recorder"),
        overrides={
            "sim_bridge": [f"real_time_factor:={args.rtf}"],
            "human_interface": ["mode:=accept"],
            "bag_recorder": [f"output:={bag}"],
        },
    )
    rclpy.init()
    client = GraphClient("salt_session")
    ok = True
    try:
        if not client.wait_ready(60):
            print(f"graph did not come up: {graph.alive()}", file=sys.stderr)
            return 1
        client.spin_until(lambda: False, 1.0)  # let the recorder discover every topic
        for i, (label, start, goal) in enumerate(REQUESTS):
            rid = f"session-{i}-{label}"
            client.reset(start)
            s = client.request(rid, goal)
            if s is None:
                print(f"{rid}: no answer", file=sys.stderr)
                ok = False
                continue
            print(
                f"{rid}: request ({goal[0]:.2f}, {goal[1]:.2f}) from {start} -> "
                f"{status_name(s.status)}, V(g_h) = {s.requested_value:+.4f}"
                + (
                    f", proposed ({s.proposed.position.x:.2f}, {s.proposed.position.y:.2f}) "
                    f"V = {s.proposed_value:+.4f}"
                    if s.status == 1
                    else ""
                )
                + f"  [{s.reason}]",
                flush=True,
            )
            if s.status in (0, 1):
                out = client.outcome(rid, timeout=60)
                name = outcome_name(out.outcome) if out else "no outcome"
                print(f"{rid}: outcome {name}" + (f" ({out.reason})" if out else ""), flush=True)
                ok &= out is not None and out.outcome == 0
            else:
                ok &= label == "malformed" and s.status == 3
    finally:
        client.close()
        rclpy.shutdown()
        codes = graph.stop()
    summary = bag_summary(bag)
    print(
        f"recorded {summary['messages']} messages on {len(summary['topics'])} topics to {bag}; "
        f"graph stopped {codes}; {time.monotonic() - t_start:.1f} s in all"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
