"""Fig. 6: do SALT's suggested alternatives align with what people accept? (tabletop).

For each intent of ``fig6.intents`` and each initial (requested) goal of ``fig6.initial_goals``,
seeded start states of the deployment distribution are drawn (``sim.reset(seed)``; initial goal
k uses seeds ``seed_base + 100000 k + i``), the value V(s; g) of every object is evaluated in one
batch, and SALT's discrete rule (``salt_ros.safety.goal_search.enumerate_goals``, as the goal
filter runs it) decides with each similarity measure: APPROVED when V(s; g_h) <= threshold, else
the safe object closest to g_h by the measure (ALTERNATIVE), NO_SAFE_GOAL when none is safe.

Alignment (the paper's): a decision succeeds for an annotator when the request is approved, or
when the proposed alternative is one that annotator accepts (the panel of
:mod:`salt_ros.evaluation.annotators`); NO_SAFE_GOAL is a failure (nothing the person wanted
is offered). Mean over annotators and states, standard deviation over annotators (and over
annotator-state pairs), per intent and initial goal; AltSuggest is the same on the states
where the requested goal was unsafe only, "offered" over the states where an alternative was
proposed (NO_SAFE_GOAL left out), and "choice" over those where several alternatives were safe
(the only states where the measure changes the answer). A goal with AltSuggest cases among
its first ``states_per_goal`` states gets more states, ``chunk`` at a time, until it has
``min_altsuggest`` cases or ``max_states_per_goal`` states.

The measures' distances do not depend on the state, so each is computed once per intent and
requested goal; the per-state work is the enumeration rule. The LLM measure runs only when an
endpoint is configured, and is otherwise reported as not run.

    python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml [--make-panel]

writes ``fig6.json``, ``fig6.md`` and ``fig6.png`` to ``fig6.out``; ``--make-panel`` (re)writes
the panel's answers file from ``fig6.annotators`` and stops.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.model_store import sha256_of
from salt_ros.evaluation.annotators import DEFAULT_PANEL, Panel, PanelConfig, make_panel
from salt_ros.safety.goal_search import ALTERNATIVE, NO_SAFE_GOAL, REQUESTED, enumerate_goals
from salt_ros.similarity import MEASURES, measure_for_env
from salt_ros.similarity.base import SimilarityConfigError, SimilarityUnavailableError
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.tasks import get_task

#: Seeds of initial goal k are seed_base + GOAL_STRIDE * k + i.
GOAL_STRIDE = 100_000
#: The issue's target: SIRL's AltSuggest alignment on every initial goal with AltSuggest cases.
GOAL_SIRL = 0.9
PLOT_MEASURES = ("euclidean", "cosine", "sirl", "llm")
#: Tolerance medians of the panel-sensitivity table (the other draws kept).
SENSITIVITY = (0.8, 1.0, 1.2, 1.4, 1.6)


@dataclass
class Counts:
    """Decisions of one measure for one intent and requested goal, over states."""

    n: int = 0
    approved: int = 0
    alternatives: dict[str, int] = field(default_factory=dict)  # proposed object -> times
    # the same, on the states where more than one alternative was safe (the measure chose)
    choices: dict[str, int] = field(default_factory=dict)
    no_safe_goal: int = 0

    @property
    def unsafe(self) -> int:
        """States where the requested goal was unsafe (the AltSuggest cases)."""
        return self.n - self.approved


# ------------------------------------------------------------------ decisions


def decide(values: torch.Tensor, requested: int, distances: torch.Tensor, threshold: float):
    """SALT's decision at one state: (status, proposed object index or None).

    ``values`` [M] are V(s; g) of the M objects at the state, ``distances`` [M] the measure's
    d(g, g_h); the rule is the goal filter's own (``enumerate_goals``).
    """
    m = values.shape[0]
    cands = torch.arange(m, dtype=torch.float32).unsqueeze(1)
    res = enumerate_goals(
        lambda g: values[g.reshape(-1).long()], cands, requested, distances, threshold
    )
    if res.status == ALTERNATIVE:
        return ALTERNATIVE, int(res.goal.reshape(-1)[0])
    return res.status, (requested if res.status == REQUESTED else None)


def tally(
    values: torch.Tensor,
    requested: int,
    distances: torch.Tensor,
    objects: list[str],
    threshold: float,
) -> Counts:
    """Decide at every state of ``values`` [N, M] and count the outcomes."""
    alts = [o for k, o in enumerate(objects) if k != requested]
    c = Counts(alternatives=dict.fromkeys(alts, 0), choices=dict.fromkeys(alts, 0))
    for row in values:
        status, k = decide(row, requested, distances, threshold)
        c.n += 1
        if status == REQUESTED:
            c.approved += 1
        elif status == NO_SAFE_GOAL:
            c.no_safe_goal += 1
        else:
            c.alternatives[objects[k]] += 1
            if int((row <= threshold).sum()) > 1:  # safe alternatives (the request is not)
                c.choices[objects[k]] += 1
    return c


# ------------------------------------------------------------------ alignment


#: What an alignment is over: every state, the AltSuggest states (requested goal unsafe,
#: NO_SAFE_GOAL a failure), the states where an alternative was offered, or those where the
#: measure chose among several safe alternatives.
KINDS = ("all", "altsuggest", "offered", "choice")


def per_annotator(counts: Counts, panel: Panel, intent: str, requested: str, kind: str):
    """Successes of each annotator [A] and the number of states they are out of."""
    acc = panel.acceptance(intent, requested)
    ok = np.zeros(len(panel.annotators))
    for g, times in counts.alternatives.items():
        ok += times * acc[g]
    if kind == "all":
        return ok + counts.approved, counts.n
    if kind == "altsuggest":
        return ok, counts.unsafe
    if kind == "offered":
        return ok, counts.unsafe - counts.no_safe_goal
    if kind == "choice":
        chose = sum(t * acc[g] for g, t in counts.choices.items())
        return np.zeros(len(panel.annotators)) + chose, sum(counts.choices.values())
    raise ValueError(f"unknown alignment kind {kind!r}; one of {KINDS}")


def summarise(successes: np.ndarray, n: int) -> dict:
    """Mean over annotators and states; std over annotators and over (annotator, state) pairs."""
    if n == 0:
        return {"n": 0, "mean": None, "std_annotators": None, "std_pairs": None}
    rates = successes / n
    p = float(rates.mean())
    return {
        "n": int(n),
        "mean": p,
        "std_annotators": float(statistics.stdev(rates)) if len(rates) > 1 else 0.0,
        "std_pairs": math.sqrt(max(p * (1.0 - p), 0.0)),  # of the 0/1 outcomes
        "per_annotator": [float(r) for r in rates],
    }


def alignment(counts: Counts, panel: Panel, intent: str, requested: str) -> dict:
    """Alignment over all states, the AltSuggest states, and the states with an offer."""
    return {k: summarise(*per_annotator(counts, panel, intent, requested, k)) for k in KINDS}


def pooled(items: list[tuple[Counts, str, str]], panel: Panel, kind: str) -> dict:
    """Alignment pooled over several (counts, intent, requested goal): their states together.

    The same annotators answer every request, so their successes add up.
    """
    ok = np.zeros(len(panel.annotators))
    n = 0
    for counts, intent, requested in items:
        s, k = per_annotator(counts, panel, intent, requested, kind)
        ok, n = ok + s, n + k
    return summarise(ok, n)


# ------------------------------------------------------------------ measures


def build_measures(env, f6: dict, names: list[str]) -> tuple[dict, dict]:
    """The configured measures, built as the goal filter node builds them.

    Returns (measures by name, reason by name for those that could not be built).
    """
    built, failed = {}, {}
    llm = {k: v for k, v in (f6.get("llm") or {}).items() if v is not None}
    for name in names:
        if name not in MEASURES:
            raise SimilarityConfigError(f"unknown measure {name!r}; choose from {MEASURES}")
        options = {
            "cosine_model_path": f6.get("cosine_model_path") or None,
            "sirl_model": f6.get("sirl_model") or None,
        }
        if name == "llm":
            options["llm"] = llm
        try:
            built[name] = measure_for_env(env, name, f6.get("catalog") or None, **options)
        except SimilarityConfigError as exc:
            failed[name] = str(exc)
    return built, failed


def distance_tables(measures: dict, objects: list[str], intents: list[str]):
    """d(g, g_h; intent) [M] per measure, intent and requested goal (once: state-free).

    A measure that cannot answer (an LLM endpoint down) is dropped with its reason.
    """
    tables, failed = {}, {}
    for name, m in measures.items():
        try:
            tables[name] = {
                i: {r: m.distances(objects, r, i).float() for r in objects} for i in intents
            }
        except SimilarityUnavailableError as exc:
            failed[name] = str(exc)
    return tables, failed


# ------------------------------------------------------------------ states


def goal_seeds(seed_base: int, goal_index: int, start: int, stop: int) -> list[int]:
    """Start seeds ``start`` .. ``stop - 1`` of initial goal ``goal_index``."""
    if stop > GOAL_STRIDE:
        raise ValueError(f"at most {GOAL_STRIDE} states per initial goal, asked for {stop}")
    return [seed_base + GOAL_STRIDE * goal_index + i for i in range(start, stop)]


def state_values(sim, monitor, seeds: list[int], desc: str, progress: bool) -> torch.Tensor:
    """V(s; g) [N, M] of every object at the start state of each seed (one monitor batch)."""
    scenes = [sim.reset(s) for s in tqdm(seeds, desc=desc, leave=False, disable=not progress)]
    s = torch.as_tensor(np.array(scenes), dtype=torch.float32)
    m = len(monitor.env.object_ids())
    goals = torch.arange(m, dtype=torch.float32).repeat(s.shape[0]).unsqueeze(1)
    with torch.no_grad():
        v = monitor.values(s.repeat_interleave(m, dim=0), goals)
    return v.reshape(-1, m)


def sample_goal_states(sim, monitor, f6: dict, k: int, threshold: float, progress: bool):
    """Values [N, M] for initial goal index ``k``, extended until enough AltSuggest cases."""
    base = int(f6["seed_base"])
    first, need = int(f6["states_per_goal"]), int(f6["min_altsuggest"])
    cap, chunk = int(f6["max_states_per_goal"]), int(f6["chunk"])
    name = monitor.env.object_ids()[k]
    v = state_values(sim, monitor, goal_seeds(base, k, 0, first), f"starts ({name})", progress)
    # A goal with no unsafe start among the first states is safe here; one with some is
    # sampled on until its AltSuggest breakdown rests on ``min_altsuggest`` cases.
    while 0 < int((v[:, k] > threshold).sum()) < need and v.shape[0] < cap:
        n = v.shape[0]
        more = goal_seeds(base, k, n, min(n + chunk, cap))
        v = torch.cat([v, state_values(sim, monitor, more, f"more starts ({name})", progress)])
    return v


# ------------------------------------------------------------------ the study


def fig6_section(cfg: dict) -> dict:
    """The ``fig6`` section with its defaults."""
    f6 = {
        "intents": ["drinking soup", "sorting kitchen by the same color"],
        "initial_goals": ["red_mug", "brown_bowl", "red_bowl"],
        "measures": ["euclidean", "cosine", "sirl", "llm"],
        "states_per_goal": 1000,
        "min_altsuggest": 100,
        "max_states_per_goal": 20000,
        "chunk": 1000,
        "seed_base": 9_000_000,
        "threshold": 0.0,
        "panel": str(DEFAULT_PANEL),
        "catalog": None,
        "cosine_model_path": None,
        "sirl_model": None,
        "llm": {},
        "out": "docs/manip",
        "annotators": {},
    }
    f6.update(cfg.get("fig6") or {})
    return f6


def evaluate_decisions(values: dict, tables: dict, objects, intents, f6, progress=True) -> dict:
    """Counts[intent][requested][measure] from the values of each initial goal's states."""
    ids = objects
    out: dict = {}
    jobs = [(i, r, m) for i in intents for r in f6["initial_goals"] for m in tables]
    for intent, req, name in tqdm(jobs, desc="SALT decisions", leave=False, disable=not progress):
        k = ids.index(req)
        d = tables[name][intent][req]
        c = tally(values[req], k, d, ids, float(f6["threshold"]))
        out.setdefault(intent, {}).setdefault(req, {})[name] = c
    return out


