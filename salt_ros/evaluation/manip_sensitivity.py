"""How much of the tabletop's outcome any value can predict: the start-sensitivity probe.

The value study (:mod:`salt_ros.evaluation.manip_study`) finds that every learner it tries
(the value, RewardSum, and a gradient-boosted classifier on the start state) stops near the
same held-out F1. This probe asks whether the outcome itself allows more. From
``sensitivity.starts`` fresh deployment starts (seeds ``sensitivity.seed_base + k``, goal
``k % 3``), the arm's 7 joint angles are moved by a random direction of norm ``eps`` rad for each
``eps`` of ``sensitivity.scales`` (``sensitivity.draws`` directions each; the end effector moves
by millimetres), and each start is run with the shipped policy: nominal posture and every
perturbed one. A value sees these as (nearly) the same 20D state, so the share of perturbed
episodes whose success differs from the nominal one is outcome noise that no function of the
start state can remove.

From the outcomes at the scales up to ``sensitivity.ceiling_scale`` (the nominal episode
included), each start gets an estimate p of its local success probability; a monitor that knew p
exactly and approved where p >= 1/2 would score the **ceiling** F1 (expected counts, success
positive, as Table I). The estimate is rough (a handful of episodes per start) and the ceiling
is printed as such.

    python -m salt_ros.evaluation.manip_sensitivity --config params/manip_offline.yaml

writes ``docs/manip/sensitivity.md``, ``.json`` and ``.png``; episodes are cached per chunk of
starts in ``artifacts/manip/sensitivity_<key>/`` (a stopped run resumes).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import torch

from salt_ros.core.metrics import wilson
from salt_ros.core.outcome import Outcome
from salt_ros.envs.tabletop_spec import OBJECT_IDS as OBJECT_NAMES


def directions(seed: int, scales: list[float], draws: int) -> list[tuple[float, np.ndarray]]:
    """(eps, dq) for each scale and draw: dq a random unit direction in joint space times eps."""
    rng = np.random.default_rng(seed)
    out = []
    for eps in scales:
        for _ in range(draws):
            u = rng.standard_normal(7)
            out.append((float(eps), float(eps) * u / np.linalg.norm(u)))
    return out


def ceiling_f1(p: np.ndarray) -> float:
    """Expected F1 (success positive) of approving where the success probability p >= 1/2."""
    pred = p >= 0.5
    tp, fp, fn = p[pred].sum(), (1 - p[pred]).sum(), p[~pred].sum()
    return float(2 * tp / (2 * tp + fp + fn)) if tp + fp + fn > 0 else math.nan


def summarise(starts: list[dict], scales: list[float], ceiling_scale: float) -> dict:
    """Flip rates per scale, the state gaps, and the ceiling F1 (see the module doc)."""
    per_scale = []
    for eps in scales:
        flips = n = 0
        gaps = []
        for s in starts:
            nominal = s["outcomes"][0] == Outcome.REACHED
            for (e, _), o, gap in zip(s["perturbed"], s["outcomes"][1:], s["gaps"], strict=True):
                if e == eps:
                    n += 1
                    flips += int((o == Outcome.REACHED) != nominal)
                    gaps.append(gap)
        lo, hi = wilson(flips, n)
        per_scale.append(
            {
                "eps": eps,
                "episodes": n,
                "flipped": flips,
                "share": flips / n if n else math.nan,
                "ci": [lo, hi],
                "state_gap_median": float(np.median(gaps)) if gaps else math.nan,
                "state_gap_max": float(np.max(gaps)) if gaps else math.nan,
            }
        )
    p = []
    for s in starts:
        ok = [s["outcomes"][0] == Outcome.REACHED] + [
            o == Outcome.REACHED
            for (e, _), o in zip(s["perturbed"], s["outcomes"][1:], strict=True)
            if e <= ceiling_scale
        ]
        p.append(sum(ok) / len(ok))
    p = np.array(p)
    nominal = np.array([s["outcomes"][0] == Outcome.REACHED for s in starts], dtype=float)
    return {
        "starts": len(starts),
        "nominal_success": float(nominal.mean()),
        "per_scale": per_scale,
        "ceiling_scale": ceiling_scale,
        "mixed_starts": int(((p > 0) & (p < 1)).sum()),
        "ceiling_f1": ceiling_f1(p),
        "never_flag_f1": float(2 * nominal.mean() / (1 + nominal.mean())),
        "replicas_per_start": int(
            1 + sum(1 for e, _ in starts[0]["perturbed"] if e <= ceiling_scale)
        )
        if starts
        else 0,
    }


def run(cfg: dict, progress: bool = True) -> dict:
    """The probe's episodes (from the cache where run before) and their summary."""
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask
    from salt_ros.rollouts.kinds import POOL
    from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, run_episode

    sc = cfg["sensitivity"]
    scales, draws = [float(e) for e in sc["scales"]], int(sc["draws"])
    n, base, size = int(sc["starts"]), int(sc["seed_base"]), int(sc.get("chunk", 10))
    horizon = int(cfg["sim"]["horizon"])
    env = TabletopTask()
    policy, info = load_model(cfg["paths"]["models"], "policy.pt", kind="policy")
    key = hashlib.sha256(
        json.dumps(
            {
                "sim": cfg["sim"],
                "policy": info["sha256"],
                "scales": scales,
                "draws": draws,
                "seed_base": base,
                "chunk": size,
                "horizon": horizon,
            },
            sort_keys=True,
            default=str,
        ).encode()
    ).hexdigest()[:16]
    folder = Path(cfg["paths"]["artifacts"]) / f"sensitivity_{key}"
    folder.mkdir(parents=True, exist_ok=True)
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    starts, tasks = [], []
    for k in range(n):
        seed, goal = base + k, k % 3
        s0 = np.asarray(sim.reset(seed), dtype=np.float32)
        q0 = sim.joints()[:7]
        x0 = env.augment(torch.tensor(s0)[None], torch.tensor([[float(goal)]]))
        pert, gaps, qs = [], [], [q0]
        for eps, dq in directions(seed, scales, draws):
            s = np.asarray(sim.set_arm(q0 + dq), dtype=np.float32)
            x = env.augment(torch.tensor(s)[None], torch.tensor([[float(goal)]]))
            pert.append((eps, dq.tolist()))
            gaps.append(float((x - x0).abs().max()))
            qs.append(q0 + dq)
        starts.append({"seed": seed, "goal": goal, "perturbed": pert, "gaps": gaps})
        tasks.append([EpisodeTask(seed, goal, horizon, arm=tuple(map(float, q))) for q in qs])
    workers = int(sc.get("workers", cfg.get("workers", 2)))
    spec = PolicySpec.of_module(policy, info["sha256"])
    chunks = [range(c, min(c + size, n)) for c in range(0, n, size)]
    todo = []
    for c, idx in enumerate(chunks):
        path = folder / f"chunk_{c:03d}.json"
        saved = json.loads(path.read_text()) if path.is_file() else {}
        if saved.get("seeds") == [starts[i]["seed"] for i in idx]:
            for i, o in zip(idx, saved["outcomes"], strict=True):
                starts[i]["outcomes"] = o
        else:
            todo.append(c)
    if todo:
        print(
            f"sensitivity probe {folder}: {len(chunks) - len(todo)} of {len(chunks)} chunks "
            "cached",
            flush=True,
        )
    pool = POOL.open(cfg, workers) if todo and workers > 0 else None

    def act(x: torch.Tensor):
        with torch.inference_mode():
            return policy(x.unsqueeze(0))[0].numpy()

    try:
        for c in todo:
            flat = [t for i in chunks[c] for t in tasks[i]]
            if pool is not None:
                res = pool.run(
                    flat, spec, progress, desc=f"sensitivity chunk {c + 1}/{len(chunks)}"
                )
            else:
                res = [run_episode(sim, act, t, env) for t in flat]
            out, j = [], 0
            for i in chunks[c]:
                m = len(tasks[i])
                starts[i]["outcomes"] = [int(r.outcome) for r in res[j : j + m]]
                out.append(starts[i]["outcomes"])
                j += m
            tmp = folder / f".chunk_{c:03d}.json.tmp"
            tmp.write_text(
                json.dumps({"seeds": [starts[i]["seed"] for i in chunks[c]], "outcomes": out})
            )
            tmp.replace(folder / f"chunk_{c:03d}.json")  # atomic: a half chunk is never read
    finally:
        if pool is not None:
            pool.close()
        sim.close()
    result = summarise(starts, scales, float(sc["ceiling_scale"]))
    result["episodes"] = sum(len(t) for t in tasks)
    result["settings"] = {k: sc[k] for k in sorted(sc)}
    result["per_start"] = [
        {"seed": s["seed"], "goal": s["goal"], "outcomes": s["outcomes"], "gaps": s["gaps"]}
        for s in starts
    ]
    return result


