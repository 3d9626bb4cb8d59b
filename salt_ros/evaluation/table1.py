"""Table I: the value network's sign V <= 0 against rollout ground truth, both tasks.

Each task names its protocol in the registry (:mod:`salt_ros.tasks`):

- ``dense_grid`` (navigation): 50 x 50 x 20 x 20 points over x, y in [-5, 5] (ends included),
  phi in [0, 2 pi) (end excluded) and g_y in [-3, 3] (ends included), 1,000,000 (s, g) in all;
  the BC policy is rolled out 400 steps from every point (batched, finished rollouts dropped);
  every value network in the model folder is scored, with its bound projection on and off,
  plus a conservative threshold calibrated on held-out uniform points.
- ``near_boundary`` (manipulation): per seed, ``candidates`` seeded episode starts with a goal
  object each; the ``pairs`` with the smallest |V(s; g)| (the states the monitor finds hardest,
  as in the paper) are rolled out in the simulator pool. Mean and sample std over seeds. The
  paper's run is 1,000 pairs x 10 seeds (``--set table1.seeds=10``); ``--extend`` with
  ``--set table1.first_seed=K`` adds seeds to an earlier run of the same network and sampling.

Rates are percent of all points: TSR, TFR, FSR, FFR, and F1 (success positive).
:func:`evaluate` returns the table (and the manifest metrics it implies); :func:`save` and the
command write them.

    python -m salt_ros.evaluation.table1 --config params/<task>_offline.yaml [--extend]
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.batching import batched_forward
from salt_ros.core.metrics import calibrate_threshold, value_confusion
from salt_ros.core.model_store import load_model, read_manifest, sha256_of, update_metrics
from salt_ros.core.outcome import Outcome
from salt_ros.core.seeds import block
from salt_ros.envs import env_of_model
from salt_ros.envs.base import Environment
from salt_ros.envs.tabletop_spec import OBJECT_IDS, TabletopTask
from salt_ros.learning.trajectories import ValidationSet
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.tasks import get_task

GRID_SHAPE = (50, 50, 20, 20)
#: The paper's Table I rows (SALT), by protocol.
PAPER = {
    "dense_grid": {"tsr": 55.51, "tfr": 39.48, "fsr": 1.28, "ffr": 3.72, "f1": 0.96},
    "near_boundary": {"tsr": 59.98, "tfr": 14.55, "fsr": 12.64, "ffr": 12.83, "f1": 0.82},
}
RATES = ("tsr", "tfr", "fsr", "ffr", "f1")


# ------------------------------------------------------------------ dense grid (navigation)


def dense_grid(env: Environment, shape: tuple[int, ...] = GRID_SHAPE) -> torch.Tensor:
    """The evaluation grid as augmented states, ``shape`` points per axis of the environment.

    Navigation's axes are (x, y, phi, g_y); a plugin environment names its own.
    """
    return env.evaluation_grid(tuple(shape))


def ground_truth(
    env: Environment,
    policy,
    aug: torch.Tensor,
    cache: Path | None = None,
    policy_sha: str = "",
    progress: bool = True,
) -> tuple[torch.Tensor, dict]:
    """Rollout success for every grid point, cached on disk keyed by the policy's sha256."""
    if cache is not None and cache.is_file():
        with np.load(cache) as d:
            if str(d["policy_sha256"]) == policy_sha and d["success"].shape[0] == aug.shape[0]:
                return torch.as_tensor(d["success"]), json.loads(str(d["info"]))
    t0 = time.perf_counter()
    s, g = env.split(aug)
    out = rollout_outcomes(env, policy, s, g, progress=progress)
    info = {
        "seconds": round(time.perf_counter() - t0, 2),
        "points": int(aug.shape[0]),
        "policy_rows": out.policy_rows,
        "success_pct": 100.0 * float(out.success.float().mean()),
        "failed_pct": 100.0 * float((out.outcome == Outcome.FAILED).float().mean()),
        "timeout_pct": 100.0 * float((out.outcome == Outcome.TIMED_OUT).float().mean()),
    }
    if cache is not None:  # a cache of ground truth, not a result: kept beside the artifacts
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            cache,
            success=out.success.numpy(),
            policy_sha256=np.array(policy_sha),
            info=np.array(json.dumps(info)),
        )
    return out.success, info


