"""Demonstrations for the tabletop: the scripted expert, kept when it succeeds.

Runs expert episodes (seeded starts, goals cycling over the objects) in the rollout pool until
every object has ``demos.per_object`` successful ones, and writes them with the expert's own
success rate to ``paths.demos`` (recorded in the model folder's manifest).

    python -m salt_ros.learning.tabletop_demos [--config params/manip_offline.yaml]
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from salt_ros.envs.tabletop_spec import OBJECT_IDS
from salt_ros.experts.tabletop_expert import ScriptedExpertConfig
from salt_ros.rollouts.kinds import POOL
from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, RolloutPool


def collect_expert_demos(cfg: dict, pool: RolloutPool, progress: bool = True) -> tuple[dict, dict]:
    """Successful expert episodes, per_object of each object; returns (arrays, info)."""
    per = int(cfg["demos"]["per_object"])
    expert = PolicySpec("expert", expert=asdict(ScriptedExpertConfig(**cfg["expert"])))
    kept: dict[int, list] = {g: [] for g in range(len(OBJECT_IDS))}
    tried = {g: 0 for g in kept}
    succeeded = {g: 0 for g in kept}
    seed = int(cfg["demos"]["seed_base"])
    while any(len(v) < per for v in kept.values()):
        if any(tried[g] >= 10 * per and len(kept[g]) < per for g in kept):
            raise RuntimeError(f"the expert keeps failing: {tried} tried, {succeeded} succeeded")
        need = [g for g, v in kept.items() if len(v) < per]
        batch = []
        for g in need:
            for _ in range(per - len(kept[g])):
                batch.append(EpisodeTask(seed, g, int(cfg["demos"]["max_steps"]), True, seed))
                seed += 1
        for r in pool.run(batch, expert, progress, desc="expert demonstrations"):
            tried[r.goal] += 1
            succeeded[r.goal] += int(r.success)
            if r.success and len(kept[r.goal]) < per:
                kept[r.goal].append(r)
    states, actions, goals, traj = [], [], [], []
    k = 0
    for g in sorted(kept):
        for r in kept[g]:
            states.append(r.scenes)
            actions.append(r.actions)
            goals.append(np.full((r.scenes.shape[0], 1), float(g)))
            traj.append(np.full(r.scenes.shape[0], k))
            k += 1
    arrays = {
        "states": np.concatenate(states).astype(np.float32),
        "actions": np.concatenate(actions).astype(np.float32),
        "goals": np.concatenate(goals).astype(np.float32),
        "traj": np.concatenate(traj).astype(np.int32),
    }
    info = {
        "trajectories": k,
        "pairs": int(arrays["states"].shape[0]),
        "expert_success": {
            OBJECT_IDS[g]: {
                "kept": len(kept[g]),
                "succeeded": succeeded[g],
                "tried": tried[g],
                "rate": succeeded[g] / tried[g],
            }
            for g in kept
        },
    }
    return arrays, info


def main(argv: list[str] | None = None) -> None:
    """Command line: collect and save the demonstrations."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import record_data

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/manip_offline.yaml")
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    with POOL.open(cfg) as pool:
        arrays, info = collect_expert_demos(cfg, pool)
    path = Path(cfg["paths"]["demos"])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    record_data(
        path.parent,
        path.name,
        kind="demonstrations",
        config={"expert": cfg["expert"], "demos": cfg["demos"], "sim": cfg["sim"]},
        info=info,
    )
    for obj, s in info["expert_success"].items():
        print(
            f"{obj}: expert succeeded {s['succeeded']} of {s['tried']} ({100 * s['rate']:.1f} %)"
        )
    print(f"{info['trajectories']} demonstrations, {info['pairs']} state-action pairs -> {path}")


if __name__ == "__main__":
    main()
