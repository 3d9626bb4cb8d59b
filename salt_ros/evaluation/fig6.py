"""Fig. 6: do SALT's suggested alternatives align with what people accept? (tabletop).

For each intent of ``fig6.intents`` and each initial (requested) goal of ``fig6.initial_goals``,
seeded start states of the deployment distribution are drawn (``sim.reset(seed)``; initial goal
k uses seeds ``seed_base + 100000 k + i``), the value V(s; g) of every object is evaluated in one
batch, and SALT's discrete rule (``salt_ros.safety.goal_search.enumerate_goals``, as the goal
filter runs it) decides with each similarity measure: APPROVED when V(s; g_h) <= threshold, else
the safe object closest to g_h by the measure (ALTERNATIVE), NO_SAFE_GOAL when none is safe.

Alignment (the paper's): a decision succeeds for an annotator when the request is approved, or
when the proposed alternative is one that annotator accepts; NO_SAFE_GOAL is a failure
(nothing the person wanted is offered). The annotators are simulated, not people
(:mod:`salt_ros.evaluation.annotators`), and every decision is scored against two panels: the
independent panel (a rule-based model SIRL never learned from: the headline) and the teacher
panel (drawn from the simulated-human distance SIRL's training triplets came from: an upper
bound for SIRL). Mean over annotators and states, standard deviation over annotators (and over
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
both panels' answers files (``fig6.independent_panel`` from ``fig6.independent_annotators``,
``fig6.panel`` from ``fig6.annotators``) and stops.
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
from salt_ros.core.seeds import block
from salt_ros.evaluation.annotators import (
    DEFAULT_INDEPENDENT_PANEL,
    DEFAULT_PANEL,
    IndependentConfig,
    Panel,
    PanelConfig,
    PanelError,
    make_independent_panel,
    make_panel,
)
from salt_ros.safety.goal_search import ALTERNATIVE, NO_SAFE_GOAL, REQUESTED, enumerate_goals
from salt_ros.similarity import MEASURES, measure_for_env
from salt_ros.similarity.base import SimilarityConfigError, SimilarityUnavailableError
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.tasks import get_task

#: Seeds of initial goal k are seed_base + GOAL_STRIDE * k + i.
GOAL_STRIDE = block("fig6").stride
#: The issue's target: SIRL's AltSuggest alignment on every initial goal with AltSuggest cases.
GOAL_SIRL = 0.9
#: The panels every decision is scored against, the headline first.
PANELS = ("independent", "teacher")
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
        "seed_base": block("fig6").start,
        "threshold": 0.0,
        "panel": str(DEFAULT_PANEL),
        "independent_panel": str(DEFAULT_INDEPENDENT_PANEL),
        "independent_annotators": {},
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


def aggregate(counts: dict, panel: Panel, measures: list[str]) -> dict:
    """Alignment with ``panel`` per intent and initial goal, per intent, and overall."""
    per_goal, per_intent, overall = {}, {}, {}
    for intent, by_req in counts.items():
        per_goal[intent] = {
            req: {m: alignment(c, panel, intent, req) for m, c in by_m.items()}
            for req, by_m in by_req.items()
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
    """The earlier target (SIRL >= 90 % and above both), per intent and initial goal.

    ``kind`` "altsuggest" counts NO_SAFE_GOAL as a failure; "offered" scores the states where
    an alternative was offered only, "choice" those where several were safe.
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


def beats_check(agg: dict, measures: list[str], kind: str) -> dict:
    """Issue 22's goal: SIRL's alternatives accepted more often than Euclidean's and cosine's.

    Per intent and initial goal with states of ``kind`` ("offered": a safe alternative
    existed; "choice": several did), per intent pooled, and over both intents. A tie is not
    "more often". ``all_met`` is over the per-goal rows.
    """
    others = [m for m in ("euclidean", "cosine") if m in measures]

    def row(intent: str, req: str, by_m: dict) -> dict | None:
        if "sirl" not in by_m or by_m["sirl"][kind]["n"] == 0:
            return None
        s = by_m["sirl"][kind]["mean"]
        r = {
            "intent": intent,
            "initial_goal": req,
            "n": by_m["sirl"][kind]["n"],
            "means": {m: by_m[m][kind]["mean"] for m in (*others, "sirl")},
            "sirl_above": {m: s > by_m[m][kind]["mean"] for m in others},
            "sirl_tied": {m: s == by_m[m][kind]["mean"] for m in others},
        }
        r["met"] = bool(others) and all(r["sirl_above"].values())
        below = any(s < by_m[m][kind]["mean"] for m in others)
        r["outcome"] = "ahead" if r["met"] else ("behind" if below else "tied")
        return r

    goals = [
        r
        for intent, by_req in agg["per_goal"].items()
        for req, by_m in by_req.items()
        if (r := row(intent, req, by_m)) is not None
    ]
    intents = [
        r for i, by_m in agg["per_intent"].items() if (r := row(i, "all", by_m)) is not None
    ]
    overall = row("all", "all", agg["overall"])
    return {
        "kind": kind,
        "rows": goals,
        "per_intent": intents,
        "overall": overall,
        "met_goals": sum(r["met"] for r in goals),
        "outcomes": {
            o: sum(r["outcome"] == o for r in goals) for o in ("ahead", "tied", "behind")
        },
        "all_met": bool(goals) and all(r["met"] for r in goals),
    }


