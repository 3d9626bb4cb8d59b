"""Demo on the shipped navigation models: is each requested goal safe, and what to do instead.

For a few start states and requested goals it prints V(s; g_h), the decision of the goal search
(execute g_h, or the closest goal with V <= 0), and, as a check that needs no trust in the
network, what a rollout of the policy actually does for both goals. It then draws the Fig. 3
style picture. No training is needed: everything comes from ``salt_ros/models/nav``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch

from salt_ros.core.config import load_config
from salt_ros.core.model_store import load_model
from salt_ros.envs import make_env
from salt_ros.evaluation import figures
from salt_ros.evaluation.suggestions import unsafe_requests
from salt_ros.safety.goal_search import REQUESTED, continuous_goal_search, search_config
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.tasks import get_task

CASES = [
    # (x, y, phi, requested g_y): free starts, heading east into the passage or not.
    (-3.0, 0.0, math.pi / 2, 0.0),
    (-3.0, 0.0, math.pi / 2, 2.0),
    (-2.0, -3.0, 0.0, -2.0),
    (-4.2, 4.2, 0.0, 1.0),  # heading north, 0.3 m from the wall: nothing is safe
]
#: Extra requests drawn (seeded) among those the policy fails and the monitor rejects.
N_UNSAFE = 4

OUTCOME = {1: "reaches", -1: "collides", 0: "times out"}


def main(argv: list[str] | None = None) -> None:
    """Command line: print the decisions and write the picture."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default=None, help="model folder (default: shipped models)")
    ap.add_argument("--out", default="docs/demo", help="folder for the picture")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default="params/nav_offline.yaml", help="for its search section")
    args = ap.parse_args(argv)
    torch.manual_seed(args.seed)
    env = make_env("dubins")
    folder = Path(args.models) if args.models else get_task(env.name).model_dir
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    monitor = LearnedValueMonitor.from_folder(env, folder)
    gen = torch.Generator().manual_seed(args.seed)
    cfg = load_config(args.config) if Path(args.config).is_file() else {}
    search = search_config(cfg)
    cases = [(torch.tensor([x, y, phi]), gy) for x, y, phi, gy in CASES]
    s_bad, g_bad = unsafe_requests(env, policy, monitor, N_UNSAFE, seed=args.seed)
    cases += [(s, float(g[0])) for s, g in zip(s_bad, g_bad, strict=True)]
    print(f"models: {folder}; search: {search}")
    print(
        f"{'start (x, y, phi)':>24} {'g_h':>6} {'V(s,g_h)':>9}  {'decision':<38} "
        f"{'V(s,g)':>8}  rollout check"
    )
    for s, gy in cases:
        x, y, phi = (float(v) for v in s)
        res = continuous_goal_search(monitor, s, torch.tensor([gy]), search, gen)
        _, o_h = figures.trajectory(env, policy, s, gy)
        if res.status == REQUESTED:
            decision = "execute g_h"
            check = f"g_h {OUTCOME[o_h]}"
        elif res.goal is not None:
            gr = float(res.goal[0])
            _, o_r = figures.trajectory(env, policy, s, gr)
            decision = f"suggest g_y = {gr:+.2f} ({res.candidates_evaluated} evaluated)"
            check = f"g_h {OUTCOME[o_h]}, suggestion {OUTCOME[o_r]}"
        else:
            decision = "no safe goal: ask again"
            check = f"g_h {OUTCOME[o_h]}"
        print(
            f"({x:+5.1f}, {y:+5.1f}, {phi:4.2f}) {gy:+6.2f} {res.requested_value:+9.3f}  "
            f"{decision:<38} {res.value:+8.3f}  {check}"
        )
    with np.load(folder / "demos.npz") as d:
        demos = {k: d[k] for k in d.files}
    out = Path(args.out) / "fig3_navigation.png"
    info = figures.fig3(env, policy, monitor, demos, out, search=search)
    print(f"picture: {out}  ({info})")


if __name__ == "__main__":
    main()
