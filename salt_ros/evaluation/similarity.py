"""The paper's similarity experiment (Fig. 5): rank kitchen objects as a simulated human would.

For each Fig. 5 intent and each of its five initial goals, every measure ranks the other nine
objects; TopRank and RelRank compare that ranking with the simulated human's. SIRL is scored
once per trained seed (mean and spread). The LLM measure runs only when an endpoint is
configured, and is otherwise reported as not run.

Command line (``salt_similarity_report``): writes ``report.md``, ``queries.md`` (the ranking of
every method beside the human's, per query), ``results.json`` and PNGs to ``report.out``.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.model_store import shipped_model_dir
from salt_ros.core.ranking import rel_rank, top_rank
from salt_ros.learning.sirl import SirlConfig, train_sirl
from salt_ros.similarity import SimilarityMeasure, make_measure
from salt_ros.similarity.base import SimilarityConfigError, SimilarityUnavailableError, rank_by
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.similarity.sirl import SirlSimilarity, sirl_filename

METHODS = ("sirl", "cosine", "cosine_no_intent", "llm", "euclidean")
REQUIRED_TOP = 12  # SIRL TopRank of 15 that the issue requires
GOAL_TOP, GOAL_REL = 14, 0.9  # and what it aims for


@dataclass
class Query:
    """One query: an intent, a requested object and the human's ranking of the others."""

    intent: str
    requested: str
    candidates: list[str]
    human: list[str]
    human_distances: torch.Tensor


@dataclass
class MethodResult:
    """Scores of one method (one SIRL seed, or a baseline) over all queries."""

    method: str
    rankings: list[list[str]] = field(default_factory=list)
    top: list[int] = field(default_factory=list)
    rel: list[float] = field(default_factory=list)
    error: str = ""  # why the method did not run
    held_out_triplet_accuracy: float = float("nan")  # SIRL seeds: from their manifest

    def rel_by_intent(self, queries: list[Query]) -> dict[str, float]:
        """Mean RelRank per intent."""
        out: dict[str, list[float]] = {}
        for q, r in zip(queries, self.rel, strict=True):
            out.setdefault(q.intent, []).append(r)
        return {k: statistics.fmean(v) for k, v in out.items()}


def experiment_queries(catalog: ObjectCatalog) -> list[Query]:
    """The 15 queries: per Fig. 5 intent, its initial goals against the nine other objects."""
    out = []
    for text in catalog.experiment_intents:
        human = catalog.human(text)
        for goal in catalog.intent(text).initial_goals:
            cands = [i for i in catalog.ids if i != goal]
            d = human.distances(cands, goal)
            out.append(Query(text, goal, cands, rank_by(d, cands), d))
    return out


def score(measure: SimilarityMeasure, queries: list[Query], label: str) -> MethodResult:
    """Rank every query with a measure; a measure that cannot answer is recorded, not faked."""
    res = MethodResult(label)
    for q in queries:
        try:
            d = measure.distances(q.candidates, q.requested, q.intent)
        except SimilarityUnavailableError as exc:
            return MethodResult(label, error=str(exc))
        res.rankings.append(rank_by(d, q.candidates))
        res.top.append(top_rank(d, q.human_distances))
        res.rel.append(rel_rank(d, q.human_distances))
    return res


def llm_options(cfg: dict) -> dict:
    """The llm section as LLMSimilarity keywords (an unset url falls back to $SALT_LLM_URL)."""
    return {k: v for k, v in (cfg.get("llm") or {}).items() if v is not None}


def run_methods(cfg: dict, catalog: ObjectCatalog, queries: list[Query], sirl_dir: Path):
    """Baselines and every shipped SIRL seed: a list of MethodResult."""
    results = [score(make_measure("euclidean", catalog), queries, "euclidean")]
    cos_path = (cfg.get("cosine") or {}).get("model_path")
    cosine = make_measure("cosine", catalog, cosine_model_path=cos_path)
    results.append(score(cosine, queries, "cosine"))
    # The same embedding of the descriptions alone: does the intent sentence help CosineSim?
    results.append(score(_WithoutIntent(cosine), queries, "cosine_no_intent"))
    try:
        llm = make_measure("llm", catalog, llm=llm_options(cfg))
        results.append(score(llm, queries, "llm"))
    except SimilarityConfigError as exc:
        results.append(MethodResult("llm", error=str(exc)))
    sirl_cfg = SirlConfig.from_dict(cfg["sirl"])
    for seed in sirl_cfg.seeds:
        m = SirlSimilarity.from_file(catalog, sirl_dir / sirl_filename(seed))
        r = score(m, queries, f"sirl/seed{seed}")
        r.held_out_triplet_accuracy = m.entry.get("metrics", {}).get(
            "held_out_triplet_accuracy", float("nan")
        )
        results.append(r)
    return results


