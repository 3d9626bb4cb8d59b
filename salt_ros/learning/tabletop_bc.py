"""Behaviour cloning for the tabletop, keeping the checkpoint that lifts most often.

Trains the 2 x 1024 ReLU policy on the expert demonstrations (AdamW, 100 epochs); every
``bc.eval_every`` epochs the policy runs ``bc_eval.rollouts`` episodes in robosuite (the same
seeded starts each time, so checkpoints are compared on equal terms) and the checkpoint with
the highest success rate is kept. The kept policy is then scored per object on
``bc_eval.final_rollouts`` fresh episodes at the full horizon, and exported as ``policy.pt``
(input the raw 20D state, output the 7D action) with its manifest.

    python -m salt_ros.learning.tabletop_bc [--config params/manip_offline.yaml]
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from salt_ros.core.outcome import Outcome
from salt_ros.envs.tabletop_spec import OBJECT_IDS, TabletopTask
from salt_ros.learning.bc import BCConfig, export_policy, load_demonstrations, train_bc
from salt_ros.rollouts.kinds import POOL
from salt_ros.rollouts.pool import EpisodeResult, EpisodeTask, PolicySpec


def eval_tasks(n: int, seed_base: int, max_steps: int) -> list[EpisodeTask]:
    """``n`` seeded episodes, goals cycling over the objects."""
    return [EpisodeTask(seed_base + i, i % len(OBJECT_IDS), max_steps) for i in range(n)]


def per_object(results: list[EpisodeResult]) -> dict[str, dict]:
    """Success counts and rates per object, and overall."""
    out = {}
    for g, obj in enumerate(OBJECT_IDS):
        rs = [r for r in results if r.goal == g]
        ok = sum(r.success for r in rs)
        out[obj] = {"success": ok, "episodes": len(rs), "rate": ok / max(len(rs), 1)}
    ok = sum(r.success for r in results)
    out["all"] = {"success": ok, "episodes": len(results), "rate": ok / max(len(results), 1)}
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: train, select by rollouts, score per object, export."""
    from salt_ros.core.config import load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/manip_offline.yaml")
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = TabletopTask()
    demos = load_demonstrations(cfg["paths"]["demos"])
    bc_cfg = BCConfig.from_dict(cfg["bc"])
    ev = cfg["bc_eval"]
    selection = eval_tasks(int(ev["rollouts"]), int(ev["seed_base"]), int(ev["max_steps"]))
    with POOL.open(cfg) as pool:
        count = [0]

        def evaluate(policy) -> float:
            count[0] += 1
            spec = PolicySpec.of_module(policy, f"checkpoint-{count[0]}")
            res = pool.run(selection, spec, progress=False)
            policy.train(False)
            return per_object(res)["all"]["rate"]

        policy, record = train_bc(env, demos, bc_cfg, evaluate=evaluate)
        final = eval_tasks(
            int(ev["final_rollouts"]), int(ev["final_seed_base"]), int(cfg["sim"]["horizon"])
        )
        results = pool.run(final, PolicySpec.of_module(policy, "final"), desc="final evaluation")
    scores = per_object(results)
    outcomes = {
        "reached": sum(r.outcome == Outcome.REACHED for r in results),
        "failed": sum(r.outcome == Outcome.FAILED for r in results),
        "timed_out": sum(r.outcome == Outcome.TIMED_OUT for r in results),
    }
    out = export_policy(
        env,
        policy,
        record,
        cfg,
        {"bc": cfg["bc"], "bc_eval": ev, "sim": cfg["sim"]},
        selection_success=record["best_evaluation"],
        final_success=scores,
        final_outcomes=outcomes,
    )
    art = Path(cfg["paths"]["artifacts"])
    (art / "bc_final.json").write_text(json.dumps([asdict(r) for r in results], default=str))
    for obj, s in scores.items():
        print(f"{obj}: {s['success']} of {s['episodes']} lifted ({100 * s['rate']:.1f} %)")
    print(f"policy exported to {out}")


if __name__ == "__main__":
    main()