def training_spacing(cfg: dict) -> dict | None:
    """How densely the value study's training starts cover the start space, per goal object.

    The distance from each training start (the store's training block) to the nearest other
    one with the same goal, over the end effector's and the goal object's positions (m; the
    orientations left out, so the true spacing is wider). None if the store is not recorded.
    """
    from salt_ros.core.model_store import read_manifest
    from salt_ros.evaluation.manip_study import study_data
    from salt_ros.rollouts.episode_store import store_of

    sha = read_manifest(cfg["paths"]["models"])["models"]["policy.pt"]["sha256"]
    episodes = store_of(cfg, sha).recorded_prefix(int(cfg["episodes"]["count"]))
    train = study_data(cfg, episodes).split["train"]
    if len(train) < 30:
        return None
    out = {"training_episodes": len(train), "per_goal": []}
    for g in range(3):
        starts = [episodes[i].scenes[0] for i in train if episodes[i].goal == g]
        x = torch.tensor(
            np.stack([np.concatenate([s[:3], s[9 + 7 * g : 12 + 7 * g]]) for s in starts])
        ).double()
        d = torch.cdist(x, x)
        d.fill_diagonal_(math.inf)
        nn = d.min(dim=1).values
        q = torch.quantile(nn, torch.tensor([0.1, 0.5, 0.9], dtype=nn.dtype)).tolist()
        out["per_goal"].append({"goal": g, "starts": len(starts), "nn_p10_p50_p90": q})
    return out