class _WithoutIntent(SimilarityMeasure):
    """A measure asked with an empty intent, for the report's ablation."""

    def __init__(self, inner: SimilarityMeasure):
        self.inner = inner

    def distances(self, candidates, requested, intent):
        """The inner measure's distances with no intent."""
        return self.inner.distances(candidates, requested, "")


def budget_sweep(
    catalog: ObjectCatalog, cfg: SirlConfig, queries: list[Query], budgets: list[int]
) -> list[dict]:
    """SIRL trained afresh with fewer or more shown triplets per intent: TopRank and RelRank."""
    rows = []
    jobs = [(b, s) for b in budgets for s in cfg.seeds]
    for b, s in tqdm(jobs, desc="SIRL triplet budget sweep"):
        enc, rec = train_sirl(catalog, replace(cfg, triplets_per_intent=b), s, progress=False)
        r = score(SirlSimilarity(catalog, enc), queries, f"sirl/{b}/seed{s}")
        rows.append(
            {
                "triplets_per_intent": b,
                "seed": s,
                "top": sum(r.top),
                "rel": statistics.fmean(r.rel),
                "held_out_triplet_accuracy": rec["held_out_triplet_accuracy"],
            }
        )
    return rows


def summarise(results: list[MethodResult], queries: list[Query]) -> dict:
    """Per method (SIRL pooled over seeds): TopRank total and RelRank per intent, with spread."""
    intents = list(dict.fromkeys(q.intent for q in queries))
    groups: dict[str, list[MethodResult]] = {}
    for r in results:
        groups.setdefault(r.method.split("/")[0], []).append(r)
    out = {}
    for name, rs in groups.items():
        ran = [r for r in rs if not r.error]
        if not ran:
            out[name] = {"ran": False, "error": rs[0].error}
            continue
        tops = [sum(r.top) for r in ran]
        per = {i: [r.rel_by_intent(queries)[i] for r in ran] for i in intents}
        rel_all = [statistics.fmean(r.rel) for r in ran]
        out[name] = {
            "ran": True,
            "runs": len(ran),
            "top_mean": statistics.fmean(tops),
            "top_min": min(tops),
            "top_max": max(tops),
            "top_std": statistics.pstdev(tops),
            "rel_mean": statistics.fmean(rel_all),
            "rel_std": statistics.pstdev(rel_all),
            "rel_by_intent": {i: statistics.fmean(v) for i, v in per.items()},
            "rel_by_intent_std": {i: statistics.pstdev(v) for i, v in per.items()},
            "rel_by_intent_min": {i: min(v) for i, v in per.items()},
        }
    return out


def checks(summary: dict, intents: list[str]) -> dict:
    """The issue's requirement and goal for SIRL, evaluated on every seed, not just the mean."""
    s, c = summary["sirl"], summary["cosine"]
    required = s["top_min"] >= REQUIRED_TOP and all(
        s["rel_by_intent_min"][i] > c["rel_by_intent"][i] for i in intents
    )
    return {
        "required_met": bool(required),
        "goal_top_met": s["top_mean"] >= GOAL_TOP,
        "goal_rel_met": s["rel_mean"] >= GOAL_REL,
    }


