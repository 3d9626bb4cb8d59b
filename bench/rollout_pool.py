"""Rollout pool throughput: episodes per second with 1 and 2 workers, against one simulator.

The same fixed tasks (the shipped BC policy ``salt_ros/models/manip/policy.pt``; seeds
0..N-1, goals cycling over the three objects, ``--max-steps`` steps at most) run through:

- ``in-process``: a ``run_episode`` loop on one ``TabletopSim`` in this process, the
  per-episode cost without any pool;
- ``RolloutPool`` (``salt_ros.rollouts.pool``) with each ``--workers`` count, locally or on
  the Ray cluster at ``--ray-address``;
- with ``--old-pool FILE``, another pool implementation loaded from that file with the same
  interface, e.g. the process pool before Ray::

      git show 08752bc:salt_ros/rollouts/pool.py > /tmp/old_pool.py

Each pool is warmed (its workers start and load the policy) before the timed run. Prints
episodes/s (with ``--rounds R``, the median of R rounds), the ratio 2 workers / 1 worker (goal
>= 1.8) and the overhead per episode of the pool against the in-process loop and against the
old pool (goal < 5 %). Every run's outcomes must equal the in-process loop's: episodes are pure
functions of their tasks.

    .venv/bin/python bench/rollout_pool.py [--episodes 40] [--max-steps 100] [--workers 1 2]
        [--old-pool FILE] [--ray-address HOST:PORT] [--no-baseline] [--rounds 1]
"""

import argparse
import importlib
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from salt_ros.core.model_store import load_model
from salt_ros.envs.tabletop_spec import TabletopTask

MODELS = Path(__file__).resolve().parents[1] / "salt_ros" / "models" / "manip"


def load_pool_module(path: str):
    """The pool module in ``path``, importable by name so that its workers can import it."""
    p = Path(path).resolve()
    sys.path.insert(0, str(p.parent))  # spawned workers inherit sys.path
    return importlib.import_module(p.stem)


def tasks_of(mod, n: int, max_steps: int) -> list:
    """The fixed task list, built with ``mod``'s own EpisodeTask."""
    return [mod.EpisodeTask(seed=s, goal=s % 3, max_steps=max_steps) for s in range(n)]


def summary(results) -> list[tuple]:
    """What must not depend on the pool: seed, goal, outcome and steps of every episode."""
    return [(r.seed, r.goal, int(r.outcome), r.steps) for r in results]


def in_process(mod, policy, n: int, max_steps: int) -> tuple[float, list]:
    """Episodes per second of a plain loop on one simulator, and its results."""
    from salt_ros.envs.robosuite_tabletop import TabletopSim

    sim, env, cache = TabletopSim(), TabletopTask(), {}
    spec = mod.PolicySpec.of_module(policy, "bench")
    tasks = tasks_of(mod, n, max_steps)
    mod.run_episode(sim, mod.make_actor(spec, cache), tasks[0], env)  # warm: load the policy
    t0 = time.perf_counter()
    res = [mod.run_episode(sim, mod.make_actor(spec, cache), t, env) for t in tasks]
    rate = n / (time.perf_counter() - t0)
    sim.close()
    return rate, res


def pooled(mod, policy, workers: int, n: int, max_steps: int, **kw) -> tuple[float, list]:
    """Episodes per second through ``mod.RolloutPool`` with ``workers`` workers."""
    spec = mod.PolicySpec.of_module(policy, "bench")
    tasks = tasks_of(mod, n, max_steps)
    with mod.RolloutPool(workers, **kw) as pool:
        if kw.get("address"):  # one CPU per actor: on 1-CPU nodes each actor has a node
            import ray

            nodes = [n for n in ray.nodes() if n["Alive"]]
            cpus = sum(n["Resources"].get("CPU", 0) for n in nodes)
            print(f"Ray cluster at {kw['address']}: {len(nodes)} nodes, {cpus:g} CPUs")
        pool.run(tasks[:workers], spec, progress=False)  # warm: every worker loads the policy
        t0 = time.perf_counter()
        res = pool.run(tasks, spec, progress=False)
        return n / (time.perf_counter() - t0), res


def main() -> None:
    """Run the measurements and print rates and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--max-steps", type=int, default=100)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--old-pool", help="file of another pool implementation to compare")
    ap.add_argument("--ray-address", help="run RolloutPool on this Ray cluster")
    ap.add_argument("--no-baseline", action="store_true", help="skip the in-process loop")
    ap.add_argument("--rounds", type=int, default=1, help="repeat; ratios of the medians")
    args = ap.parse_args()
    torch.set_num_threads(1)  # as in the workers: one core per simulator
    import salt_ros.rollouts.pool as new

    policy, _ = load_model(
        MODELS, "policy.pt", kind="policy", env_description=TabletopTask().describe()
    )
    n, steps = args.episodes, args.max_steps
    print(f"{n} episodes of at most {steps} steps; load average {os.getloadavg()[0]:.2f}")
    kw = {"address": args.ray_address} if args.ray_address else {}
    pools = [("RolloutPool", new, kw)]
    if args.old_pool:
        pools.insert(0, ("old pool", load_pool_module(args.old_pool), {}))
    runs: dict[tuple[str, int], list[float]] = {}
    ref = None

    def report(key: tuple[str, int], rate: float, res: list) -> None:
        nonlocal ref
        runs.setdefault(key, []).append(rate)
        same = "" if ref is None else f"  results equal: {summary(res) == summary(ref)}"
        ref = ref or res
        label = f"{key[0]}, {key[1]} worker(s):"
        print(f"{label:32s} {rate:6.3f} episodes/s{same}  load {os.getloadavg()[0]:.2f}")

    # Rounds, and the pools side by side per worker count: other load on the machine drifts
    # less between the figures that are compared.
    for _ in range(args.rounds):
        if not args.no_baseline:
            report(("in-process", 1), *in_process(new, policy, n, steps))
        for w in args.workers:
            for name, mod, extra in pools:
                report((name, w), *pooled(mod, policy, w, n, steps, **extra))
    rates = {k: float(np.median(v)) for k, v in runs.items()}
    if args.rounds > 1:
        for (name, w), rate in rates.items():
            print(f"median of {args.rounds}, {name}, {w} worker(s): {rate:6.3f} episodes/s")

    def ratio(text: str, a, b, goal: str = "") -> None:
        if a in rates and b in rates:
            print(f"{text:38s} {rates[a] / rates[b]:6.3f}   {goal}")

    def overhead(text: str, pool, base) -> None:
        if pool in rates and base in rates:
            pct = 100 * (rates[base] / rates[pool] - 1)  # extra wall time per episode
            print(f"{text:38s} {pct:+6.1f} %  (goal < 5 %)")

    for name, _, _ in pools:
        ratio(f"{name}: 2 workers / 1 worker", (name, 2), (name, 1), "(goal >= 1.8)")
        overhead(f"{name} 1 worker vs in-process", (name, 1), ("in-process", 1))
    for w in args.workers:
        overhead(f"RolloutPool vs old pool, {w} worker(s)", ("RolloutPool", w), ("old pool", w))


if __name__ == "__main__":
    main()