def dense_grid_table(cfg: dict, progress: bool = True) -> dict:
    """The navigation protocol for every value model in the model folder."""
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    models = Path(cfg["paths"]["models"])
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    shape = tuple(cfg.get("eval", {}).get("grid", GRID_SHAPE))
    aug = dense_grid(env, shape)
    cache = Path(cfg["paths"]["artifacts"]) / "dense_grid_truth.npz"
    truth, gt_info = ground_truth(
        env, policy, aug, cache, sha256_of(models / "policy.pt"), progress
    )
    rows, manifest = {}, {}
    for path in sorted(models.glob("value*.pt")):
        net, entry = load_model(models, path.name, kind="value", env_description=env.describe())
        shipped = bool(net.structured)
        # The shipped setting first; then the same weights with the bound projection toggled,
        # an inference-only ablation (see ValueNet).
        for projected in (shipped, not shipped):
            net.structured = projected
            t0 = time.perf_counter()
            v = batched_forward(net, aug)
            conf = value_confusion(v, truth).as_dict()
            conf["value_seconds"] = round(time.perf_counter() - t0, 2)
            conf["solver"] = entry["config"].get("solver", "?")
            conf["projection"] = projected
            conf["shipped"] = projected == shipped
            key = (
                path.name
                if projected == shipped
                else f"{path.name} (projection {'on' if projected else 'off'})"
            )
            rows[key] = conf
            if projected == shipped:
                manifest[path.name] = {"table1_dense_grid": conf}
        net.structured = shipped
    # A conservative operating point: the threshold that holds FSR <= max_fsr on held-out
    # uniform points (never the grid itself), then applied unchanged to the grid.
    max_fsr = float(cfg.get("eval", {}).get("calibrate_fsr_pct", 0.5))
    vcfg = cfg.get("value", {})
    val = ValidationSet.make(
        env, policy, int(vcfg.get("validation", 20000)), int(vcfg.get("seed", 0))
    )
    net, entry = load_model(models, "value.pt", kind="value", env_description=env.describe())
    tau = calibrate_threshold(batched_forward(net, val.aug), val.success, max_fsr)
    conf = value_confusion(batched_forward(net, aug) - tau, truth).as_dict()
    conf.update(solver=entry["config"].get("solver", "?"), projection=bool(net.structured))
    conf.update(shipped=False, threshold=tau, threshold_for_fsr_pct=max_fsr)
    rows[f"value.pt (V <= {tau:.4f})"] = conf
    manifest.setdefault("value.pt", {})["calibrated_threshold"] = {
        "fsr_pct_target": max_fsr,
        "threshold": tau,
        "grid": conf,
    }
    return {
        "protocol": "dense_grid",
        "ground_truth": gt_info,
        "grid": list(shape),
        "rows": rows,
        "paper": PAPER["dense_grid"],
        "manifest": manifest,
    }


# ------------------------------------------------------------- near boundary (manipulation)


def near_boundary_starts(sim, value, n_candidates: int, n_pairs: int, seed: int, env=None):
    """Seeds and goals of the ``n_pairs`` starts with the smallest |V| among the candidates.

    ``env`` is the value's environment (default the paper's 20D state); one whose state adds the
    arm's joints gets them from the simulator at each candidate start.
    """
    env = env or TabletopTask()
    joints = env.state_space.dim > 30
    gen = torch.Generator().manual_seed(seed)
    seeds = [block("table1").at(seed, i) for i in range(n_candidates)]
    goals = torch.randint(0, len(OBJECT_IDS), (n_candidates,), generator=gen)
    scenes = []
    for s in tqdm(seeds, desc=f"candidate starts (seed {seed})", leave=False):
        scene = sim.reset(s)
        if joints:
            scene = np.concatenate([scene, sim.joints()])
        scenes.append(torch.as_tensor(scene, dtype=torch.float32))
    x = env.augment(torch.stack(scenes), goals.float().unsqueeze(1))
    with torch.no_grad():
        v = value(x)
    keep = torch.argsort(v.abs())[:n_pairs]
    return [seeds[i] for i in keep.tolist()], goals[keep].tolist(), v[keep]