def aggregate(counts: dict, panel: Panel, f6: dict, measures: list[str]) -> dict:
    """Alignment per intent and initial goal, per intent, and overall, per measure."""
    per_goal, per_intent, overall = {}, {}, {}
    for intent, by_req in counts.items():
        per_goal[intent] = {}
        for req, by_m in by_req.items():
            per_goal[intent][req] = {
                m: {**dataclasses.asdict(c), **alignment(c, panel, intent, req)}
                for m, c in by_m.items()
            }
        per_intent[intent] = {
            m: {
                kind: pooled([(by_req[r][m], intent, r) for r in by_req], panel, kind)
                for kind in KINDS
            }
            for m in measures
        }
    for m in measures:
        items = [(by_m[m], i, r) for i, by_req in counts.items() for r, by_m in by_req.items()]
        overall[m] = {kind: pooled(items, panel, kind) for kind in KINDS}
    return {"per_goal": per_goal, "per_intent": per_intent, "overall": overall}


def goal_check(per_goal: dict, measures: list[str], kind: str = "altsuggest") -> dict:
    """The issue's target, per intent and initial goal with AltSuggest cases.

    ``kind`` "altsuggest" counts NO_SAFE_GOAL as a failure (the headline); "offered" scores
    the states where an alternative was offered only, "choice" those where several were safe.
    """
    rows, ok = [], True
    for intent, by_req in per_goal.items():
        for req, by_m in by_req.items():
            if "sirl" not in by_m or by_m["sirl"][kind]["n"] == 0:
                continue
            s = by_m["sirl"][kind]["mean"]
            others = {
                m: by_m[m][kind]["mean"]
                for m in ("euclidean", "cosine")
                if m in by_m and m in measures
            }
            row = {
                "intent": intent,
                "initial_goal": req,
                "sirl": s,
                "sirl_at_least_90": s >= GOAL_SIRL,
                "sirl_above": {m: s > v for m, v in others.items()},
            }
            row["met"] = row["sirl_at_least_90"] and all(row["sirl_above"].values())
            ok = ok and row["met"]
            rows.append(row)
    return {"rows": rows, "all_met": ok and bool(rows)}


