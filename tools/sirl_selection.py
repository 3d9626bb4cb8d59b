"""How the SIRL encoder's settings were chosen: held-out triplet accuracy of four variants.

Trains every variant (feature gate on or off; margin 0.1 with weight decay 1e-4, or margin 1.0
with weight decay 1e-3) on the configured seeds and triplet budget, and writes
docs/similarity/sirl_selection.md. The choice is made on the held-out triplets only; the Fig. 5
scores are listed for information, not used to choose.

    .venv/bin/python tools/sirl_selection.py [--config params/kitchen_similarity.yaml]
"""

import argparse
import statistics
from dataclasses import replace
from pathlib import Path

import torch
import yaml
from tqdm import tqdm

from salt_ros.evaluation.similarity import experiment_queries, score
from salt_ros.learning.sirl import SirlConfig, train_sirl
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.similarity.sirl import SirlSimilarity

VARIANTS = [
    ("plain MLP, margin 0.1, wd 1e-4", {"gate": False, "margin": 0.1, "weight_decay": 1e-4}),
    ("gated, margin 0.1, wd 1e-4", {"gate": True, "margin": 0.1, "weight_decay": 1e-4}),
    ("plain MLP, margin 1.0, wd 1e-3", {"gate": False, "margin": 1.0, "weight_decay": 1e-3}),
    ("gated, margin 1.0, wd 1e-3", {"gate": True, "margin": 1.0, "weight_decay": 1e-3}),
]


def main() -> None:
    """Train the variants and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="params/kitchen_similarity.yaml")
    ap.add_argument("--out", default="docs/similarity/sirl_selection.md")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per variant (0..n-1)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = yaml.safe_load(open(args.config))
    catalog = ObjectCatalog.load(cfg.get("catalog"))
    # More seeds than the shipped five: variants differ by less than the seed-to-seed spread.
    base = replace(SirlConfig.from_dict(cfg["sirl"]), seeds=list(range(args.seeds)))
    queries = experiment_queries(catalog)
    rows = []
    jobs = [(name, kw, s) for name, kw in VARIANTS for s in base.seeds]
    results: dict[str, list] = {}
    for name, kw, seed in tqdm(jobs, desc="SIRL variants"):
        enc, rec = train_sirl(catalog, replace(base, **kw), seed, progress=False)
        r = score(SirlSimilarity(catalog, enc), queries, name)
        results.setdefault(name, []).append(
            (rec["held_out_triplet_accuracy"], sum(r.top), statistics.fmean(r.rel))
        )
    for name, _ in VARIANTS:
        acc, top, rel = zip(*results[name], strict=True)
        rows.append(
            (
                name,
                statistics.fmean(acc),
                statistics.pstdev(acc),
                statistics.fmean(top),
                statistics.fmean(rel),
            )
        )
    best = max(rows, key=lambda r: r[1])
    lines = [
        "# SIRL settings: chosen on held-out triplets",
        "",
        f"{len(base.seeds)} seeds each, {base.triplets_per_intent} of 120 triplets shown per "
        "intent; accuracy on the other triplets (the two most alike of three picked as the "
        "simulated human picks them). Regenerate: `.venv/bin/python tools/sirl_selection.py`.",
        "",
        "| variant | held-out triplet accuracy | TopRank (info) | mean RelRank (info) |",
        "|---|---|---|---|",
    ]
    for name, acc, sd, top, rel in rows:
        mark = " (chosen)" if name == best[0] else ""
        lines.append(f"| {name}{mark} | {acc:.3f} ± {sd:.3f} | {top:.1f} | {rel:.3f} |")
    lines += [
        "",
        f"± is the spread over seeds; the standard error of a mean is about "
        f"{max(r[2] for r in rows) / len(base.seeds) ** 0.5:.3f}.",
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
