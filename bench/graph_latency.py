"""The decision path's latency and throughput, beside a bare DDS ping-pong of the same run.

With the bridge, monitor, executor and filter in their own processes (real time, 10 Hz), or
with ``--compose`` the filter and the monitor in one (filter_with_monitor):

- baseline: a GoalRequest bounced by an echo node in another process (round trip), back to
  back and after 10 ms of idling (a node of the graph idles before its turn; this host's idle
  vCPUs wake cold); and a bare service round trip to the same node, its rclpy parameter
  service answering an empty ``get_parameters`` (no work of ours on either side), the same two
  ways;
- latency, one request at a time, request published -> GoalSuggestion received here: at idle
  (unsafe goals from the Fig. 3 start: ALTERNATIVE or NO_SAFE_GOAL, nothing executes) and while
  an execution runs (goals from -3 to 3 from the default start: approvals keep the car moving);
  with the filter's own median per stage (queue, monitor call, decide, hand-over, publish);
- throughput: requests published at a fixed rate for a few seconds, the rate the filter
  sustains with p99 < 50 ms and every request answered;
- bursts of 1,000 requests at 200/s and at 1,000/s: answered / sent, busy answers, p50 / p99.

Prints each figure beside the ping-pong and the service round trip (goal: p50 within 3x of the
service round trip).

    .venv/bin/python bench/graph_latency.py [--n 1000] [--out artifacts/graph_latency.json]
        [--compose]  # goal_filter and reach_avoid_monitor composed in one process
        [--trace]  # also each hop's median across the processes (salt_ros.ros.trace)
"""

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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
SAFE_START = [-3.0, 0.0, 1.5707963]
#: s of idling before each ping of the second baseline (the gaps the graph's nodes see)
IDLE_GAP_S = 0.01
OOD_START = [-1.604, 0.639, 5.718]


