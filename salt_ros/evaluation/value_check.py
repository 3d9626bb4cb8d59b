"""The value check: value files side by side on fresh uniform pairs, with rollout truth.

For a batched task (navigation): ``pairs`` uniform (state, goal) pairs per seed, drawn from the
``value_check`` seed block (no training run, validation set or calibration draws from it, so
no value was trained or chosen on them), each rolled out by the task's policy. Per value file:
Table I's rates (F1 = TSR / (TSR + (FSR + FFR) / 2), FSR the share of all pairs predicted safe
that fail), and the error near the zero level: among the pairs with |V| < ``band``, the share
whose sign is wrong, and the share predicted safe that fail. How the reference relates to the
training data: the rollouts are of the same policy and simulator the values were trained on,
from starts that none of them saw.

    python -m salt_ros.evaluation.value_check --values value.pt value_rarl.pt

writes ``value_check.md`` and ``value_check.json`` into the task's report folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from salt_ros.core.config import load_config
from salt_ros.core.metrics import value_confusion
from salt_ros.core.model_store import load_model
from salt_ros.core.seeds import block
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.tasks import get_task


def check(cfg: dict, files: list[str], pairs: int, seeds: int, band: float) -> dict:
    """Every value file's rates on the same fresh pairs, per seed and pooled."""
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    models = Path(cfg["paths"]["models"])
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    monitors = {f: LearnedValueMonitor.from_folder(env, models, f) for f in files}
    values = {f: [] for f in files}
    success = []
    for k in range(seeds):
        gen = torch.Generator().manual_seed(block("value_check").at(0, k))
        s, g = env.sample_states(pairs, gen), env.sample_goals(pairs, gen)
        success.append(rollout_outcomes(env, policy, s, g).success)
        for f, m in monitors.items():
            with torch.no_grad():
                values[f].append(m.values(s, g))
    ok = torch.cat(success)
    rows = {}
    for f in files:
        v = torch.cat(values[f])
        c = value_confusion(v, ok)
        near = v.abs() < band
        safe_near = near & (v <= 0)
        rows[f] = {
            **c.as_dict(),
            "f1": c.f1,
            "near_pairs": int(near.sum()),
            "near_sign_error": float(((v <= 0) != ok)[near].float().mean()) if near.any() else 0.0,
            "near_false_safe": float((~ok)[safe_near].float().mean()) if safe_near.any() else 0.0,
        }
    return {
        "env": env.name,
        "pairs": pairs * seeds,
        "seeds": seeds,
        "band": band,
        "succeed_pct": 100.0 * float(ok.float().mean()),
        "rows": rows,
    }


def format_table(result: dict) -> str:
    """The Markdown table."""
    b = result["band"]
    lines = [
        f"| value file | TSR % | TFR % | FSR % | FFR % | F1 | pairs with abs(V) < {b} | "
        "their sign wrong | of them predicted safe, failing |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for f, r in result["rows"].items():
        lines.append(
            f"| `{f}` | {r['tsr']:.2f} | {r['tfr']:.2f} | {r['fsr']:.2f} | {r['ffr']:.2f} | "
            f"{r['f1']:.4f} | {r['near_pairs']} | {100 * r['near_sign_error']:.1f} % | "
            f"{100 * r['near_false_safe']:.1f} % |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="params/nav_offline.yaml")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE")
    ap.add_argument("--values", nargs="+", default=["value.pt"])
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--band", type=float, default=0.05)
    args = ap.parse_args(argv)
    cfg = load_config(args.config, args.set)
    result = check(cfg, args.values, args.pairs, args.seeds, args.band)
    out = Path(cfg["paths"]["report"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "value_check.json").write_text(json.dumps(result, indent=2) + "\n")
    text = (
        f"# Value check ({result['env']})\n\n{result['pairs']:,} fresh uniform pairs "
        f"({result['seeds']} seeds of the `value_check` block), {result['succeed_pct']:.2f} % "
        "of them succeed under the policy.\n\n" + format_table(result) + "\n"
    )
    (out / "value_check.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
