"""Soak: minutes of mixed requests, answers and resets against the graph, then the accounts.

Runs the navigation graph (real processes, real DDS, real time) and, for ``--minutes``, sends a
mix of requests one at a time: safe goals, goals that get an ALTERNATIVE (answered yes or no at
random), malformed ones, duplicates; with a reset every few requests. At the end it prints
requests sent against answers received (every request must be answered exactly once), the
statuses, how many answers were late, and each node's resident memory at the start and the
end (growth per minute), and writes them to ``--out``.

    .venv/bin/python bench/soak.py [--minutes 10] [--out artifacts/soak.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tqdm import tqdm  # noqa: E402

SAFE_START = [-3.0, 0.0, 1.5707963]
OOD_START = [-1.604, 0.639, 5.718]
STATUS = ["APPROVED", "ALTERNATIVE", "NO_SAFE_GOAL", "INVALID", "UNAVAILABLE"]


def rss_mb(pid: int) -> float:
    """Resident memory of a process (MB), NaN once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--out", default="artifacts/soak.json")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    import rclpy
    from salt_msgs.msg import GoalRequest, GoalSuggestion

    from salt_ros.ros.client import GraphClient
    from salt_ros.ros.graph import Graph
    from salt_ros.ros.interfaces import NODES

    nodes = tuple(n for n in NODES if n != "human_interface")
    g = Graph("params/nav_graph.yaml", nodes=nodes, stdout=open(os.devnull, "w"))  # noqa: SIM115
    rclpy.init()
    c = GraphClient("salt_soak")
    rng = random.Random(args.seed)
    sent, statuses, late, responds, extra = 0, {}, 0, {"ok": 0, "refused": 0}, 0
    try:
        assert c.wait_ready(120), g.alive()
        mem0 = {n: rss_mb(p.pid) for n, p in g.procs.items()}
        t_end = time.monotonic() + 60 * args.minutes
        bar = tqdm(total=int(60 * args.minutes), desc="soak", unit="s")
        last = time.monotonic()
        k = 0
        while time.monotonic() < t_end:
            k += 1
            if k % 7 == 1:
                c.reset(OOD_START if rng.random() < 0.5 else SAFE_START)
            kind = rng.choice(["safe", "unsafe", "bad", "dup", "empty"])
            rid = f"soak-{k}"
            msg = GoalRequest(request_id=rid, kind=GoalRequest.CONTINUOUS)
            msg.position.x, msg.position.y = 3.0, rng.uniform(-3, 3)
            if kind == "unsafe":
                msg.position.y = rng.choice([2.0, 2.5, -2.5])
            elif kind == "bad":
                msg.position.y = rng.choice([float("nan"), 1e308, 9.0])
            elif kind == "dup":
                msg.request_id = f"soak-{max(1, k - 1)}"
            elif kind == "empty":
                msg.request_id, msg.intent = "", f"soak-empty-{k}"
            before = len(c.suggestions)
            c.pub.publish(msg)
            sent += 1

            def answered(before=before, msg=msg):
                return [
                    s
                    for s in c.suggestions[before:]
                    if (
                        s.request_id == msg.request_id
                        if msg.request_id
                        else s.requested.intent == msg.intent
                    )
                ]

            if not c.spin_until(lambda answered=answered: answered(), 2.0):
                late += 1
                c.spin_until(lambda answered=answered: answered(), 20.0)
            got = answered()
            s = got[0] if got else None
            name = "NONE" if s is None else STATUS[s.status]
            statuses[name] = statuses.get(name, 0) + 1
            if s is not None and s.status == GoalSuggestion.ALTERNATIVE:
                n_before = len(c.suggestions)
                r = c.respond(s.request_id, rng.random() < 0.5)
                responds["ok" if r is not None and r.ok else "refused"] += 1
                # An accepted suggestion is published again with what became of it.
                c.spin_until(lambda: False, 0.05)
                extra += sum(x.request_id == s.request_id for x in c.suggestions[n_before:])
            now = time.monotonic()
            bar.update(int(now - last))
            last = now - (now - last) % 1
        bar.close()
        c.spin_until(lambda: False, 2.0)
        answers = len(c.suggestions) - extra  # answers to requests
        mem1 = {n: rss_mb(p.pid) for n, p in g.procs.items()}
        result = {
            "minutes": args.minutes,
            "requests_sent": sent,
            "answers_received": answers,
            "decisions_republished_after_accept": extra,
            "answered_once": answers == sent,
            "late_over_2s": late,
            "statuses": statuses,
            "responds": responds,
            "rss_mb_start": mem0,
            "rss_mb_end": mem1,
            "rss_growth_mb_per_min": {
                n: (mem1[n] - mem0[n]) / args.minutes for n in mem0 if n in mem1
            },
            "alive": g.alive(),
        }
    finally:
        c.close()
        rclpy.shutdown()
        g.stop(timeout=15.0)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    print(f"sent {sent}, answered {answers} ({answers / max(sent, 1):.4f} answers per request)")


if __name__ == "__main__":
    main()