def sensitivity(counts: dict, redraw) -> dict:
    """AltSuggest, offered and choice alignment per measure for panels of other tolerances.

    ``redraw(t)`` is the panel generated with median tolerance ``t`` and every other setting
    and draw unchanged. The decisions do not depend on the panel, so this re-scores the same
    counts.
    """
    out = {}
    for t in SENSITIVITY:
        panel = redraw(t)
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


def load_panels(f6: dict, intents: list[str], objects: list[str]) -> dict[str, Panel]:
    """The study's panels by kind, headline first; PanelError if one is unusable."""
    files = {"independent": f6["independent_panel"], "teacher": f6["panel"]}
    panels = {}
    for kind in PANELS:
        panel = Panel.load(files[kind])
        if panel.kind != kind:
            raise PanelError(f"{files[kind]} holds a {panel.kind} panel, expected {kind}")
        panel.check_covers(intents, objects)
        panels[kind] = panel
    return panels


def redrawer(panel: Panel, catalog: ObjectCatalog, intents: list[str], objects: list[str]):
    """A function t -> ``panel`` regenerated with median tolerance t (for :func:`sensitivity`)."""
    if panel.kind == "teacher":
        names = {f.name for f in dataclasses.fields(PanelConfig)}
        base = PanelConfig(**{k: v for k, v in panel.generator.items() if k in names})
        return lambda t: make_panel(
            catalog, intents, objects, dataclasses.replace(base, tolerance_median=t)
        )
    names = {f.name for f in dataclasses.fields(IndependentConfig)}
    ibase = IndependentConfig(**{k: v for k, v in panel.generator.items() if k in names})
    return lambda t: make_independent_panel(
        intents, objects, dataclasses.replace(ibase, tolerance_median=t)
    )


def sirl_training_overlap(catalog: ObjectCatalog, entry: dict, intents, objects) -> dict:
    """What SIRL's triplets held for the study's intents (was the table's own triplet shown).

    Re-draws the shipped encoder's triplets (``labelled_triplets`` with its manifest's seed and
    ``triplets_per_intent``) and reports, per intent, whether the triplet of the table objects
    was among the shown ones and the simulated human's answer to it.
    """
    from salt_ros.learning.sirl import labelled_triplets

    cfg = entry.get("config") or {}
    if "triplets_per_intent" not in cfg or "seed" not in entry:
        return {}
    gen = torch.Generator().manual_seed(int(entry["seed"]))
    shown, _ = labelled_triplets(catalog, int(cfg["triplets_per_intent"]), gen)
    table = set(objects)
    out = {"seed": int(entry["seed"]), "triplets_per_intent": int(cfg["triplets_per_intent"])}
    out["intents_trained"] = list(shown)
    out["table_triplet"] = {}
    for intent in intents:
        hit = [t for t in shown.get(intent, []) if set(t) == table]
        out["table_triplet"][intent] = {
            "shown": bool(hit),
            "answer": list(hit[0])
            if hit
            else list(catalog.human(intent).most_similar_pair(tuple(objects))),
        }
    return out


