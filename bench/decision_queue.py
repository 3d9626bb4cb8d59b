"""The goal filter's decision path without DDS: its scheduler and core in one process.

What ``bench/graph_latency.py`` measures over DDS between processes, measured here with
everything ROS adds taken away: the filter's own ``DecisionQueue`` (its decision and busy
threads, batches, prefetch, hand-over ordering) and its ``GoalFilter`` core, deciding with the
shipped navigation value and its calibrated operating point, one request at a time. The
monitor is called in-process (``LearnedValueMonitor.values_at``) and the hand-over goes to an
executor thread that confirms it, so the thread hops stay and only the transport goes.

Baseline, measured in the same run: a bare round trip from this thread to another thread and
back (a ``queue.Queue`` per direction), the in-process analogue of the DDS ping-pong.
Each phase prints its p50 and p99, their ratio to that round trip, and the core's
``GoalFilter.decide`` alone (no queue, no threads) for the same requests. The queue decides
on its own thread here (``DecisionQueue.start()``); the node decides on the thread that spins
its executor (``DecisionQueue.run``), which needs an executor to spin.

    .venv/bin/python bench/decision_queue.py [--n 1000] [--out artifacts/decision_queue.json]
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import threading
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from salt_ros.envs import make_env
from salt_ros.safety.goal_filter import (
    CONTINUOUS,
    Evaluation,
    FilterConfig,
    GoalFilter,
    Request,
    Status,
)
from salt_ros.safety.goal_search import ContinuousSearchConfig
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.safety.scheduler import DecisionQueue, Opened
from salt_ros.tasks import shipped_params

SAFE_START = [-3.0, 0.0, 1.5707963]  # bench/graph_latency.py's: approvals
OOD_START = [-1.604, 0.639, 5.718]  # its unsafe start: searches (ALTERNATIVE or NO_SAFE_GOAL)


def pct(ms: list[float]) -> tuple[float, float]:
    """(p50, p99) in ms."""
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))


class InProcessHandler:
    """The node's Handler with the transport removed: same core, same order of work."""

    def __init__(self, env, monitor, op, state):
        # the graph's own search settings (params/nav_graph.yaml), as graph_latency runs them
        params = yaml.safe_load(shipped_params("nav_graph.yaml").read_text())
        node = params["/**/goal_filter"]["ros__parameters"]
        search = ContinuousSearchConfig(**node["search"])
        self.core = GoalFilter(env, FilterConfig(search=search, seed=int(node["seed"])))
        self.monitor, self.op, self.state = monitor, op, state
        self.answers: queue.Queue = queue.Queue()
        self.handovers: queue.Queue = queue.Queue()
        self.executor = threading.Thread(target=self._execute, daemon=True)
        self.executor.start()

    def evaluate(self, goals: torch.Tensor) -> Evaluation:
        values = self.monitor.values_at(self.state, goals)
        return Evaluation(values, 0.0, 0, "salt", self.op.approve, self.op.suggest, self.op.text)

    def _execute(self):  # the executor's side of the hand-over: take the goal, confirm it
        while True:
            done = self.handovers.get()
            done.set()

    def prefetch(self, requests):
        pass  # one request at a time: nothing to batch (the node skips it below 2 too)

    def decide(self, request, queued):
        decision = self.core.decide(request, self.evaluate)
        handover = None
        if decision.status == Status.APPROVED:
            handover = threading.Event()
            self.handovers.put(handover)
        return Opened(request, decision, handover)

    def finish(self, opened):
        if opened.handover is not None and not opened.handover.wait(1.0):
            raise TimeoutError("executor thread did not confirm")
        self.publish(opened.decision)

    def respond(self, answer):
        return False, "not used"

    def failed(self, request, why):
        return self.core.failed(request, why)

    def busy(self, request, waiting):
        return self.core.busy(request, waiting)

    def publish(self, decision):
        self.answers.put((time.perf_counter(), decision))

    def cancel(self, handover):
        pass

    def end_batch(self):
        pass

    def answered(self):
        pass

    def log_error(self, text):
        print("error:", text)


def thread_round_trip(n: int) -> list[float]:
    """ms of a bare request and answer between this thread and another one."""
    ping, pong = queue.Queue(), queue.Queue()

    def echo():
        while (item := ping.get()) is not None:
            pong.put(item)

    t = threading.Thread(target=echo, daemon=True)
    t.start()
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        ping.put(i)
        pong.get()
        out.append(1e3 * (time.perf_counter() - t0))
    ping.put(None)
    t.join()
    return out


def phase(env, monitor, op, start, goals, tag: str) -> dict:
    """Latency through the queue and the core alone, for one start and its goals."""
    state = torch.tensor(start, dtype=torch.float32)
    h = InProcessHandler(env, monitor, op, state)
    q = DecisionQueue(h, queue_size=200).start()
    through, statuses = [], {}
    try:
        for i, x in enumerate(goals):
            req = Request(f"{tag}-{i}", CONTINUOUS, (float(x[0]), float(x[1]), 0.0))
            t0 = time.perf_counter()
            q.submit(req)
            t1, d = h.answers.get(timeout=10)
            through.append(1e3 * (t1 - t0))
            statuses[Status(d.status).name] = statuses.get(Status(d.status).name, 0) + 1
    finally:
        q.close()
    alone_core = GoalFilter(env, h.core.config)
    alone = []
    for i, x in enumerate(goals):
        req = Request(f"{tag}-alone-{i}", CONTINUOUS, (float(x[0]), float(x[1]), 0.0))
        t0 = time.perf_counter()
        alone_core.decide(req, h.evaluate)
        alone.append(1e3 * (time.perf_counter() - t0))
    return {"through_queue": pct(through), "decide_alone": pct(alone), "statuses": statuses}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--out", default="artifacts/decision_queue.json")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as the nodes run (one core each on this machine)
    env = make_env("dubins")
    monitor = LearnedValueMonitor.from_folder(env)
    op = monitor.operating_point()
    # graph_latency's goals: (3, y) for y on 25 points from -3 to 3, in turn
    ys = np.linspace(-3, 3, 25)[np.arange(args.n) % 25]
    goals = np.stack([np.full(args.n, 3.0), ys], 1)
    thread_round_trip(200)  # warm-up
    base = pct(thread_round_trip(args.n))
    results = {"thread_round_trip": base, "operating_point": op.text}
    print(f"thread round trip (baseline): p50 {base[0]:.3f} ms, p99 {base[1]:.3f} ms")
    print(f"operating point: {op.text}")
    for name, start, asked in (
        ("from the safe start", SAFE_START, goals),
        ("from the unsafe start", OOD_START, goals),
    ):
        r = phase(env, monitor, op, start, asked, name.split()[-2])
        results[name] = r
        (p50, p99), (a50, a99) = r["through_queue"], r["decide_alone"]
        print(
            f"{name}: through the queue p50 {p50:.2f} ms ({p50 / base[0]:.1f}x the round trip), "
            f"p99 {p99:.2f} ms ({p99 / base[1]:.1f}x); decide alone p50 {a50:.2f} ms, "
            f"p99 {a99:.2f} ms; queue and threads add {p50 - a50:.2f} ms at p50; {r['statuses']}"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=lambda v: None if math.isnan(v) else v))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
