"""Replay a recorded session's goal requests into the graph and compare the decisions.

For each GoalRequest in the bag, the simulator is reset to the last state recorded before it,
the request is sent again (as ``replay-<id>``), an ALTERNATIVE is answered as the recorded
person did (accepted if the recording has an outcome for it, else rejected), and the new
decision and outcome are compared with the recorded ones. Writes a JSON evaluation: agreement
of statuses and proposals, status and outcome rates, and request-to-decision latency.

    python -m salt_ros.ros.replay bags/nav_session.mcap [--timing fast|recorded] [--out eval.json]

``--play`` instead republishes the bag's messages (every topic, or ``--topics``) into a running
graph, as ``ros2 bag play`` does: each topic with the QoS its recorded publishers offered, so
a latched topic (``active_goal``) is latched again for late subscribers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from salt_ros.core.outcome import outcome_name
from salt_ros.safety.goal_filter import Status, status_name


def load_session(path: str | Path) -> dict:
    """Requests (with the state before each), first decisions and outcomes of a bag."""
    from rclpy.serialization import deserialize_message
    from salt_msgs.msg import ExecutionOutcome, GoalRequest, GoalSuggestion, StateStamped

    from salt_ros.ros import interfaces as names
    from salt_ros.ros.bags import read_bag

    def topic(name: str) -> str:  # as recorded under the graph's default namespace
        return f"{names.NAMESPACE}/{name}"

    types = {
        topic(names.GOAL_REQUEST): GoalRequest,
        topic(names.SUGGESTION): GoalSuggestion,
        topic(names.OUTCOME): ExecutionOutcome,
        topic(names.STATE): StateStamped,
    }
    requests, decisions, outcomes = [], {}, {}
    last_state = None
    for m in read_bag(path, topics=list(types)):
        msg = deserialize_message(m.cdr, types[m.topic])
        if m.topic == topic(names.STATE):
            last_state = list(msg.state)
        elif m.topic == topic(names.GOAL_REQUEST):
            requests.append((m.log_time_ns, msg, last_state))
        elif m.topic == topic(names.SUGGESTION):
            decisions.setdefault(msg.request_id, msg)  # the first answer to each request
        else:
            outcomes[msg.request_id] = msg
    return {"requests": requests, "decisions": decisions, "outcomes": outcomes}


def _duration(d: dict):
    from rclpy.duration import Duration

    return Duration(seconds=int(d["sec"]), nanoseconds=int(d["nsec"]))


def replay_qos(offers: list[dict]):
    """The QoSProfile to offer a recorded topic with, by ``ros2 bag play``'s rule.

    ``offers`` are the topic's recorded ``offered_qos_profiles``. If they agree on what decides
    compatibility (reliability, durability, deadline, liveliness and its lease), that profile
    with a keep-last-10 history; otherwise (or with none recorded) rosbag2's default offer,
    reliable and volatile, keep-last 10.
    """
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    keys = ("reliability", "durability", "deadline", "liveliness", "liveliness_lease_duration")
    if not offers or any(o[k] != offers[0][k] for o in offers[1:] for k in keys):
        return QoSProfile(depth=10)
    p = offers[0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=10,
        reliability=ReliabilityPolicy.get_from_short_key(p["reliability"]),
        durability=DurabilityPolicy.get_from_short_key(p["durability"]),
        deadline=_duration(p["deadline"]),
        lifespan=_duration(p["lifespan"]),
        liveliness=LivelinessPolicy.get_from_short_key(p["liveliness"]),
        liveliness_lease_duration=_duration(p["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=bool(p["avoid_ros_namespace_conventions"]),
    )


def play(path, node, topics: list[str] | None = None, timing: str = "fast") -> dict:
    """Republish a bag's messages raw from ``node``, each topic with :func:`replay_qos`.

    Returns the publishers by topic (kept alive by the caller: a latched topic's last value
    is served to late subscribers while its publisher lives).
    """
    from salt_ros.ros.bags import bag_topics, read_bag
    from salt_ros.ros.nodes.bag_recorder import message_class

    info = bag_topics(path)
    wanted = [t for t in info if topics is None or t in topics]
    pubs = {
        t: node.create_publisher(
            message_class(info[t]["type"]), t, replay_qos(info[t]["offered_qos_profiles"])
        )
        for t in wanted
    }
    t_prev = None
    for m in read_bag(path, topics=wanted):
        if timing == "recorded" and t_prev is not None:
            time.sleep(max(0.0, (m.log_time_ns - t_prev) * 1e-9))
        t_prev = m.log_time_ns
        pubs[m.topic].publish(bytes(m.cdr))
    return pubs


def replay(session: dict, client, timing: str = "fast") -> dict:
    """Send the recorded requests again through ``client``; returns the evaluation."""
    rows, latencies = [], []
    t_prev = None
    for log_ns, req, state in session["requests"]:
        if timing == "recorded" and t_prev is not None:
            time.sleep(max(0.0, (log_ns - t_prev) * 1e-9))
        t_prev = log_ns
        if state is not None:
            client.reset(state)
        rid = f"replay-{req.request_id}"
        req.request_id = rid
        t0 = time.perf_counter()
        new = client.publish_and_wait(req)
        latencies.append(1e3 * (time.perf_counter() - t0))
        old = session["decisions"].get(rid[len("replay-") :])
        old_out = session["outcomes"].get(rid[len("replay-") :])
        row = {
            "request_id": rid,
            "recorded": status_name(old.status) if old else None,
            "replayed": status_name(new.status) if new else None,
        }
        alt, ok = Status.ALTERNATIVE, Status.APPROVED
        if new is not None and new.status == alt:
            client.respond(rid, accept=old_out is not None)
        if new is not None and old is not None and new.status == old.status == alt:
            row["proposal_shift_m"] = abs(new.proposed.position.y - old.proposed.position.y)
        if new is not None and (new.status == ok or (new.status == alt and old_out is not None)):
            out = client.outcome(rid, timeout=60)
            row["outcome"] = outcome_name(out.outcome) if out else None
            row["recorded_outcome"] = outcome_name(old_out.outcome) if old_out else None
            row["outcome_reason"] = out.reason if out else None
        rows.append(row)
    n = len(rows)
    agree = sum(r["recorded"] == r["replayed"] for r in rows)
    executed = [r for r in rows if "outcome" in r]
    counts = {s: sum(r["replayed"] == s for r in rows) for s in (st.name for st in Status)}
    return {
        "requests": n,
        "status_agreement": agree / n if n else float("nan"),
        "status_rates": {k: v / n for k, v in counts.items() if v} if n else {},
        "executed": len(executed),
        "reached_rate": (
            sum(r["outcome"] == "REACHED" for r in executed) / len(executed)
            if executed
            else float("nan")
        ),
        "outcome_agreement": (
            sum(r["outcome"] == r["recorded_outcome"] for r in executed) / len(executed)
            if executed
            else float("nan")
        ),
        "latency_ms": {
            "p50": float(np.percentile(latencies, 50)) if latencies else float("nan"),
            "max": float(max(latencies)) if latencies else float("nan"),
        },
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: replay into a graph started here (or a running one with --running)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--params", default="params/nav_graph.yaml")
    ap.add_argument("--timing", choices=("fast", "recorded"), default="fast")
    ap.add_argument("--rtf", type=float, default=4.0)
    ap.add_argument("--running", action="store_true", help="use a graph already running")
    ap.add_argument("--out", default=None, help="evaluation JSON (default: <bag>.replay.json)")
    ap.add_argument("--play", action="store_true", help="republish the bag into a running graph")
    ap.add_argument("--topics", nargs="*", default=None, help="with --play: only these topics")
    args = ap.parse_args(argv)
    if args.play:
        return _play_main(args)
    if not args.running:
        os.environ["ROS_DOMAIN_ID"] = str(os.getpid() % 80 + 100)
    import rclpy

    from salt_ros.ros.client import GraphClient
    from salt_ros.ros.graph import Graph
    from salt_ros.ros.session import lockstep_overrides

    session = load_session(args.bag)
    graph = None
    if not args.running:
        graph = Graph(
            args.params,
            nodes=("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"),
            # As the session was recorded (lockstep): a loaded machine slows the replay
            # instead of starving the control loop into another outcome.
            overrides=lockstep_overrides(args.rtf),
        )
    rclpy.init()
    client = GraphClient("salt_replay")
    try:
        if not client.wait_ready(60):
            print("graph is not up", file=sys.stderr)
            return 1
        result = replay(session, client, args.timing)
    finally:
        client.close()
        rclpy.shutdown()
        if graph is not None:
            graph.stop()
    out = Path(args.out or f"{args.bag}.replay.json")
    out.write_text(json.dumps(result, indent=2))
    print(
        f"replayed {result['requests']} requests: status agreement "
        f"{result['status_agreement']:.3f}, reached {result['reached_rate']:.3f} of "
        f"{result['executed']} executed, outcome agreement {result['outcome_agreement']:.3f}, "
        f"latency p50 {result['latency_ms']['p50']:.1f} ms -> {out}"
    )
    for r in result["rows"]:
        print(f"  {r}")
    return 0


def _play_main(args) -> int:
    """``--play``: republish into a running graph, then keep latched values up a moment."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("salt_bag_play")
    try:
        time.sleep(1.0)  # discovery: volatile messages reach only subscribers already matched
        pubs = play(args.bag, node, args.topics, args.timing)
        time.sleep(1.0)
        print(f"played {args.bag} on {len(pubs)} topics")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