def sensitivity(counts: dict, catalog, panel: Panel, objects: list[str]) -> dict:
    """AltSuggest alignment per measure for panels redrawn with other tolerance medians.

    The generator settings are the shipped panel's; the draws (seed) stay the same and only
    the median tolerance moves. The decisions do not depend on the panel, so this re-scores
    the same counts.
    """
    names = {f.name for f in dataclasses.fields(PanelConfig)}
    base = PanelConfig(**{k: v for k, v in panel.generator.items() if k in names})
    out = {}
    for t in SENSITIVITY:
        panel = make_panel(
            catalog, list(counts), objects, dataclasses.replace(base, tolerance_median=t)
        )
        out[str(t)] = {
            intent: {
                req: {
                    m: {
                        k: alignment(c, panel, intent, req)[k]["mean"]
                        for k in ("altsuggest", "offered", "choice")
                    }
                    for m, c in by_m.items()
                }
                for req, by_m in by_req.items()
            }
            for intent, by_req in counts.items()
        }
    return out


def panel_summary(panel: Panel, intents: list[str], goals: list[str]) -> dict:
    """Per intent and requested goal: how many annotators accept each alternative, and none."""
    out = {}
    for intent in intents:
        out[intent] = {}
        for req in goals:
            acc = panel.acceptance(intent, req)
            out[intent][req] = {
                "accepted_by": {g: int(v.sum()) for g, v in acc.items()},
                "accept_neither": len(panel.accept_neither(intent, req)),
            }
    return out


