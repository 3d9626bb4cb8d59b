"""Table I, manipulation row: the value network against robosuite ground truth near V = 0.

Per seed: draw ``candidates`` episode starts (seeded resets) with a goal object each, keep the
``pairs`` whose |V(s; g)| is smallest (the states the monitor finds hardest, as in the paper),
roll the policy out from each in the rollout pool, and compare "V <= 0" with the outcome:
TSR, TFR, FSR, FFR (percent) and F1 (success positive). Mean and standard deviation over seeds.

The paper's run is 1,000 pairs x 10 seeds (``--set table1.seeds=10``); the default here is what
fits a working session on a 2-core machine, and the report says which ran. ``--extend`` with
``--set table1.first_seed=K`` adds seeds to an earlier run of the same network and sampling.

    python -m salt_ros.evaluation.table1_manip [--config params/manip_offline.yaml]
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.metrics import value_confusion
from salt_ros.envs.tabletop_spec import OBJECT_IDS, TabletopTask
from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, RolloutPool

PAPER = {"tsr": 59.98, "tfr": 14.55, "fsr": 12.64, "ffr": 12.83, "f1": 0.82}


def near_boundary_starts(sim, value, n_candidates: int, n_pairs: int, seed: int):
    """Seeds and goals of the ``n_pairs`` starts with the smallest |V| among the candidates."""
    env = TabletopTask()
    gen = torch.Generator().manual_seed(seed)
    base = 10_000_000 * (seed + 1)
    seeds = [base + i for i in range(n_candidates)]
    goals = torch.randint(0, len(OBJECT_IDS), (n_candidates,), generator=gen)
    scenes = []
    for s in tqdm(seeds, desc=f"candidate starts (seed {seed})", leave=False):
        scenes.append(torch.as_tensor(sim.reset(s), dtype=torch.float32))
    x = env.augment(torch.stack(scenes), goals.float().unsqueeze(1))
    with torch.no_grad():
        v = value(x)
    keep = torch.argsort(v.abs())[:n_pairs]
    return [seeds[i] for i in keep.tolist()], goals[keep].tolist(), v[keep]


def run_table(cfg: dict, progress: bool = True) -> dict:
    """Every seed of the configured run; returns per-seed and aggregate rows."""
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim

    env = TabletopTask()
    folder = Path(cfg["paths"]["models"])
    t = cfg["table1"]
    value, entry = load_model(
        folder, t.get("value_file", "value.pt"), kind="value", env_description=env.describe()
    )
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    rows = []
    with RolloutPool(int(cfg.get("workers", 2)), SimConfig(**cfg["sim"])) as pool:
        spec = PolicySpec.of_module(policy, "table1")
        first = int(t.get("first_seed", 0))
        for seed in range(first, first + int(t["seeds"])):
            seeds, goals, v = near_boundary_starts(
                sim, value, int(t["candidates"]), int(t["pairs"]), seed
            )
            horizon = int(cfg["sim"]["horizon"])
            tasks = [EpisodeTask(s, g, horizon) for s, g in zip(seeds, goals, strict=True)]
            res = pool.run(tasks, spec, progress, desc=f"Table I rollouts (seed {seed})")
            ok = torch.tensor([r.success for r in res])
            c = value_confusion(v, ok).as_dict()
            c.update(
                seed=seed,
                value_sha256=entry["sha256"],
                candidates=int(t["candidates"]),
                pairs=len(res),
                success_rate=float(ok.float().mean()),
                max_abs_v=float(v.abs().max()),
            )
            rows.append(c)
    sim.close()
    return {"seeds": rows, "aggregate": aggregate(rows), "config": t, "paper": PAPER}


def aggregate(rows: list[dict]) -> dict:
    """Mean and sample standard deviation over seeds of each rate and F1."""
    agg = {}
    for k in ("tsr", "tfr", "fsr", "ffr", "f1"):
        vals = [r[k] for r in rows]
        agg[k] = {
            "mean": statistics.fmean(vals),
            "std": statistics.stdev(vals) if len(vals) > 1 else 0.0,
        }
    agg["seeds"] = len(rows)
    return agg


def merge(old: list[dict], new: list[dict]) -> list[dict]:
    """Seeds of an earlier run of the same network and sampling, with the new ones (by seed)."""
    key = {(r["value_sha256"], r["pairs"], r["candidates"]) for r in new}
    kept = {
        r["seed"]: r
        for r in old
        if (r.get("value_sha256"), r.get("pairs"), r.get("candidates")) in key
    }
    kept.update({r["seed"]: r for r in new})
    return [kept[s] for s in sorted(kept)]


def main(argv: list[str] | None = None) -> None:
    """Command line: run Table I (manipulation) and write it to the artifacts and the report."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import update_metrics

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/manip_offline.yaml")
    ap.add_argument(
        "--extend",
        action="store_true",
        help="add these seeds to the earlier run's (same network, pairs and candidates)",
    )
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    out = run_table(cfg)
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    previous = art / "table1.json"
    if args.extend and previous.is_file():
        out["seeds"] = merge(json.loads(previous.read_text())["seeds"], out["seeds"])
        out["aggregate"] = aggregate(out["seeds"])
    previous.write_text(json.dumps(out, indent=2))
    name = cfg["table1"].get("value_file", "value.pt")
    update_metrics(
        Path(cfg["paths"]["models"]),
        name,
        {"table1": out["aggregate"], "table1_seeds": out["seeds"]},
    )
    a = out["aggregate"]
    print(f"{len(out['seeds'])} seed(s) x {cfg['table1']['pairs']} pairs ({name}):")
    for k in ("tsr", "tfr", "fsr", "ffr"):
        print(f"  {k.upper()} {a[k]['mean']:6.2f} +- {a[k]['std']:.2f} %  (paper {PAPER[k]})")
    print(f"  F1  {a['f1']['mean']:.3f} +- {a['f1']['std']:.3f}    (paper {PAPER['f1']})")


if __name__ == "__main__":
    main()
