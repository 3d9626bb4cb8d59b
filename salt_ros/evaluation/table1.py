"""Table I, navigation row: value sign against rollout ground truth on the dense grid.

The grid is 50 x 50 x 20 x 20 over x, y in [-5, 5] (ends included), phi in [0, 2 pi) (end
excluded) and g_y in [-3, 3] (ends included): 1,000,000 (s, g) points. The BC policy is rolled
out 400 steps from every point (batched, finished rollouts dropped), and each value network's
sign V <= 0 is compared with the outcome.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from salt_ros.core.batching import batched_forward
from salt_ros.core.metrics import calibrate_threshold, value_confusion
from salt_ros.core.model_store import load_model, sha256_of, update_metrics
from salt_ros.core.outcome import Outcome
from salt_ros.envs.base import Environment
from salt_ros.learning.trajectories import ValidationSet
from salt_ros.rollouts.batched import rollout_outcomes

GRID_SHAPE = (50, 50, 20, 20)
PAPER = {"tsr": 55.51, "tfr": 39.48, "fsr": 1.28, "ffr": 3.72, "f1": 0.96}


def dense_grid(env: Environment, shape: tuple[int, int, int, int] = GRID_SHAPE) -> torch.Tensor:
    """The evaluation grid as augmented states [prod(shape), 4] (x, y, phi, g_y)."""
    w = env.params.world_half
    nx, ny, nphi, ng = shape
    xs = torch.linspace(-w, w, nx)
    ys = torch.linspace(-w, w, ny)
    phis = torch.arange(nphi, dtype=torch.float32) * (2 * math.pi / nphi)
    gs = torch.linspace(env.goal_space.low[0], env.goal_space.high[0], ng)
    mesh = torch.meshgrid(xs, ys, phis, gs, indexing="ij")
    return torch.stack([m.reshape(-1) for m in mesh], dim=1)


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
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            cache,
            success=out.success.numpy(),
            policy_sha256=np.array(policy_sha),
            info=np.array(json.dumps(info)),
        )
    return out.success, info


def evaluate(cfg: dict, progress: bool = True) -> dict:
    """Table I for every value model in the model folder; metrics go to the manifest too."""
    from salt_ros.envs import make_env

    env = make_env(cfg["env"])
    models = Path(cfg["paths"]["models"])
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    shape = tuple(cfg.get("eval", {}).get("grid", GRID_SHAPE))
    aug = dense_grid(env, shape)
    cache = Path(cfg["paths"]["artifacts"]) / "dense_grid_truth.npz"
    truth, gt_info = ground_truth(
        env, policy, aug, cache, sha256_of(models / "policy.pt"), progress
    )
    rows = {}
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
                update_metrics(models, path.name, {"table1_dense_grid": conf})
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
    update_metrics(
        models,
        "value.pt",
        {"calibrated_threshold": {"fsr_pct_target": max_fsr, "threshold": tau, "grid": conf}},
    )
    result = {"ground_truth": gt_info, "grid": list(shape), "rows": rows, "paper": PAPER}
    out = Path(cfg["paths"]["artifacts"]) / "table1.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    return result


def format_table(result: dict) -> str:
    """Markdown table of the rows beside the paper's figures."""
    lines = [
        "| value model | solver | bound projection | TSR % | TFR % | FSR % | FFR % | F1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    p = result["paper"]
    lines.append(
        f"| paper (SALT) | rarl | no | {p['tsr']:.2f} | {p['tfr']:.2f} | {p['fsr']:.2f} "
        f"| {p['ffr']:.2f} | {p['f1']:.2f} |"
    )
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
    """Command line: compute Table I on the dense grid and print it."""
    from salt_ros.core.config import load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    result = evaluate(load_stage_config(args))
    print(format_table(result))
    print(f"ground truth: {result['ground_truth']}")


if __name__ == "__main__":
    main()
