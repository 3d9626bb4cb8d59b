"""Value training on this machine: wall time and F1 of the two solvers, measured in one run.

Trains ``rollout`` and ``rarl`` with the budgets of params/nav_offline.yaml (times ``--scale``)
on the shipped BC policy, then scores both on the dense grid (rollout ground truth, cached in
artifacts/nav). Prints each solver's wall time and F1, the first time the rollout solver's
held-out F1 reached ``--target``, and the ratio of the two wall times (goal: rollout reaches
F1 >= 0.98 in under a tenth of rarl's wall time).

    .venv/bin/python bench/nav_value_training.py [--scale 0.25]
"""

import argparse
import json
from pathlib import Path

import torch

from salt_ros.core.batching import batched_forward
from salt_ros.core.config import load_config
from salt_ros.core.metrics import value_confusion
from salt_ros.core.model_store import load_model, sha256_of
from salt_ros.envs import make_env
from salt_ros.evaluation.table1 import dense_grid, ground_truth
from salt_ros.learning.trajectories import ValidationSet
from salt_ros.learning.value import ValueConfig, rollout_source, train_value
from salt_ros.tasks import get_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="params/nav_offline.yaml")
    ap.add_argument("--scale", type=float, default=1.0, help="multiply both budgets")
    ap.add_argument("--target", type=float, default=0.98)
    ap.add_argument("--out", default="artifacts/nav/bench_value_training.json")
    args = ap.parse_args()
    cfg = load_config(args.config)
    torch.set_num_threads(int(cfg.get("threads", 2)))
    env = make_env(cfg["env"])
    folder = get_task("nav").model_dir
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    aug = dense_grid(env)
    truth, _ = ground_truth(
        env,
        policy,
        aug,
        Path("artifacts/nav/dense_grid_truth.npz"),
        sha256_of(folder / "policy.pt"),
    )
    vcfg = dict(cfg["value"])
    val = ValidationSet.make(env, policy, vcfg["validation"], vcfg.get("seed", 0))
    results = {}
    for solver in ("rollout", "rarl"):
        d = json.loads(json.dumps(vcfg))
        d["warmup_steps"] = max(1, int(d["warmup_steps"] * args.scale))
        d["rollout"]["steps"] = max(1, int(d["rollout"]["steps"] * args.scale))
        d["rarl"]["steps"] = max(1, int(d["rarl"]["steps"] * args.scale))
        d["rarl"]["gamma_period"] = max(1, int(d["rarl"]["gamma_period"] * args.scale))
        c = ValueConfig.from_dict(d).for_solver(solver)
        fit = train_value(env, c, rollout_source(env, policy, c), val)
        net, info = fit.net, {**fit.info, "curve": fit.curve}
        conf = value_confusion(batched_forward(net, aug), truth).as_dict()
        hit = next((p["seconds"] for p in info["curve"] if p["val_f1"] >= args.target), None)
        results[solver] = {
            "wall_seconds": info["wall_seconds"],
            "dense_grid": conf,
            "seconds_to_target_f1": hit,
        }
        print(
            f"{solver:8s} wall {info['wall_seconds']:8.1f} s  dense-grid F1 {conf['f1']:.4f}  "
            f"FSR {conf['fsr']:.2f} %  held-out F1 >= {args.target} after {hit} s"
        )
    ratio = results["rollout"]["wall_seconds"] / results["rarl"]["wall_seconds"]
    print(f"rollout / rarl wall time ratio: {ratio:.3f}  (goal < 0.1 with rollout F1 >= 0.98)")
    results["ratio_rollout_over_rarl"] = ratio
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