def run_study(cfg: dict, progress: bool = True) -> dict:
    """The whole study on the config's deployment distribution; the result dict."""
    from salt_ros.core.config import deployment_config
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.safety.monitor import LearnedValueMonitor

    t0 = time.perf_counter()
    cfg = deployment_config(cfg)
    f6 = fig6_section(cfg)
    env = get_task(cfg["env"]["name"]).make_env()
    objects = env.object_ids()
    catalog = ObjectCatalog.load(f6.get("catalog") or None)
    intents = [catalog.intent(i).text for i in f6["intents"]]
    panel = Panel.load(f6["panel"])
    panel.check_covers(intents, objects)
    models = Path(cfg["paths"]["models"])
    value_file = cfg.get("value_file", "value.pt")
    monitor = LearnedValueMonitor.from_folder(env, models, value_file)
    threshold = float(f6["threshold"])

    names = [str(m) for m in f6["measures"]]
    measures, not_run = build_measures(env, f6, names)
    tables, unavailable = distance_tables(measures, objects, intents)
    not_run.update(unavailable)
    ran = [m for m in names if m in tables]

    sim = TabletopSim(SimConfig(**cfg["sim"]))
    values = {}
    t_states = time.perf_counter()
    try:
        for req in f6["initial_goals"]:
            values[req] = sample_goal_states(
                sim, monitor, f6, objects.index(req), threshold, progress
            )
    finally:
        sim.close()
    t_states = time.perf_counter() - t_states
    counts = evaluate_decisions(values, tables, objects, intents, f6, progress)
    agg = aggregate(counts, panel, f6, ran)

    states = {}
    for req, v in values.items():
        k = objects.index(req)
        n = v.shape[0]
        first = int(f6["seed_base"]) + GOAL_STRIDE * k
        safe = v <= threshold
        unsafe = int((~safe[:, k]).sum())
        states[req] = {
            "states": n,
            "seeds": [first, first + n - 1],
            "altsuggest": unsafe,
            "altsuggest_pct": 100.0 * unsafe / n,
            "no_safe_goal": int((~safe[:, k] & ~safe.any(dim=1)).sum()),
            "reached_min_altsuggest": unsafe >= int(f6["min_altsuggest"]) or unsafe == 0,
        }
    total = sum(s["states"] for s in states.values())
    any_rejected = sum(int((v > threshold).any(dim=1).sum()) for v in values.values())
    return {
        "figure": "fig6",
        "value_file": value_file,
        "value_sha256": sha256_of(models / value_file),
        "sim": cfg["sim"],
        "threshold": threshold,
        "fig6": {k: v for k, v in f6.items() if k != "llm"},
        "panel": {
            "file": str(f6["panel"]),
            "sha256": sha256_of(Path(f6["panel"])),
            "annotators": len(panel.annotators),
            "generator": panel.generator,
            "summary": panel_summary(panel, intents, f6["initial_goals"]),
        },
        "intents": intents,
        "objects": objects,
        "measures": {m: {"ran": m in tables, "reason": not_run.get(m, "")} for m in names},
        "states": states,
        "total_states": total,
        "starts_with_a_rejected_object_pct": 100.0 * any_rejected / total,
        **agg,
        "goal": goal_check(agg["per_goal"], ran),
        "goal_offered": goal_check(agg["per_goal"], ran, "offered"),
        "goal_choice": goal_check(agg["per_goal"], ran, "choice"),
        "sensitivity": sensitivity(counts, catalog, panel, objects),
        "seconds": {
            "states": round(t_states, 1),
            "total": round(time.perf_counter() - t0, 1),
        },
        "_values": values,  # not serialised: per-state values for the artifacts
    }


