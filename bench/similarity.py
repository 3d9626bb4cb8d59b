"""Cost of similarity in the goal filter: ranking 9 candidates, against one value-network call.

For each offline measure (euclidean, cosine, sirl) times one query, 9 candidates against the
requested object, cold (a fresh measure: empty embedding cache, first TorchScript call) and
warm (the same query again, median of many), beside one batched call of the shipped
navigation value network on 9 candidate goals at one state, in the same run. The LLM measure
is not timed: it needs a remote endpoint, and its cost is that service's latency.

    .venv/bin/python bench/similarity.py [--repeats 200]
"""

import argparse
import statistics
import time

import torch

from salt_ros.envs import make_env
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.similarity import make_measure
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.similarity.cosine import load_sentence_model

INTENT = "microwaving soup"
REQUESTED = "brown_bowl"


def timed(fn, repeats: int) -> float:
    """Median seconds of ``fn()`` over ``repeats`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)  # as in the nodes
    catalog = ObjectCatalog.load()
    cands = [i for i in catalog.ids if i != REQUESTED]

    env = make_env("dubins")
    monitor = LearnedValueMonitor.from_folder(env)
    state = torch.tensor([-2.0, 0.0, 0.0])
    goals = torch.stack([env.goal_from_position((3.0, y, 0.0)) for y in torch.linspace(-3, 3, 9)])
    monitor.values_at(state, goals)  # first TorchScript call out of the way
    t_value = timed(lambda: monitor.values_at(state, goals), args.repeats)

    t0 = time.perf_counter()
    sentence_model = load_sentence_model()
    t_load = time.perf_counter() - t0
    rows = []
    for name in ("euclidean", "cosine", "sirl"):
        t0 = time.perf_counter()
        if name == "cosine":
            from salt_ros.similarity.cosine import CosineSimilarity

            m = CosineSimilarity(catalog, model=sentence_model)  # loaded once, above
        else:
            m = make_measure(name, catalog)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        m.distances(cands, REQUESTED, INTENT)
        t_cold = time.perf_counter() - t0
        t_warm = timed(lambda m=m: m.distances(cands, REQUESTED, INTENT), args.repeats)
        rows.append((name, t_build, t_cold, t_warm))

    print(f"one query: {len(cands)} candidates against {REQUESTED!r}, intent {INTENT!r}")
    print(f"value network, 9 goals at one state (baseline): {1e3 * t_value:8.3f} ms")
    print(f"sentence model load (cosine, once per process):  {t_load:8.2f} s")
    print(
        f"{'measure':10s} {'build ms':>10s} {'cold ms':>10s} {'warm ms':>10s} "
        f"{'cold/value':>11s} {'warm/value':>11s}"
    )
    for name, b, c, w in rows:
        print(
            f"{name:10s} {1e3 * b:10.3f} {1e3 * c:10.3f} {1e3 * w:10.3f} "
            f"{c / t_value:11.2f} {w / t_value:11.3f}"
        )


if __name__ == "__main__":
    main()