def near_boundary_table(cfg: dict, progress: bool = True) -> dict:
    """The manipulation protocol for ``table1.value_file``, every configured seed."""
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.rollouts.kinds import POOL
    from salt_ros.rollouts.pool import EpisodeTask, PolicySpec

    env = get_task(cfg["env"]["name"]).make_env()
    folder = Path(cfg["paths"]["models"])
    t = cfg["table1"]
    name = t.get("value_file", "value.pt")
    entry0 = read_manifest(folder)["models"].get(name, {})
    venv = env_of_model(entry0, read_manifest(folder)["env"]) if entry0 else env
    value, entry = load_model(folder, name, kind="value", env_description=venv.describe())
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    rows = []
    with POOL.open(cfg) as pool:
        spec = PolicySpec.of_module(policy, "table1")
        first = int(t.get("first_seed", 0))
        for seed in range(first, first + int(t["seeds"])):
            seeds, goals, v = near_boundary_starts(
                sim, value, int(t["candidates"]), int(t["pairs"]), seed, venv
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
    return with_aggregate(
        {
            "protocol": "near_boundary",
            "value_file": name,
            "seeds": rows,
            "config": t,
            "paper": PAPER["near_boundary"],
        }
    )


def with_aggregate(result: dict) -> dict:
    """A near-boundary table with its aggregate and manifest metrics (re)computed."""
    result["aggregate"] = aggregate(result["seeds"])
    result["manifest"] = {
        result["value_file"]: {"table1": result["aggregate"], "table1_seeds": result["seeds"]}
    }
    return result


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


# ------------------------------------------------------------------------ both protocols

PROTOCOLS = {"dense_grid": dense_grid_table, "near_boundary": near_boundary_table}


def evaluate(cfg: dict, progress: bool = True) -> dict:
    """Table I of the config's task, by the task's protocol; nothing is written."""
    return PROTOCOLS[get_task(cfg["env"]["name"]).table1](cfg, progress)


def save(result: dict, cfg: dict, extend: bool = False, tag: str = "") -> Path:
    """Write ``table1<tag>.json`` to the artifacts and the metrics to the manifest.

    With ``extend`` (near-boundary only) the seeds of an earlier run of the same network and
    sampling are kept beside the new ones.
    """
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    out = art / f"table1{tag}.json"
    if extend and result["protocol"] == "near_boundary" and out.is_file():
        result["seeds"] = merge(json.loads(out.read_text())["seeds"], result["seeds"])
        with_aggregate(result)
    out.write_text(json.dumps(result, indent=2))
    for name, metrics in result["manifest"].items():
        update_metrics(Path(cfg["paths"]["models"]), name, metrics)
    return out


def format_table(result: dict) -> str:
    """Markdown table of the rows beside the paper's figures, for either protocol."""
    p = result["paper"]
    paper = f"{p['tsr']:.2f} | {p['tfr']:.2f} | {p['fsr']:.2f} | {p['ffr']:.2f} | {p['f1']:.2f}"
    if result["protocol"] == "near_boundary":
        lines = [
            "| run | pairs | TSR % | TFR % | FSR % | FFR % | F1 |",
            "|---|---|---|---|---|---|---|",
            f"| paper (SALT), 10 seeds | 1000 | {paper} |",
        ]
        for r in result["seeds"]:
            cells = " | ".join(f"{r[k]:.2f}" if k != "f1" else f"{r[k]:.3f}" for k in RATES)
            run = f"`{result['value_file']}`, seed {r['seed']}"
            lines.append(f"| {run} | {r['pairs']} | {cells} |")
        a = result["aggregate"]
        cells = " | ".join(
            f"{a[k]['mean']:.3f} +- {a[k]['std']:.3f}"
            if k == "f1"
            else f"{a[k]['mean']:.2f} +- {a[k]['std']:.2f}"
            for k in RATES
        )
        lines.append(f"| mean +- std over {a['seeds']} seed(s) | | {cells} |")
        return "\n".join(lines)
    lines = [
        "| value model | solver | bound projection | TSR % | TFR % | FSR % | FFR % | F1 |",
        "|---|---|---|---|---|---|---|---|",
        f"| paper (SALT) | rarl | no | {paper} |",
    ]
    for name, r in result["rows"].items():
        if r.get("shipped", True):
            label = f"`{name}`"
        elif "threshold" in r:
            label = (
                f"{name.split()[0]}, V <= {r['threshold']:.4f} (held-out FSR "
                f"<= {r['threshold_for_fsr_pct']} %)"
            )
        else:
            label = f"{name.split()[0]} (ablation)"
        proj = "yes" if r.get("projection") else "no"
        lines.append(
            f"| {label} | {r['solver']} | {proj} | {r['tsr']:.2f} | {r['tfr']:.2f} "
            f"| {r['fsr']:.2f} | {r['ffr']:.2f} | {r['f1']:.4f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: compute Table I of the config's task, write it and print it."""
    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.add_argument(
        "--extend",
        action="store_true",
        help="near-boundary: add these seeds to the earlier run's (same network and sampling)",
    )
    ap.add_argument(
        "--deployment",
        action="store_true",
        help="near-boundary: the deployment distribution and its value_file (config section)",
    )
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    if args.deployment:
        cfg = deployment_config(cfg)
        cfg["table1"]["value_file"] = cfg["value_file"]
    result = evaluate(cfg)
    if args.deployment:
        result["distribution"] = {"sim": cfg["sim"]}
    path = save(result, cfg, extend=args.extend, tag="_deploy" if args.deployment else "")
    print(format_table(result))
    if "ground_truth" in result:
        print(f"ground truth: {result['ground_truth']}")
    print(f"written to {path} and the manifest")


if __name__ == "__main__":
    main()