def score_panels(counts: dict, panels: dict, files: dict, catalog, measures: list[str]) -> dict:
    """Every panel's alignment, checks and sensitivity for the same decisions, by kind.

    ``counts`` is :func:`evaluate_decisions`' result, ``files`` the panels' answers files.
    """
    intents = list(counts)
    out = {}
    for kind, panel in panels.items():
        agg = aggregate(counts, panel, measures)
        goals = [r for by_req in counts.values() for r in by_req]
        out[kind] = {
            "kind": kind,
            "label": panel.label,
            "file": str(files[kind]),
            "sha256": sha256_of(Path(files[kind])),
            "annotators": len(panel.annotators),
            "generator": panel.generator,
            "summary": panel_summary(panel, intents, list(dict.fromkeys(goals))),
            **agg,
            "beats": {
                k: beats_check(agg, measures, k) for k in ("offered", "choice", "altsuggest")
            },
            "goal": goal_check(agg["per_goal"], measures),
            "goal_offered": goal_check(agg["per_goal"], measures, "offered"),
            "goal_choice": goal_check(agg["per_goal"], measures, "choice"),
            "sensitivity": sensitivity(counts, redrawer(panel, catalog, intents, panel.objects)),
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
    panels = load_panels(f6, intents, objects)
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

    files = {"independent": f6["independent_panel"], "teacher": f6["panel"]}
    panel_results = score_panels(counts, panels, files, catalog, ran)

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
    sirl_entry = getattr(measures.get("sirl"), "entry", None) or {}
    return {
        "figure": "fig6",
        "value_file": value_file,
        "value_sha256": sha256_of(models / value_file),
        "sim": cfg["sim"],
        "threshold": threshold,
        "fig6": {k: v for k, v in f6.items() if k != "llm"},
        "intents": intents,
        "objects": objects,
        "measures": {m: {"ran": m in tables, "reason": not_run.get(m, "")} for m in names},
        "sirl_training": sirl_training_overlap(catalog, sirl_entry, intents, objects),
        "states": states,
        "total_states": total,
        "starts_with_a_rejected_object_pct": 100.0 * any_rejected / total,
        "decisions": {
            i: {r: {m: dataclasses.asdict(c) for m, c in by_m.items()} for r, by_m in by_r.items()}
            for i, by_r in counts.items()
        },
        "panels": panel_results,
        "seconds": {
            "states": round(t_states, 1),
            "total": round(time.perf_counter() - t0, 1),
        },
        "_values": values,  # not serialised: per-state values for the artifacts
    }


# ------------------------------------------------------------------ output


def save(result: dict, out: Path, command: str, artifacts: Path | None = None) -> dict:
    """Write fig6.json, fig6.png and fig6.md (and the per-state values to ``artifacts``)."""
    from salt_ros.evaluation.fig6_report import plot_fig6, write_report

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


def generate_panels(cfg: dict) -> dict[str, Panel]:
    """Both panels generated from the config, by kind.

    The teacher panel from ``fig6.annotators``, the independent one from
    ``fig6.independent_annotators``.
    """
    f6 = fig6_section(cfg)
    env = get_task(cfg["env"]["name"]).make_env()
    catalog = ObjectCatalog.load(f6.get("catalog") or None)
    intents = [catalog.intent(i).text for i in f6["intents"]]
    objects = env.object_ids()
    return {
        "independent": make_independent_panel(
            intents, objects, IndependentConfig.from_dict(f6["independent_annotators"])
        ),
        "teacher": make_panel(catalog, intents, objects, PanelConfig(**f6["annotators"])),
    }


def write_panel(cfg: dict) -> list[Path]:
    """Generate both panels and write them to ``fig6.independent_panel`` and ``fig6.panel``."""
    f6 = fig6_section(cfg)
    files = {"independent": f6["independent_panel"], "teacher": f6["panel"]}
    return [p.save(files[k]) for k, p in generate_panels(cfg).items()]


def main(argv: list[str] | None = None) -> None:
    """Command line: run the study and write the report (or ``--make-panel``)."""
    import sys

    from salt_ros.core.config import load_stage_config, stage_parser

    ap = stage_parser(__doc__)
    ap.add_argument(
        "--make-panel",
        action="store_true",
        help="write both annotator panels' answers files from the config, then stop",
    )
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    if args.make_panel:
        for path in write_panel(cfg):
            print(f"panel written to {path}")
        return
    result = run_study(cfg)
    command = "python -m salt_ros.evaluation.fig6 " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    from salt_ros.evaluation.fig6_report import _pct

    f6 = fig6_section(cfg)
    paths = save(result, Path(f6["out"]), command.strip(), Path(cfg["paths"]["artifacts"]))
    for kind, pres in result["panels"].items():
        for intent, by_m in pres["per_intent"].items():
            for m, s in by_m.items():
                print(
                    f"{kind:11s} {intent:36s} {m:10s} offered {_pct(s['offered']['mean'])} % "
                    f"(n = {s['offered']['n']})  choice {_pct(s['choice']['mean'])} % "
                    f"(n = {s['choice']['n']})"
                )
        b = pres["beats"]["offered"]
        print(f"{kind}: SIRL ahead where offered on {b['met_goals']} of {len(b['rows'])}")
    print(f"written: {paths}")


if __name__ == "__main__":
    main()