# ---------------------------------------------------------------------- output
def plot_fig5(summary: dict, intents: list[str], path: Path) -> None:
    """Grouped bars of RelRank per intent and method, TopRank totals beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = [m for m in METHODS if summary[m]["ran"]]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), gridspec_kw={"width_ratios": [3, 1]})
    w = 0.8 / len(methods)
    for k, m in enumerate(methods):
        s = summary[m]
        xs = [i + (k - (len(methods) - 1) / 2) * w for i in range(len(intents))]
        ax.bar(
            xs,
            [s["rel_by_intent"][i] for i in intents],
            w,
            yerr=[s["rel_by_intent_std"][i] for i in intents],
            capsize=3,
            label=m,
        )
        ax2.bar([k], [s["top_mean"]], 0.6, yerr=[s["top_std"]], capsize=3)
    ax.set_xticks(range(len(intents)), [i.replace(" at ", "\nat ") for i in intents], fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("RelRank (mean of 5 queries)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("RelRank per intent (SIRL: mean and std over seeds)")
    ax2.set_xticks(range(len(methods)), methods, fontsize=8)
    ax2.set_ylim(0, 15)
    ax2.axhline(REQUIRED_TOP, color="grey", ls="--", lw=0.8)
    ax2.set_ylabel("TopRank (of 15)")
    ax2.set_title("TopRank")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sweep(rows: list[dict], path: Path) -> None:
    """TopRank and RelRank of SIRL against the number of triplets shown per intent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    budgets = sorted({r["triplets_per_intent"] for r in rows})
    fig, ax = plt.subplots(1, 2, figsize=(8, 3.2))
    for a, key, label in ((ax[0], "top", "TopRank (of 15)"), (ax[1], "rel", "mean RelRank")):
        vals = [[r[key] for r in rows if r["triplets_per_intent"] == b] for b in budgets]
        a.errorbar(
            budgets,
            [statistics.fmean(v) for v in vals],
            yerr=[statistics.pstdev(v) for v in vals],
            marker="o",
            capsize=3,
        )
        a.set_xlabel("triplets shown per intent (of 120)")
        a.set_ylabel(label)
    ax[0].axhline(GOAL_TOP, color="grey", ls="--", lw=0.8)
    ax[1].axhline(GOAL_REL, color="grey", ls="--", lw=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(s: dict, key: str) -> str:
    if not s["ran"]:
        return "not run"
    if s["runs"] == 1:
        return f"{s[key + '_mean']:.3g}" if key == "top" else f"{s[key + '_mean']:.3f}"
    return f"{s[key + '_mean']:.3g} ± {s[key + '_std']:.2g}"


def write_report(out: Path, cfg: dict, catalog, queries, results, summary, sweep) -> Path:
    """report.md, queries.md, results.json and the PNGs."""
    out.mkdir(parents=True, exist_ok=True)
    intents = list(dict.fromkeys(q.intent for q in queries))
    plot_fig5(summary, intents, out / "fig5_similarity.png")
    if sweep:
        plot_sweep(sweep, out / "sirl_triplet_budget.png")
    chk = checks(summary, intents)
    sirl_cfg = cfg["sirl"]
    lines = [
        "# Goal similarity on kitchen objects (the paper's Fig. 5)",
        "",
        "Regenerate with `make similarity` (the settings study, the SIRL seeds, then this "
        "report).",
        f"Catalog: `{catalog.path.name}`, {len(catalog.ids)} objects, {len(catalog.features)} "
        f"features; {len(queries)} queries (5 initial goals x {len(intents)} intents, 9 "
        "candidates each). The simulated human ranks by a weighted Euclidean distance over "
        "the features; SIRL learns from its triplet answers.",
        "",
        f"SIRL: {len(sirl_cfg['seeds'])} seeds, {sirl_cfg['triplets_per_intent']} of 120 "
        f"triplets shown per intent, embedding {sirl_cfg['embedding_dim']} of "
        f"{len(catalog.features)} dims.",
        "",
        "![Fig. 5](fig5_similarity.png)",
        "",
        "| method | TopRank (of 15) | mean RelRank | "
        + " | ".join(f"RelRank: {i}" for i in intents)
        + " |",
        "|---" * (3 + len(intents)) + "|",
    ]
    for m in METHODS:
        s = summary[m]
        cells = [_fmt(s, "top"), _fmt(s, "rel")]
        for i in intents:
            if not s["ran"]:
                cells.append("not run")
            elif s["runs"] > 1:
                cells.append(f"{s['rel_by_intent'][i]:.3f} ± {s['rel_by_intent_std'][i]:.2g}")
            else:
                cells.append(f"{s['rel_by_intent'][i]:.3f}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    s = summary["sirl"]
    acc = [r.held_out_triplet_accuracy for r in results if r.method.startswith("sirl/")]
    lines += [
        "",
        f"SIRL TopRank per seed: {s['top_min']} to {s['top_max']} of 15. Accuracy on the "
        f"triplets it was not shown: {statistics.fmean(acc):.3f} ({min(acc):.3f} to "
        f"{max(acc):.3f}). The Fig. 5 queries rank the same ten objects whose triplets "
        "SIRL learned from (as in the paper); the held-out triplets are the generalisation check.",
        "`cosine_no_intent` embeds the descriptions alone: the difference to `cosine` is what "
        "the intent sentence adds.",
        "The paper: SIRL TopRank 12 of 15, CosineSim and LLM 9 of 15.",
        f"- Required (every seed TopRank >= {REQUIRED_TOP}, RelRank above CosineSim on every "
        f"intent): {'met' if chk['required_met'] else 'NOT met'}.",
        f"- Goal TopRank >= {GOAL_TOP} (mean over seeds): "
        f"{'met' if chk['goal_top_met'] else 'NOT met'} ({s['top_mean']:.1f}).",
        f"- Goal mean RelRank >= {GOAL_REL}: {'met' if chk['goal_rel_met'] else 'NOT met'} "
        f"({s['rel_mean']:.3f}).",
    ]
    if not summary["llm"]["ran"]:
        lines += [
            "",
            f"LLM fuzzy matching was not run: {summary['llm']['error']}. The paper's GPT-4o "
            "figures cannot be reproduced offline; point `llm.url` (or `$SALT_LLM_URL`) at an "
            "OpenAI-compatible server to score it.",
        ]
    if sweep:
        lines += [
            "",
            "## SIRL against the number of triplets shown",
            "",
            "![budget](sirl_triplet_budget.png)",
            "",
            "| triplets per intent | TopRank | mean RelRank | held-out triplet accuracy |",
            "|---|---|---|---|",
        ]
        for b in sorted({r["triplets_per_intent"] for r in sweep}):
            rs = [r for r in sweep if r["triplets_per_intent"] == b]
            acc = [r["held_out_triplet_accuracy"] for r in rs]
            acc_s = "none held out" if any(a != a for a in acc) else f"{statistics.fmean(acc):.3f}"
            lines.append(
                f"| {b} | {statistics.fmean(r['top'] for r in rs):.1f} "
                f"({min(r['top'] for r in rs)}-{max(r['top'] for r in rs)}) | "
                f"{statistics.fmean(r['rel'] for r in rs):.3f} | {acc_s} |"
            )
    lines += ["", "Per query: [queries.md](queries.md). Numbers: `results.json`.", ""]
    (out / "report.md").write_text("\n".join(lines))
    (out / "queries.md").write_text(query_view(queries, results))
    data = {
        "summary": summary,
        "checks": chk,
        "config": cfg,
        "sweep": sweep,
        "methods": [asdict(r) for r in results],
        "queries": [
            {"intent": q.intent, "requested": q.requested, "human": q.human} for q in queries
        ],
    }
    (out / "results.json").write_text(json.dumps(data, indent=2) + "\n")
    return out / "report.md"


def query_view(queries: list[Query], results: list[MethodResult]) -> str:
    """Markdown: per query, each method's ranking beside the human's, with its scores."""
    shown = [r for r in results if not r.error and not r.method.startswith("sirl/seed")]
    sirl = [r for r in results if r.method.startswith("sirl/seed") and not r.error]
    if sirl:
        shown.insert(0, sirl[0])  # one seed; the others are in results.json
    lines = [
        "# Rankings per query",
        "",
        "Most similar first. `=` marks the positions where a method agrees with the human.",
        "",
    ]
    for k, q in enumerate(queries):
        lines += [
            f"## {q.intent}: {q.requested}",
            "",
            "| rank | human | " + " | ".join(r.method for r in shown) + " |",
            "|---" * (2 + len(shown)) + "|",
        ]
        for pos in range(len(q.human)):
            cells = []
            for r in shown:
                item = r.rankings[k][pos]
                cells.append(f"= {item}" if item == q.human[pos] else item)
            lines.append(f"| {pos + 1} | {q.human[pos]} | " + " | ".join(cells) + " |")
        lines.append(
            "| TopRank / RelRank | | "
            + " | ".join(f"{r.top[k]} / {r.rel[k]:.3f}" for r in shown)
            + " |"
        )
        lines.append("")
    return "\n".join(lines)


def build_report(cfg: dict, sirl_dir: Path | None = None, sweep_budgets=None) -> Path:
    """Run the experiment and write the report; returns the path of report.md."""
    catalog = ObjectCatalog.load(cfg.get("catalog"))
    queries = experiment_queries(catalog)
    sirl_dir = Path(sirl_dir) if sirl_dir else shipped_model_dir("kitchen")
    results = run_methods(cfg, catalog, queries, sirl_dir)
    summary = summarise(results, queries)
    budgets = sweep_budgets if sweep_budgets is not None else cfg["report"].get("sweep", [])
    sweep = budget_sweep(catalog, SirlConfig.from_dict(cfg["sirl"]), queries, budgets)
    return write_report(Path(cfg["report"]["out"]), cfg, catalog, queries, results, summary, sweep)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the similarity experiment and write its report."""
    from salt_ros.core.config import load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/kitchen_similarity.yaml")
    ap.add_argument("--models", default=None, help="SIRL folder (default: the shipped one)")
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    path = build_report(cfg, args.models)
    print(Path(path).read_text().split("## SIRL against")[0])
    print(f"report written to {path}")


if __name__ == "__main__":
    main()