def plot(result: dict, path: Path) -> None:
    """Share of perturbed episodes whose success differs from the nominal one, per scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["per_scale"]
    x = [r["state_gap_median"] * 1000 for r in rows]
    y = [100 * r["share"] for r in rows]
    lo = [100 * (r["share"] - r["ci"][0]) for r in rows]
    hi = [100 * (r["ci"][1] - r["share"]) for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3)
    for r, xi, yi in zip(rows, x, y, strict=True):
        ax.annotate(f"{r['eps']:g} rad", (xi, yi), textcoords="offset points", xytext=(5, 5))
    ax.set_xscale("log")
    ax.set_xlabel("median change of the 20D state (mm)")
    ax.set_ylabel("success differs from nominal (%)")
    ax.set_title(f"{result['starts']} deployment starts, arm perturbed")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(cfg: dict, result: dict, out: Path) -> None:
    """``sensitivity.md``, ``.json`` and ``.png`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "sensitivity.json").write_text(json.dumps(result, indent=1))
    plot(result, out / "sensitivity.png")
    sc = result["settings"]
    lines = [
        "# How much of the tabletop's outcome a value can predict (start-sensitivity probe)",
        "",
        "Written by `python -m salt_ros.evaluation.manip_sensitivity --config "
        "params/manip_offline.yaml` (`salt_ros/evaluation/manip_sensitivity.py`); numbers in "
        "`sensitivity.json`, plot `sensitivity.png`.",
        "",
        f"{result['starts']} fresh deployment starts (seeds {sc['seed_base']:,} + k, goal k % 3, "
        "the deployment `sim`: objects +-4 cm, joints with 0.25 rad of noise), each run with the "
        f"shipped policy at its nominal posture and with the arm's 7 joint angles moved by "
        f"{sc['draws']} random directions of norm eps per scale; {result['episodes']:,} episodes. "
        "The perturbed starts are, for any value, (almost) the same 20D state: the change is "
        "the largest change of any of the value's inputs.",
        "",
        "| eps (rad) | median / max 20D change (mm) | perturbed episodes | success differs "
        "from nominal | 95 % CI |",
        "|---|---|---|---|---|",
    ]
    for r in result["per_scale"]:
        lines.append(
            f"| {r['eps']:g} | {1000 * r['state_gap_median']:.1f} / "
            f"{1000 * r['state_gap_max']:.1f} | {r['episodes']} | {r['flipped']} "
            f"({100 * r['share']:.1f} %) | {100 * r['ci'][0]:.1f}-{100 * r['ci'][1]:.1f} % |"
        )
    lines += [
        "",
        f"- Nominal success: {100 * result['nominal_success']:.1f} % of the starts; never flag "
        f"scores F1 {result['never_flag_f1']:.3f} on them.",
        f"- Starts with mixed outcomes over the nominal and the perturbations up to "
        f"{result['ceiling_scale']:g} rad ({result['replicas_per_start']} episodes each): "
        f"{result['mixed_starts']} of {result['starts']}.",
        f"- **Rough ceiling**: a monitor that knew each start's local success rate (estimated "
        f"from those {result['replicas_per_start']} episodes) and approved where it is at least "
        f"1/2 would score F1 {result['ceiling_f1']:.3f} in expectation. With so few episodes per "
        "start the estimate is noisy: a start whose replicas all agree by chance counts as "
        "certain, which raises the ceiling, and a start seen mixed once counts as uncertain.",
        "",
        "What this does and does not show: it measures how the outcome of the closed loop (the "
        "BC policy in the simulator) changes under perturbations of the arm only (object poses "
        "untouched). Where millimetre changes leave every outcome as it was, the outcome is a "
        "function of the start that a value could learn; where centimetre changes flip some, "
        "a value has to see starts that close together to learn where.",
    ]
    sp = result.get("training_spacing")
    if sp:
        rows = ", ".join(
            f"{OBJECT_NAMES[r['goal']]} {1000 * r['nn_p10_p50_p90'][1]:.0f} mm "
            f"(10-90 %: {1000 * r['nn_p10_p50_p90'][0]:.0f}-{1000 * r['nn_p10_p50_p90'][2]:.0f})"
            for r in sp["per_goal"]
        )
        lines += [
            "",
            f"How densely the value study's {sp['training_episodes']:,} training starts cover "
            "the start space: the median distance from a start to the nearest other one with "
            f"the same goal, over the end effector's and the object's positions only: {rows}.",
        ]
    (out / "sensitivity.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> None:
    """Command line: run (or resume) the probe and write its report."""
    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    cfg = deployment_config(load_stage_config(args))
    result = run(cfg)
    result["training_spacing"] = training_spacing(cfg)
    write_report(cfg, result, Path(cfg["paths"]["report"]))
    print({k: v for k, v in result.items() if k not in ("per_start", "settings")})


if __name__ == "__main__":
    main()
