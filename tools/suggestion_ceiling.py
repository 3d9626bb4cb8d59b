"""How many rejected requests could get a suggestion at all, against how many the search gives.

Navigation's calibrated suggestion threshold tau_b leaves few rejected requests a suggestion
(docs/calibration.md). This separates the two possible causes on the calibration stage's own
test draws: the goal search missing safe goals (its sample budget), or no goal of the whole
goal space having V <= tau_b (the value network). For each rejected request it evaluates V on a
dense grid over the goal space, and prints, per threshold, the share of the requests where some
goal is truly feasible that have a goal at or below it: the ceiling any search could reach.

    .venv/bin/python tools/suggestion_ceiling.py [--grid 401]
"""

from __future__ import annotations

import argparse

import torch
from tqdm import tqdm

from salt_ros.core.calibration import operating_point
from salt_ros.core.config import load_config
from salt_ros.evaluation.calibrate import BatchedTask
from salt_ros.tasks import get_task


def main(argv: list[str] | None = None) -> None:
    """Print the ceiling and what the filter's search reaches, at the shipped operating point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=401, help="goals on the grid over the goal space")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    cfg = load_config(get_task("nav").offline_config, [])
    draws = BatchedTask(cfg, progress=False)
    op = operating_point(draws.monitor.info)
    ta, tb = op.approve, op.suggest
    c = cfg["calibration"]
    s, g, ids = draws.rejected(int(c["test_suggest_requests"]), "test_suggest", ta)
    lo, hi = draws.env.goal_space.low_tensor(), draws.env.goal_space.high_tensor()
    goals = lo + (hi - lo) * torch.linspace(0, 1, args.grid).unsqueeze(1)
    best = torch.stack(
        [
            draws.monitor.values(s[i].expand(args.grid, -1), goals).min()
            for i in tqdm(range(s.shape[0]), desc="value grids")
        ]
    )
    somewhere = draws.feasible_somewhere(s, ids)
    made = next(draws.suggestions(s, g, ids, ta, [tb], seed=int(c.get("seed", 0)) + 1)).made
    n = int(somewhere.sum())
    print(f"operating point: {op.text}")
    print(f"rejected requests: {s.shape[0]}; some goal truly feasible: {n}")
    print("threshold | requests with a goal at or below it | share of the feasible-somewhere")
    for t in sorted({0.0, -0.05, -0.1, tb}, reverse=True):
        has = best <= t
        print(f"{t:+.3f} | {int(has.sum())} | {float((has & somewhere).sum()) / max(1, n):.1%}")
    reach = best <= tb
    print(
        f"at tau_b {tb:+.3f} the search suggests for {int(made.sum())} requests "
        f"({float((made & somewhere).sum()) / max(1, n):.1%} of the feasible-somewhere); "
        f"{int((reach & ~made).sum())} requests have a goal at or below tau_b that it missed"
    )


if __name__ == "__main__":
    main()
