"""A scripted session on the node graph: the main job on the shipped navigation models.

Starts the five nodes and the bag recorder as separate processes, sends goal requests (one
safe, one out of distribution that the policy would collide on, one malformed), lets the
human interface accept the suggestion in scripted mode, waits for each outcome, records
everything to MCAP and stops the graph cleanly.

    python -m salt_ros.ros.session [--task nav|manip] [--bag bags/nav_session.mcap] [--rtf 4]

``--task manip`` runs the robosuite tabletop instead: it finds, through the monitor's own
evaluation service, an episode where one object is safe and one where the requested object is
rejected while another is safe, requests them (the filter proposes the other object; the
scripted human accepts; the lift runs), and an unknown object.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from salt_ros.core.outcome import Outcome, outcome_name
from salt_ros.safety.goal_filter import Status, status_name
from salt_ros.tasks import TASKS, get_task

#: (label, start state, requested goal position). From the unsafe request's start (3, 2) is
#: refused (V = +0.23) and the calibrated search proposes (3, 1.27), which the car reaches.
REQUESTS = [
    ("safe", [-3.0, 0.0, 1.5707963], (3.0, 0.0)),
    ("out_of_distribution", [1.391, 2.514, 0.506], (3.0, 2.0)),
    ("malformed", [-3.0, 0.0, 1.5707963], (2.0, 1.0)),
]


OBJECTS = ("red_mug", "brown_bowl", "red_bowl")


def lockstep_overrides(rtf: float) -> dict[str, list[str]]:
    """The control nodes' overrides for a session and its replay, so that both run alike."""
    return {
        # Lockstep: the car waits for each command, so a slow machine slows the session down
        # instead of changing it.
        "sim_bridge": [f"real_time_factor:={rtf}", "lockstep:=true"],
        # In lockstep the world does not move while a node waits, so a late state is still the
        # true one: a 2 s limit keeps a starved machine (CI) from stopping the run.
        **{
            n: ["state_timeout:=2.0"]
            for n in ("reach_avoid_monitor", "policy_executor", "goal_filter")
        },
    }


def manip_requests(client, max_seeds: int = 400):
    """Find episodes for the manipulation session through the monitor's own service.

    Returns [(label, seed, object, intent)]: an object the monitor accepts, one it rejects
    while another is safe (so the filter proposes that one), and an unknown object.
    """
    safe = unsafe = None
    for seed in range(max_seeds):
        if not client.reset_seed(seed):
            continue
        v = client.values([[0.0], [1.0], [2.0]])
        if v is None:
            continue
        ok = [x <= 0 for x in v]
        if safe is None and any(ok):
            safe = ("safe", seed, OBJECTS[ok.index(True)], "")
        if unsafe is None and any(ok) and not all(ok):
            unsafe = ("rejected", seed, OBJECTS[ok.index(False)], "")
        if safe and unsafe:
            break
    if safe is None or unsafe is None:
        raise RuntimeError(
            f"no episode among the first {max_seeds} has both a safe and a rejected object"
        )
    return [safe, unsafe, ("malformed", 0, "teapot", "")]


def run_nav(client, ok: bool) -> bool:
    """The navigation session's requests (REQUESTS), printed, with their outcomes.

    The session's human interface runs in accept mode: it accepts the alternative.
    """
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
                if s.status == Status.ALTERNATIVE
                else ""
            )
            + f"  [{s.reason}]",
            flush=True,
        )
        if s.status in (Status.APPROVED, Status.ALTERNATIVE):
            out = client.outcome(rid, timeout=60)
            name = outcome_name(out.outcome) if out else "no outcome"
            print(f"{rid}: outcome {name}" + (f" ({out.reason})" if out else ""), flush=True)
            ok &= out is not None and out.outcome == Outcome.REACHED
        else:
            ok &= label == "malformed" and s.status == Status.INVALID
    return ok


def run_manip(client, ok: bool) -> bool:
    """The manipulation session's requests, printed, with their outcomes.

    The session's human interface runs in accept mode: it accepts the alternative.
    """
    for i, (label, seed, obj, intent) in enumerate(manip_requests(client)):
        rid = f"manip-{i}-{label}"
        client.reset_seed(seed)
        s = client.request_object(rid, obj, intent)
        if s is None:
            print(f"{rid}: no answer", file=sys.stderr)
            ok = False
            continue
        proposed = f", proposed {s.proposed.object_id} V = {s.proposed_value:+.4f}"
        print(
            f"{rid}: episode {seed}, request {obj} -> {status_name(s.status)}, "
            f"V(g_h) = {s.requested_value:+.4f}"
            + (proposed if s.status == Status.ALTERNATIVE else "")
            + f"  [{s.reason}]",
            flush=True,
        )
        expected = {
            "safe": Status.APPROVED,
            "rejected": Status.ALTERNATIVE,
            "malformed": Status.INVALID,
        }[label]
        ok &= s.status == expected
        if label == "rejected":  # the alternative must name another object on the table
            ok &= s.status == Status.ALTERNATIVE and s.proposed.object_id not in ("", obj)
        if s.status in (Status.APPROVED, Status.ALTERNATIVE):
            out = client.outcome(rid, timeout=120)
            name = outcome_name(out.outcome) if out else "no outcome"
            print(f"{rid}: outcome {name}" + (f" ({out.reason})" if out else ""), flush=True)
            ok &= out is not None and out.outcome == Outcome.REACHED
    return ok


def main(argv: list[str] | None = None) -> int:
    """Run the session; returns 0 when every request got its expected kind of answer."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", choices=sorted(TASKS), default="nav")
    ap.add_argument("--params", default=None, help="default: params/<task>_graph.yaml")
    ap.add_argument("--bag", default=None, help="default: bags/<task>_session.mcap")
    ap.add_argument("--rtf", type=float, default=None, help="simulated s per wall s")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: own)")
    args = ap.parse_args(argv)
    task = get_task(args.task)
    args.params = args.params or task.graph_config
    args.bag = args.bag or task.session_bag
    args.rtf = args.rtf or task.session_rtf
    os.environ["ROS_DOMAIN_ID"] = str(
        args.domain if args.domain is not None else os.getpid() % 100 + 100
    )
    import rclpy

    from salt_ros.ros.bags import bag_summary
    from salt_ros.ros.client import GraphClient
    from salt_ros.ros.graph import Graph
    from salt_ros.ros.interfaces import (
        GOAL_REQUEST,
        NAMESPACE,
        NODES,
        OUTCOME,
        RECORDER,
        SUGGESTION,
        VIEWER,
    )

    bag = Path(args.bag)
    if bag.exists():
        bag.unlink()
    bag.parent.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    graph = Graph(
        args.params,
        nodes=(*NODES, VIEWER, RECORDER),  # the recorder last: it records what it finds
        overrides={
            **lockstep_overrides(args.rtf),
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
        # Let the recorder discover every topic: a blind 1 s once lost a suggestion under load.
        node = client.node
        recorded = [f"{NAMESPACE}/{t}" for t in (GOAL_REQUEST, SUGGESTION, OUTCOME)]
        client.spin_until(
            lambda: all(
                any(s.node_name == RECORDER for s in node.get_subscriptions_info_by_topic(t))
                for t in recorded
            ),
            20,
        )
        client.spin_until(lambda: False, 1.0)  # and each publisher match it (pair by pair)
        ok = task.session_script()(client, ok)  # the task's own requests
        client.spin_until(lambda: False, 0.5)  # the recorder takes the last answer too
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
