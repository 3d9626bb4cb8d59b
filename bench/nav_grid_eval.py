"""Dense-grid evaluation cost against its floor, the policy network alone.

Times the Table I ground truth (rollouts from all 1,000,000 grid points, finished ones
dropped) and then the same number of policy forwards at exactly the same batch sizes, on
inputs of the same shape, in the same run. Prints the ratio (goal: <= 1.5).

    .venv/bin/python bench/nav_grid_eval.py [--fraction 0.1] [--repeats 1]
"""

import argparse
import time

import torch

from salt_ros.core.batching import batched_forward
from salt_ros.core.model_store import load_model
from salt_ros.envs import make_env
from salt_ros.evaluation.table1 import dense_grid
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.tasks import get_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fraction", type=float, default=1.0, help="share of the grid to use")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=65536)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    env = make_env("dubins")
    folder = get_task("nav").model_dir
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    aug = dense_grid(env)
    if args.fraction < 1.0:
        keep = torch.randperm(aug.shape[0], generator=torch.Generator().manual_seed(0))
        aug = aug[keep[: int(args.fraction * aug.shape[0])]]
    s, g = env.split(aug)
    t0 = time.perf_counter()
    out = rollout_outcomes(env, policy, s, g, chunk=args.chunk, progress=True)
    t_eval = time.perf_counter() - t0
    x = torch.cat([s, g], dim=1)
    t0 = time.perf_counter()
    for n in out.batch_sizes:
        batched_forward(policy, x[:n], args.chunk)
    t_floor = time.perf_counter() - t0
    print(
        f"points {aug.shape[0]:,}, policy rows {out.policy_rows:,}, steps {len(out.batch_sizes)}"
    )
    print(f"dense-grid evaluation   {t_eval:8.2f} s")
    print(f"policy forwards alone   {t_floor:8.2f} s (same batch sizes)")
    print(f"ratio evaluation/floor  {t_eval / t_floor:8.3f}   (goal <= 1.5)")


if __name__ == "__main__":
    main()