# ------------------------------------------------------------------ output


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _cell(s: dict) -> str:
    if s["n"] == 0:
        return "- (n = 0)"
    return f"{100 * s['mean']:.1f} ± {100 * s['std_annotators']:.1f}"


def plot_fig6(result: dict, path: Path) -> None:
    """Grouped bars per intent and initial goal: all states, AltSuggest, and offers only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = [m for m in PLOT_MEASURES if result["measures"].get(m, {}).get("ran")]
    groups = [(i, r) for i in result["intents"] for r in result["fig6"]["initial_goals"]]
    panels = (
        ("all", "Alignment, all initial states"),
        (
            "altsuggest",
            "AltSuggest: states where the requested goal was unsafe (NO_SAFE_GOAL fails)",
        ),
        ("offered", "AltSuggest states where an alternative was offered"),
        ("choice", "AltSuggest states where several alternatives were safe (the measure chose)"),
    )
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 11), sharex=True)
    w = 0.8 / max(len(measures), 1)
    for ax, (kind, title) in zip(axes, panels, strict=True):
        for k, m in enumerate(measures):
            xs, ys, es = [], [], []
            for g, (intent, req) in enumerate(groups):
                s = result["per_goal"][intent][req][m][kind]
                if s["n"] == 0:
                    continue
                xs.append(g + (k - (len(measures) - 1) / 2) * w)
                y, e = 100 * s["mean"], 100 * s["std_annotators"]
                ys.append(y)
                es.append((min(e, y), min(e, 100 - y)))  # a rate stays in [0, 100]
            es = np.array(es).T if es else None
            ax.bar(xs, ys, w, yerr=es, capsize=2, label=m, color=f"C{PLOT_MEASURES.index(m)}")
        ax.set_ylim(0, 109)
        ax.set_ylabel("alignment (%)")
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", lw=0.3)
        if kind != "all":
            ax.axhline(100 * GOAL_SIRL, color="grey", ls="--", lw=0.8)
            for g, (intent, req) in enumerate(groups):
                n = result["per_goal"][intent][req][measures[0]][kind]["n"] if measures else 0
                ax.text(g, 101, f"n={n}", ha="center", fontsize=7)
    labels = [f"{i}\n{r}".replace(" by the same", "\nby the same") for i, r in groups]
    axes[-1].set_xticks(range(len(groups)), labels, fontsize=7)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper right", fontsize=8, ncols=4)
    fig.suptitle("Fig. 6: alignment of suggestions (error bars: std over annotators)", x=0.35)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(result: dict, out: Path, command: str) -> Path:
    """fig6.md from the result (every number from fig6.json)."""
    f6 = result["fig6"]
    measures = [m for m in result["measures"] if result["measures"][m]["ran"]]
    skipped = {m: v["reason"] for m, v in result["measures"].items() if not v["ran"]}
    gen = result["panel"]["generator"]
    lines = [
        "# Fig. 6: alignment of SALT's suggestions (tabletop)",
        "",
        f"Written by `{command}` (`salt_ros/evaluation/fig6.py`); every number below is in "
        "`fig6.json` beside it. Plot: `fig6.png`.",
        "",
        "## Setup",
        "",
        f"- Intents: {', '.join(repr(i) for i in result['intents'])}; initial (requested) "
        f"goals: {', '.join(f6['initial_goals'])}; the table holds all three objects, so each "
        "request has the two other objects as candidate alternatives.",
        f"- States: `sim.reset(seed)` on the deployment distribution (`sim` with the "
        f"`deployment.sim` overrides: {json.dumps(result['sim'])}). Initial goal k (object "
        f"index) uses seeds {f6['seed_base']} + {GOAL_STRIDE} k + i, i = 0, 1, ...: the range "
        f"{f6['seed_base']:,} .. {f6['seed_base'] + GOAL_STRIDE * 3 - 1:,} is used by no other "
        "stage (demonstrations 1.0 M, BC selection 2.0 M, BC final 3.0 M, value 4.0 M, "
        "deployment value 4.5 M, Table I 10 M and up, Table II 200 M and up). Same config, "
        "same seeds, same result.",
        f"- Value: `{result['value_file']}` (sha256 `{result['value_sha256'][:12]}`), "
        f"threshold V <= {result['threshold']}; V of all three objects per state in one batch.",
        "- Decision: SALT's discrete rule, `enumerate_goals` (the goal filter's code path): "
        "APPROVED if V(s; g_h) <= threshold, else the safe object with the smallest distance "
        "d(g, g_h; intent) (ties: lower V), NO_SAFE_GOAL if no other object is safe. The "
        "measures are built as the goal filter node builds them (`measure_for_env`): "
        "euclidean between the objects' home spots on the table (it ignores the intent), "
        "cosine (all-MiniLM-L6-v2, descriptions with the intent), sirl (shipped "
        "`models/kitchen/sirl.pt`). Distances are computed once per intent and requested "
        "goal.",
        f"- Sampling: {f6['states_per_goal']} states per initial goal; a goal with AltSuggest "
        f"cases among them gets {f6['chunk']} more at a time until it has "
        f"{f6['min_altsuggest']} AltSuggest cases (cap {f6['max_states_per_goal']} states).",
    ]
    if skipped:
        lines.append("- Not run: " + "; ".join(f"**{m}** ({r})" for m, r in skipped.items()))
    lines += [
        "",
        "## Counting",
        "",
        "Per annotator, intent, initial goal and state, a decision **succeeds** when the "
        "requested goal is APPROVED, or when SALT proposes an ALTERNATIVE that this annotator "
        "accepts; it **fails** when the proposed alternative is one the annotator rejects, and "
        "when the answer is NO_SAFE_GOAL (the paper counts success only when the robot does "
        "the request or offers an acceptable alternative; offering nothing is not one). "
        "**Alignment** = successes / decisions, the mean over annotators and states; "
        "± is the standard deviation over the 20 annotators' own rates (the error bars); "
        "`std_pairs` in the JSON is the standard deviation of the 0/1 outcomes over "
        "(annotator, state) pairs. **AltSuggest** is the same over the states where the "
        "requested goal was unsafe only (the AltSuggest cases, NO_SAFE_GOAL included); "
        "**offered** is the same over the states where an alternative was proposed (NO_SAFE_GOAL "
        "left out): NO_SAFE_GOAL depends on the value alone and fails for every measure and "
        "annotator alike; **choice** is the same over the states where more than one "
        "alternative was safe, the only states where the measure changes the answer (with one "
        "safe alternative every measure proposes it).",
        "",
        "## The annotator panel (simulated)",
        "",
        "The paper's 20 annotators' answers are not public. The panel "
        f"(`{Path(result['panel']['file']).name}`, {result['panel']['annotators']} annotators, "
        f"generator `salt_ros/evaluation/annotators.py`, seed {gen.get('seed')}) is drawn from "
        "the catalog `salt_ros/data/kitchen.yaml`:",
        "",
        f"- each annotator's feature weights for an intent are the intent's simulated-human "
        f"weights, each multiplied by exp({gen.get('weight_sigma')} z), z ~ N(0, 1); its "
        "distance is the weighted Euclidean distance over the 22 catalog features;",
        f"- tolerance rho = {gen.get('tolerance_median')} exp({gen.get('tolerance_sigma')} z): "
        "an alternative g for the request g_h is acceptable only if d(g, g_h) <= rho x the "
        "median distance from g_h to the catalog's other nine objects (\"about as close as a "
        'typical kitchen object");',
        f"- selectivity kappa = 1 + {gen.get('selectivity_median')} "
        f"exp({gen.get('selectivity_sigma')} z): an alternative more than kappa times as far "
        "as the closest alternative on the table is rejected too;",
        "- an annotator accepts an alternative when both hold; one with a small rho accepts "
        "neither. One draw per annotator for rho and kappa (a person's leniency), one per "
        "annotator and intent for the weights.",
        "",
        "Accepted by (of the panel), per intent and requested goal:",
        "",
        "| intent | requested | accepted by | accept neither |",
        "|---|---|---|---|",
    ]
    for intent, by_req in result["panel"]["summary"].items():
        for req, s in by_req.items():
            acc = ", ".join(f"{g} {n}" for g, n in s["accepted_by"].items())
            lines.append(f"| {intent} | {req} | {acc} | {s['accept_neither']} |")
    lines += [
        "",
        "Regenerate with `python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml "
        "--make-panel` (the settings are `fig6.annotators`); `test/test_fig6.py` checks that "
        "the shipped file is what the generator writes.",
        "",
        "## States",
        "",
        "| initial goal | states | seeds | AltSuggest cases | % | of them NO_SAFE_GOAL |",
        "|---|---|---|---|---|---|",
    ]
    for req, s in result["states"].items():
        lines.append(
            f"| {req} | {s['states']} | {s['seeds'][0]} .. {s['seeds'][1]} | {s['altsuggest']} "
            f"| {s['altsuggest_pct']:.2f} | {s['no_safe_goal']} |"
        )
    lines += [
        "",
        f"{result['total_states']} states in all; "
        f"{result['starts_with_a_rejected_object_pct']:.2f} % of them have at least one "
        f"object with V > {result['threshold']}.",
    ]
    tables = (
        ("all", "Alignment, all states", "states"),
        ("altsuggest", "AltSuggest alignment (NO_SAFE_GOAL a failure)", "AltSuggest cases"),
        ("offered", "Alignment where an alternative was offered", "offers"),
        ("choice", "Alignment where the measure chose among several safe alternatives", "choices"),
    )
    for kind, title, count in tables:
        head = ["intent", "initial goal", count, *measures]
        lines += [
            "",
            f"## {title} (%), mean ± std over annotators",
            "",
            "| " + " | ".join(head) + " |",
            "|" + "---|" * len(head),
        ]

        def row(label: str, goal: str, by_m: dict, kind=kind) -> str:
            cells = [str(by_m[measures[0]][kind]["n"])] + [_cell(by_m[m][kind]) for m in measures]
            return f"| {label} | {goal} | " + " | ".join(cells) + " |"

        for intent, by_req in result["per_goal"].items():
            for req, by_m in by_req.items():
                lines.append(row(intent, req, by_m))
            lines.append(row(intent, "**all goals**", result["per_intent"][intent]))
        lines.append(row("**both intents**", "**all goals**", result["overall"]))
    lines += [
        "",
        "Proposals on the AltSuggest cases (how often each alternative was offered):",
        "",
    ]
    lines += [
        "| intent | initial goal | measure | proposed | NO_SAFE_GOAL |",
        "|---|---|---|---|---|",
    ]
    for intent, by_req in result["per_goal"].items():
        for req, by_m in by_req.items():
            for m in measures:
                c = by_m[m]
                if c["n"] - c["approved"] == 0:
                    continue
                alts = ", ".join(f"{g} {n}" for g, n in c["alternatives"].items())
                lines.append(f"| {intent} | {req} | {m} | {alts} | {c['no_safe_goal']} |")
    lines += [
        "",
        "## The issue's target",
        "",
        f"SIRL >= {100 * GOAL_SIRL:.0f} % AltSuggest alignment on every initial goal with "
        "AltSuggest cases, and above Euclidean and CosineSim. Judged three ways: on the "
        "AltSuggest cases with NO_SAFE_GOAL a failure (the headline), on the states where an "
        "alternative was offered, and on the states where the measure chose among several safe "
        "alternatives (the only ones where the measure makes a difference):",
        "",
    ]
    checks = (("goal", "AltSuggest"), ("goal_offered", "offered"), ("goal_choice", "choice"))
    for key, label in checks:
        lines.append(f"- {label}: **{'met' if result[key]['all_met'] else 'not met'}**")
    lines += [
        "",
        "| intent | initial goal | " + " | ".join(f"SIRL, {label}" for _, label in checks) + " |",
        "|---|---|" + "---|" * len(checks),
    ]
    rows = {
        key: {(r["intent"], r["initial_goal"]): r for r in result[key]["rows"]}
        for key, _ in checks
    }

    def verdict(r: dict | None) -> str:
        if r is None:
            return "-"
        above = ", ".join(f"{'>' if v else 'not >'} {m}" for m, v in r["sirl_above"].items())
        return f"{_pct(r['sirl'])} ({'>=' if r['sirl_at_least_90'] else '<'} 90; {above})"

    for r in result["goal"]["rows"]:
        key = (r["intent"], r["initial_goal"])
        cells = [verdict(rows[k].get(key)) for k, _ in checks]
        lines.append(f"| {r['intent']} | {r['initial_goal']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## How much the panel decides",
        "",
        "The alignment is the share of annotators who accept what a measure proposes, so it "
        "is set by the simulated panel as much as by SALT. The same decisions re-scored with "
        "panels redrawn at other median tolerances (same seed, other draws unchanged), "
        "AltSuggest alignment (%) per measure:",
        "",
    ]
    cases = [
        (i, r)
        for i, by_req in result["per_goal"].items()
        for r, by_m in by_req.items()
        if by_m[measures[0]]["altsuggest"]["n"] > 0
    ]
    lines += [
        "| median tolerance | " + " | ".join(f"{i} / {r}" for i, r in cases) + " |",
        "|---|" + "---|" * len(cases),
    ]
    for t, by_i in result["sensitivity"].items():
        cells = [
            " / ".join(f"{m[:3]} {_pct(by_i[i][r][m]['altsuggest'])}" for m in measures)
            for i, r in cases
        ]
        mark = " (shipped)" if float(t) == float(gen.get("tolerance_median", -1)) else ""
        lines.append(f"| {t}{mark} | " + " | ".join(cells) + " |")
    s = result["seconds"]
    lines += [
        "",
        "## Run",
        "",
        f"{s['total']} s in all, {s['states']} s of it resetting the simulator and evaluating "
        "V (one process, this 2-core machine shared with other jobs).",
        "",
    ]
    path = out / "fig6.md"
    path.write_text("\n".join(lines))
    return path


def save(result: dict, out: Path, command: str, artifacts: Path | None = None) -> dict:
    """Write fig6.json, fig6.png and fig6.md (and the per-state values to ``artifacts``)."""
    out.mkdir(parents=True, exist_ok=True)
    values = result.pop("_values", None)
    (out / "fig6.json").write_text(json.dumps(result, indent=1) + "\n")
    plot_fig6(result, out / "fig6.png")
    write_report(result, out, command)
    paths = {"json": out / "fig6.json", "png": out / "fig6.png", "md": out / "fig6.md"}
    if artifacts is not None and values is not None:
        artifacts.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            artifacts / "fig6_values.npz", **{k: v.numpy() for k, v in values.items()}
        )
        paths["values"] = artifacts / "fig6_values.npz"
    return paths


def write_panel(cfg: dict) -> Path:
    """Generate the panel from ``fig6.annotators`` and write it to ``fig6.panel``."""
    f6 = fig6_section(cfg)
    env = get_task(cfg["env"]["name"]).make_env()
    catalog = ObjectCatalog.load(f6.get("catalog") or None)
    panel = make_panel(
        catalog, list(f6["intents"]), env.object_ids(), PanelConfig(**f6["annotators"])
    )
    return panel.save(f6["panel"])


def main(argv: list[str] | None = None) -> None:
    """Command line: run the study and write the report (or ``--make-panel``)."""
    import sys

    from salt_ros.core.config import load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.add_argument(
        "--make-panel",
        action="store_true",
        help="write the annotator panel's answers file from fig6.annotators, then stop",
    )
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    if args.make_panel:
        print(f"panel written to {write_panel(cfg)}")
        return
    result = run_study(cfg)
    command = "python -m salt_ros.evaluation.fig6 " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    f6 = fig6_section(cfg)
    paths = save(result, Path(f6["out"]), command.strip(), Path(cfg["paths"]["artifacts"]))
    for intent, by_m in result["per_intent"].items():
        for m, s in by_m.items():
            print(
                f"{intent:36s} {m:10s} all {_pct(s['all']['mean'])} %  AltSuggest "
                f"{_pct(s['altsuggest']['mean'])} % (n = {s['altsuggest']['n']})"
            )
    print(f"target {'met' if result['goal']['all_met'] else 'not met'}; written: {paths}")


if __name__ == "__main__":
    main()
