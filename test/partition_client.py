"""The decision side's client of the partition test; runs inside its network namespace.

    ip netns exec NS python test/partition_client.py --link DEV --out result.json

Approves a goal, cuts the link DEV (the veth end of this namespace) mid-execution, asks for a
goal while cut, restores the link and checks recovery; writes what it measured as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import rclpy  # noqa: E402
from salt_msgs.msg import GoalSuggestion  # noqa: E402

from salt_ros.core.outcome import Outcome  # noqa: E402
from salt_ros.ros.client import GraphClient  # noqa: E402

SAFE_START = [-3.0, 0.0, 1.5707963]


def link(dev: str, up: bool) -> None:
    subprocess.run(["ip", "link", "set", "dev", dev, "up" if up else "down"], check=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--link", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rclpy.init()
    c = GraphClient("salt_partition_client")
    r: dict = {}
    try:
        r["ready"] = c.wait_ready(120)
        assert r["ready"], "graph never ready across the link"
        assert c.reset(SAFE_START)
        s = c.request("p-run", (3.0, 0.0))
        r["before"] = int(s.status)
        assert s.status == GoalSuggestion.APPROVED, s.reason
        assert c.spin_until(lambda: c.states[-1].state[0] > SAFE_START[0] + 0.3, 20)
        x_cut = c.states[-1].state[0]
        t_cut = time.monotonic()
        link(args.link, False)
        n_states = len(c.states)
        t0 = time.monotonic()
        s = c.request("p-cut", (3.0, 0.0), timeout=20)
        r["cut_answer"] = None if s is None else int(s.status)
        r["cut_reason"] = None if s is None else s.reason
        r["cut_answer_s"] = time.monotonic() - t0
        c.spin_until(lambda: False, max(0.0, 3.0 - (time.monotonic() - t_cut)))
        r["states_during_cut"] = len(c.states) - n_states
        t_up = time.monotonic()
        link(args.link, True)
        r["states_back"] = c.spin_until(lambda: len(c.states) > n_states + 5, 60)
        r["states_back_s"] = time.monotonic() - t_up
        r["moved_after_cut_m"] = c.states[-1].state[0] - x_cut
        c.spin_until(
            lambda: "STOPPED" in c.status("policy_executor").get("last_outcome", ""),
            10,
        )
        r["executor_last_outcome"] = c.status("policy_executor").get("last_outcome", "")
        # Recovery: the next approval, then the goal reached.
        t_rec = time.monotonic()
        c.spin_until(lambda: c.reset(SAFE_START), 30)
        for k in range(60):
            s = c.request(f"p-back-{k}", (3.0, 0.0), timeout=20)
            if s is not None and s.status == GoalSuggestion.APPROVED:
                break
            c.spin_until(lambda: False, 0.5)
        r["recovery_s"] = time.monotonic() - t_rec
        out = c.outcome(f"p-back-{k}", 60)
        r["recovered_outcome"] = None if out is None else Outcome(out.outcome).name
    except AssertionError as exc:
        r["error"] = str(exc)
    finally:
        link(args.link, True)
        Path(args.out).write_text(json.dumps(r, indent=2))
        c.close()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