def percentiles(ms):
    return (float(np.percentile(ms, 50)), float(np.percentile(ms, 99))) if ms else (np.nan,) * 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--out", default="artifacts/graph_latency.json")
    ap.add_argument(
        "--phases", default="idle,executing,rates,bursts", help="comma-separated subset"
    )
    ap.add_argument(
        "--trace",
        action="store_true",
        help="also time each hop of the one-at-a-time phases across the processes "
        "(salt_ros.ros.trace; the trace points add about 5 us each)",
    )
    ap.add_argument(
        "--compose",
        action="store_true",
        help="goal_filter and reach_avoid_monitor in one process (filter_with_monitor)",
    )
    args = ap.parse_args()
    if args.trace:  # before salt_ros.ros.trace is imported here or in a node
        os.environ["SALT_TRACE_DIR"] = tempfile.mkdtemp(prefix="salt_trace_")
    phases = set(args.phases.split(","))
    os.environ["ROS_DOMAIN_ID"] = str(150 + os.getpid() % 50)
    import rclpy
    from salt_msgs.msg import GoalRequest
    from tqdm import tqdm

    from salt_ros.ros import trace
    from salt_ros.ros.client import GraphClient
    from salt_ros.ros.graph import Graph

    trace_dir = os.environ.get(trace.ENV)

    # Whatever ends the run (a failed start included), the echo and the graph are stopped.
    cleanup = contextlib.ExitStack()
    echo = subprocess.Popen([sys.executable, "-c", ECHO], stdout=subprocess.DEVNULL)
    cleanup.callback(lambda: (echo.terminate(), echo.wait(5)))
    try:
        graph = Graph(
            "params/nav_graph.yaml",
            nodes=("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"),
            stdout=subprocess.DEVNULL,
            compose=args.compose,
        )
        cleanup.callback(graph.stop)
        rclpy.init()
        cleanup.callback(rclpy.shutdown)
        c = GraphClient("salt_bench")
        cleanup.callback(c.close)
    except BaseException:
        cleanup.close()
        raise
    out: dict = {}

    def one_at_a_time(tag, start, ys, n):
        lat, statuses, unavailable = [], {}, {}
        began = time.monotonic_ns()
        for i in tqdm(range(n + 20), desc=tag):
            if i % 50 == 0:
                c.reset(start)
            t0 = time.perf_counter()
            s = c.request(f"{tag}{i}", (3.0, float(ys[i % len(ys)])), timeout=5.0)
            if s is None or i < 20:
                continue
            lat.append(1e3 * (time.perf_counter() - t0))
            statuses[int(s.status)] = statuses.get(int(s.status), 0) + 1
            if s.status == 4:  # UNAVAILABLE: say why
                why = s.reason.split(" (")[0][:60]
                unavailable[why] = unavailable.get(why, 0) + 1
        c.spin_until(lambda: False, 1.5)  # a fresh diagnostics message with the stage medians
        f = c.status("goal_filter")
        stages = {k: float(v) for k, v in f.items() if k.startswith("median_")}
        held = {k: int(f[k]) for k in ("held_handovers", "held_released") if k in f}
        p50, p99 = percentiles(lat)
        hops = None
        if args.trace:
            ended = time.monotonic_ns()
            points = [p for p in trace.read(trace_dir) if began <= p[0] <= ended]
            hops = trace.hops(points, skip=20)
        return {
            "n": len(lat),
            "p50_ms": p50,
            "p99_ms": p99,
            "statuses": statuses,
            "unavailable": unavailable,
            **stages,
            **held,  # since the graph started (goal_filter's /diagnostics)
            "hops": hops,
        }

    def at_rate(tag, rate, n):
        """Publish n requests at `rate` per second; latency of each from its publication."""
        c.reset(SAFE_START)  # a fresh episode: goals are decided, not refused as "over"
        c.spin_until(lambda: False, 1.2)  # a fresh diagnostics message: the decision count
        published0 = int(c.status("goal_filter").get("decisions", 0))
        sent_at, k0 = {}, len(arrivals)
        t_start = time.perf_counter()
        for i in range(n):
            while (wait := t_start + i / rate - time.perf_counter()) > 0:
                # Take answers while sending, sleeping in the wait set (a busy loop here
                # would take one of the two cores from the graph).
                c.executor.spin_once(timeout_sec=wait)
            m = GoalRequest(request_id=f"{tag}{i}", kind=GoalRequest.CONTINUOUS)
            m.position.x, m.position.y = 3.0, float(np.linspace(-3, 3, 25)[i % 25])
            sent_at[m.request_id] = time.perf_counter()
            c.pub.publish(m)
        c.spin_until(lambda: len(arrivals) - k0 >= n, 60)
        c.spin_until(lambda: False, 0.5)
        lat, busy, seen = [], 0, {}
        for at, rid, reason in arrivals[k0:]:
            if rid in sent_at and rid not in seen:
                seen[rid] = (round(1e3 * (at - sent_at[rid]), 3), reason[:40])
                busy += "busy:" in reason
                lat.append(1e3 * (at - sent_at[rid]))
        if os.environ.get("BENCH_DUMP"):
            Path(os.environ["BENCH_DUMP"] + f"{tag}.json").write_text(json.dumps(seen))
        c.spin_until(lambda: False, 1.2)
        published = int(c.status("goal_filter").get("decisions", 0))
        p50, p99 = percentiles(lat)
        return {
            "rate": rate,
            "sent": n,
            "answered": len(seen),
            "filter_published": published - published0,
            "busy": busy,
            "p50_ms": p50,
            "p99_ms": p99,
        }

    arrivals: list = []  # (time, request_id, reason) of every suggestion, as it arrives
    from salt_msgs.msg import GoalSuggestion

    from salt_ros.ros import interfaces as names

    c.node.create_subscription(
        GoalSuggestion,
        names.SUGGESTION,
        lambda m: arrivals.append((time.perf_counter(), m.request_id, m.reason)),
        names.SUGGESTIONS,
    )
    with cleanup:
        assert c.wait_ready(60), graph.alive()
        got = []
        c.node.create_subscription(GoalRequest, "/bench/pong", got.append, 10)
        ping = c.node.create_publisher(GoalRequest, "/bench/ping", 10)
        c.spin_until(lambda: False, 1.0)
        # A bare service round trip: the echo node's own parameter service, an empty request.
        from rcl_interfaces.srv import GetParameters

        svc = c.node.create_client(GetParameters, "/salt_bench_echo/get_parameters")
        assert svc.wait_for_service(timeout_sec=30), "the echo node's parameter service"

        def ping_once(i):
            k = len(got)
            ping.publish(GoalRequest(request_id=f"p{i}"))
            return lambda: len(got) > k

        def call_once(i):
            return svc.call_async(GetParameters.Request()).done

        # Back to back, and after IDLE_GAP_S of idling: every process on the decision path
        # idles for milliseconds before its turn, and an idle vCPU wakes cold on this host.
        for name, send, what in (
            ("ping_pong", ping_once, "ping-pong"),
            ("service", call_once, "service round trip"),
        ):
            for key, gap, tag in (
                (name, 0.0, what),
                (f"{name}_idle", IDLE_GAP_S, f"{what} after idling"),
            ):
                rtt = []
                for i in tqdm(range(args.n + 20), desc=tag):
                    if gap:
                        time.sleep(gap)
                    t0 = time.perf_counter()
                    if c.spin_until(send(i), 2.0) and i >= 20:
                        rtt.append(1e3 * (time.perf_counter() - t0))
                b50, b99 = percentiles(rtt)
                out[key] = {"n": len(rtt), "p50_ms": b50, "p99_ms": b99, "idle_before_s": gap}
        c.node.destroy_client(svc)
        if "idle" in phases:
            out["idle"] = one_at_a_time("idle", OOD_START, np.linspace(2.0, 3.0, 11), args.n)
        if "executing" in phases:
            out["executing"] = one_at_a_time("exec", SAFE_START, np.linspace(-3, 3, 13), args.n)
        if "rates" in phases:
            out["rates"] = [
                at_rate(f"r{r}-", r, max(200, 3 * r)) for r in (100, 150, 200, 300, 500, 1000)
            ]
        if "bursts" in phases:
            out["burst_200"] = at_rate("b200-", 200, 1000)
            out["burst_1000"] = at_rate("b1000-", 1000, 1000)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    out["processes"] = "composed" if args.compose else "separate"
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(
        "graph: goal_filter and reach_avoid_monitor in one process (filter_with_monitor)"
        if args.compose
        else "graph: goal_filter and reach_avoid_monitor in processes of their own"
    )
    b50 = out["ping_pong"]["p50_ms"]
    print(f"DDS ping-pong round trip  p50 {b50:7.3f} ms  p99 {out['ping_pong']['p99_ms']:7.3f} ms")
    cold = out["ping_pong_idle"]
    print(
        f"  the same after {1e3 * IDLE_GAP_S:.0f} ms idle  p50 {cold['p50_ms']:7.3f} ms  "
        f"p99 {cold['p99_ms']:7.3f} ms  (the decision path has three round trips)"
    )
    srv, srv_cold = out["service"], out["service_idle"]
    print(
        f"bare service round trip   p50 {srv['p50_ms']:7.3f} ms  p99 {srv['p99_ms']:7.3f} ms"
        f"  (after idling: p50 {srv_cold['p50_ms']:.3f} ms, p99 {srv_cold['p99_ms']:.3f} ms)"
    )
    for phase in ("idle", "executing"):
        if phase not in out:
            continue
        r = out[phase]
        print(
            f"{phase:9s} one at a time  p50 {r['p50_ms']:7.3f} ms  p99 {r['p99_ms']:7.3f} ms  "
            f"({r['p50_ms'] / b50:5.2f}x the ping-pong at p50, "
            f"{r['p50_ms'] / cold['p50_ms']:5.2f}x after idling; statuses {r['statuses']})"
        )
        print(
            f"          {r['p50_ms'] / srv['p50_ms']:5.2f}x the service round trip at p50, "
            f"{r['p50_ms'] / srv_cold['p50_ms']:5.2f}x after idling (goal: within 3x)"
        )
        stages = ", ".join(f"{k[7:-3]} {v:.3f}" for k, v in r.items() if k.startswith("median_"))
        print(f"          filter's median per stage (ms): {stages}")
        if r["unavailable"]:
            print(f"          UNAVAILABLE: {r['unavailable']}")
        if "held_handovers" in r:
            print(
                f"          held hand-overs so far {r['held_handovers']}, released "
                f"{r['held_released']} (docs/graph.md#held-hand-over)"
            )
        if r.get("hops"):
            h = r["hops"]
            print(f"          hops (median ms over {h['n']} requests; span {h['total_ms']:.3f}):")
            for a, b, ms, share in h["hops"]:
                print(f"            {a:>24s} -> {b:<24s} {ms:6.3f}  ({100 * share:.0f} %)")
    ok = [
        r["rate"]
        for r in out.get("rates", [])
        if r["p99_ms"] < 50 and r["answered"] == r["sent"] and r["busy"] == 0
    ]
    bursts = [out[k] for k in ("burst_200", "burst_1000") if k in out]
    for r in out.get("rates", []) + bursts:
        print(
            f"{r['rate']:5d}/s x {r['sent']:4d}: answered {r['answered']}/{r['sent']} (filter "
            f"published {r['filter_published']}), busy "
            f"{r['busy']}, p50 {r['p50_ms']:8.3f} ms, p99 {r['p99_ms']:8.3f} ms"
        )
    print(
        f"sustained with p99 < 50 ms, all answered, none busy: {max(ok) if ok else 0}/s "
        "(goal >= 300/s)"
    )


if __name__ == "__main__":
    main()
