"""Fig. 6's report: the Markdown and the plot of a result of :mod:`salt_ros.evaluation.fig6`.

The study computes (``fig6.run_study``); this module only writes what it computed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from salt_ros.evaluation.fig6 import GOAL_SIRL, GOAL_STRIDE, PANELS

PLOT_MEASURES = ("euclidean", "cosine", "sirl", "llm")


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _cell(s: dict) -> str:
    if s["n"] == 0:
        return "- (n = 0)"
    return f"{100 * s['mean']:.1f} ± {100 * s['std_annotators']:.1f}"


def plot_fig6(result: dict, path: Path) -> None:
    """Grouped bars per intent and initial goal, one column per panel (headline left)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = [m for m in PLOT_MEASURES if result["measures"].get(m, {}).get("ran")]
    groups = [(i, r) for i in result["intents"] for r in result["fig6"]["initial_goals"]]
    rows = (
        ("all", "all initial states"),
        ("altsuggest", "requested goal unsafe (NO_SAFE_GOAL fails)"),
        ("offered", "a safe alternative existed and was offered"),
        ("choice", "several alternatives were safe (the measure chose)"),
    )
    kinds = [k for k in PANELS if k in result["panels"]]
    fig, axes = plt.subplots(
        len(rows), len(kinds), figsize=(8 * len(kinds), 11), sharex=True, squeeze=False
    )
    w = 0.8 / max(len(measures), 1)
    for col, pk in enumerate(kinds):
        pres = result["panels"][pk]
        for r, (kind, title) in enumerate(rows):
            ax = axes[r][col]
            for k, m in enumerate(measures):
                xs, ys, es = [], [], []
                for g, (intent, req) in enumerate(groups):
                    s = pres["per_goal"][intent][req][m][kind]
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
            ax.set_title(f"{pres['label']}:\n{title}", fontsize=8)
            ax.grid(axis="y", lw=0.3)
            if kind != "all":
                for g, (intent, req) in enumerate(groups):
                    n = pres["per_goal"][intent][req][measures[0]][kind]["n"] if measures else 0
                    ax.text(g, 101, f"n={n}", ha="center", fontsize=7)
        labels = [f"{i}\n{r}".replace(" by the same", "\nby the same") for i, r in groups]
        axes[-1][col].set_xticks(range(len(groups)), labels, fontsize=7)
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="upper right", fontsize=8, ncols=4)
    fig.suptitle(
        "Fig. 6: alignment of suggestions with SIMULATED annotators, not people "
        "(error bars: std over annotators)",
        x=0.4,
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _three(by_m: dict, kind: str, measures: list[str]) -> str:
    """'euc a / cos b / sir c' for one row (means only)."""
    return " / ".join(f"{m[:3]} {_pct(by_m[m][kind]['mean'])}" for m in measures)


def _verdict(r: dict | None) -> str:
    """'yes', or what SIRL did not beat (tie or below), for a :func:`beats_check` row."""
    if r is None:
        return "- (n = 0)"
    if r["met"]:
        return "yes"
    bad = [
        f"{'ties' if r['sirl_tied'][m] else 'below'} {m}"
        for m, above in r["sirl_above"].items()
        if not above
    ]
    return "no (" + ", ".join(bad) + ")"


def _panel_lines(pres: dict, result: dict) -> list[str]:
    """The description of one panel and how many annotators accept each alternative."""
    gen = pres["generator"]
    train = result.get("sirl_training") or {}
    lines = [f"### {pres['label'][0].upper()}{pres['label'][1:]}", ""]
    lines.append(
        f"File `{pres['file']}` (sha256 `{pres['sha256'][:12]}`), {pres['annotators']} "
        f"annotators, generator `salt_ros/evaluation/annotators.py`, seed {gen.get('seed')}; "
        "settings in `params/manip_offline.yaml`, "
        + (
            "`fig6.independent_annotators`."
            if pres["kind"] == "independent"
            else "`fig6.annotators`."
        )
    )
    lines.append("")
    if pres["kind"] == "teacher":
        lines += [
            "**How it relates to SIRL's training data: it is SIRL's teacher.** SIRL's triplets "
            "(`salt_ros/learning/sirl.py`, `labelled_triplets`) are the answers of the "
            "catalog's simulated human (`catalog.human(intent).most_similar_pair`): the "
            "weighted Euclidean distance over the 22 features of `salt_ros/data/kitchen.yaml` "
            "with each intent's weights there, for all of the catalog's intents "
            f"({', '.join(repr(i) for i in train.get('intents_trained', []))}), "
            f"{train.get('triplets_per_intent', '?')} triplets per intent (seed "
            f"{train.get('seed', '?')}). This panel uses the same features, the same weights "
            "and the same distance; it only adds per-annotator noise on the weights and an "
            "acceptance rule on top. Its numbers are an upper bound for SIRL, not evidence.",
            "",
            f"- each annotator's feature weights for an intent are the intent's simulated-human "
            f"weights, each multiplied by exp({gen.get('weight_sigma')} z), z ~ N(0, 1); its "
            "distance is the weighted Euclidean distance over the 22 catalog features;",
            f"- tolerance rho = {gen.get('tolerance_median')} exp({gen.get('tolerance_sigma')} "
            "z): an alternative g for the request g_h is acceptable only if d(g, g_h) <= rho x "
            "the median distance from g_h to the catalog's other nine objects (\"about as "
            'close as a typical kitchen object");',
            f"- selectivity kappa = 1 + {gen.get('selectivity_median')} "
            f"exp({gen.get('selectivity_sigma')} z): an alternative more than kappa times as "
            "far as the closest alternative on the table is rejected too;",
            "- an annotator accepts an alternative when both hold. One draw per annotator for "
            "rho and kappa, one per annotator and intent for the weights.",
        ]
    else:
        objs = gen.get("objects") or {}
        attrs = list(next(iter(objs.values()))) if objs else []
        lines += [
            "**How it relates to SIRL's training data.** It reads nothing from the catalog: "
            "no feature vector, no weight, no simulated-human distance (`test/test_fig6.py` "
            "generates it with those made to fail, and with a perturbed catalog). What does "
            "**not** overlap with what generated SIRL's triplets: the attribute values (its "
            "own table below, written from the objects' descriptions; categorical colour "
            "names instead of sRGB), the weights, the form of the judgement (hard rules held "
            "by some annotators, additive costs, an absolute tolerance instead of a distance "
            "relative to the catalog, answer noise), and two attributes the catalog has no "
            "feature for (mug or bowl; made for soup: the catalog's nearest are "
            "`eat_from`/`drink_from`). What **does** overlap: the two intents (SIRL was "
            "trained on both and is conditioned on them), the three objects, and the kind of "
            "property judged (colour, handle, size, holding hot liquid): the catalog encodes "
            "these too (`red/green/blue`, `has_handle`, `capacity`, `hot_liquid_safe`), and "
            "SIRL sees them as its input. So SIRL's features are informative for this panel, "
            "but SIRL never saw an answer of it.",
            "",
            "Attributes (a person's reading of the descriptions):",
            "",
            "| object | " + " | ".join(attrs) + " |",
            "|---|" + "---|" * len(attrs),
        ]
        for o, a in objs.items():
            lines.append(f"| {o} | " + " | ".join(str(a[k]) for k in attrs) + " |")
        lines += ["", "Rules and costs per intent:", ""]
        for text, spec in (gen.get("intents") or {}).items():
            parts = []
            for rule in spec.get("rules", []):
                if "require" in rule:
                    what = f"the alternative must have `{rule['require']}`"
                else:
                    what = f"the alternative must have the requested goal's `{rule['same']}`"
                    if rule.get("similar"):
                        sim = ", ".join("/".join(p) for p in rule["similar"])
                        what += (
                            f" (waived: a similar one, {sim}, costs "
                            f"{rule.get('similar_factor')} x)"
                        )
                parts.append(
                    f"rule: {what}, held by a share {rule['share']} of the annotators; one who "
                    f"waives it pays {rule['waived_cost']}"
                )
            for key, label in (
                ("differs", "differs from the request"),
                ("steps", "per step of difference"),
                ("lacks", "the alternative lacks it"),
            ):
                if spec.get(key):
                    parts.append(
                        f"cost when {label}: "
                        + ", ".join(f"{t} {w}" for t, w in spec[key].items())
                    )
            lines.append(f"- *{text}*: " + "; ".join(parts) + ".")
        lines += [
            "",
            f"Each cost is scaled per annotator and intent by exp({gen.get('weight_sigma')} z); "
            f"an annotator accepts when the total cost is at most tau = "
            f"{gen.get('tolerance_median')} exp({gen.get('tolerance_sigma')} z) (one draw per "
            f"annotator) and no rule it holds is broken; then each answer is flipped with "
            f"probability {gen.get('noise')} (answer noise).",
            "",
            "Order of work: the attributes, rules and settings were written from the objects' "
            "descriptions (what a person plausibly accepts), and the answers file generated, "
            "before any measure was scored against this panel; the one change after the first "
            "generation, also before any scoring, set `tolerance_median` from 1.0 to 1.2, the "
            "value planned. Nothing was changed after the measures' results on it were seen. "
            "The earlier report on the teacher panel alone (which alternatives each measure "
            "proposes) had been read when the rules were written.",
        ]
    lines += [
        "",
        "Accepted by (of the panel), per intent and requested goal:",
        "",
        "| intent | requested | accepted by | accept neither |",
        "|---|---|---|---|",
    ]
    for intent, by_req in pres["summary"].items():
        for req, s in by_req.items():
            acc = ", ".join(f"{g} {n}" for g, n in s["accepted_by"].items())
            lines.append(f"| {intent} | {req} | {acc} | {s['accept_neither']} |")
    return lines


def write_report(result: dict, out: Path, command: str) -> Path:
    """fig6.md from the result (every number from fig6.json)."""
    f6 = result["fig6"]
    measures = [m for m in result["measures"] if result["measures"][m]["ran"]]
    skipped = {m: v["reason"] for m, v in result["measures"].items() if not v["ran"]}
    panels = result["panels"]
    ind, tea = panels["independent"], panels["teacher"]
    train = result.get("sirl_training") or {}
    lines = [
        "# Fig. 6: alignment of SALT's suggestions (tabletop)",
        "",
        f"Written by `{command}` (`salt_ros/evaluation/fig6.py`); every number below is in "
        "`fig6.json` beside it. Plot: `fig6.png` (left: independent panel, right: teacher "
        "panel).",
        "",
        "**The annotators are simulated, not people.** The paper's 20 annotators' answers are "
        "not public. Each decision is scored against two simulated panels of "
        f"{ind['annotators']} annotators: the **independent panel**, a rule-based model that "
        "SIRL never learned from (the headline), and the **teacher panel**, drawn from the "
        "very simulated-human distance whose triplet answers SIRL was trained on (an upper "
        "bound for SIRL, not evidence). How each relates to SIRL's training data: "
        "[the panels](#the-panels-and-sirls-training-data).",
        "",
        "## Headline: the independent panel",
        "",
        "Issue 22's goal: on the independent panel, SIRL's alternatives accepted more often "
        "than cosine's and Euclidean's where a safe alternative exists. Share of the panel "
        "accepting the proposed alternative (%), mean over annotators and states, per intent "
        "and requested object; **offered**: the states where the request was unsafe and an "
        "alternative was safe (and so offered); **choice**: those where several were safe, "
        "the only states where the measure changes the answer. The teacher panel's choice "
        "share is given as the upper bound.",
        "",
        "| intent | requested | offers | independent, offered | SIRL ahead? | choices "
        "| independent, choice | SIRL ahead? | teacher (upper bound), choice |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    bo = {(r["intent"], r["initial_goal"]): r for r in ind["beats"]["offered"]["rows"]}
    bc = {(r["intent"], r["initial_goal"]): r for r in ind["beats"]["choice"]["rows"]}
    bo.update({(r["intent"], "all"): r for r in ind["beats"]["offered"]["per_intent"]})
    bc.update({(r["intent"], "all"): r for r in ind["beats"]["choice"]["per_intent"]})
    bo[("all", "all")] = ind["beats"]["offered"]["overall"]
    bc[("all", "all")] = ind["beats"]["choice"]["overall"]

    def headline_row(label: str, goal: str, key: tuple, i_by_m: dict, t_by_m: dict) -> str:
        return (
            f"| {label} | {goal} | {i_by_m[measures[0]]['offered']['n']} "
            f"| {_three(i_by_m, 'offered', measures)} | {_verdict(bo.get(key))} "
            f"| {i_by_m[measures[0]]['choice']['n']} | {_three(i_by_m, 'choice', measures)} "
            f"| {_verdict(bc.get(key))} | {_three(t_by_m, 'choice', measures)} |"
        )

    for intent, by_req in ind["per_goal"].items():
        for req, by_m in by_req.items():
            lines.append(
                headline_row(intent, req, (intent, req), by_m, tea["per_goal"][intent][req])
            )
        lines.append(
            headline_row(
                intent,
                "**all**",
                (intent, "all"),
                ind["per_intent"][intent],
                tea["per_intent"][intent],
            )
        )
    lines.append(
        headline_row("**both**", "**all**", ("all", "all"), ind["overall"], tea["overall"])
    )

    def summary(pres: dict) -> str:
        parts = []
        for kind in ("offered", "choice"):
            b = pres["beats"][kind]
            o = b["overall"]
            if o is None:
                parts.append(f"{kind}: no states")
                continue
            means = ", ".join(f"{m} {_pct(v)}" for m, v in o["means"].items())
            n = b["outcomes"]
            parts.append(
                f"{kind}: of {len(b['rows'])} intent and object cases, SIRL is ahead of both "
                f"in {n['ahead']}, tied (not behind either, not ahead of both) in {n['tied']}, "
                f"behind one in {n['behind']}; pooled over both intents {means} % "
                f"(n = {o['n']}, SIRL {o['outcome']})"
            )
        return "; ".join(parts)

    lines += [
        "",
        f"- **Independent panel** (headline): {summary(ind)}.",
        f"- Teacher panel (upper bound: SIRL was trained on this model): {summary(tea)}.",
        "- Where only one alternative is safe, every measure proposes it, so the offered "
        'shares differ only through the choice states; a tie there is not "more often".',
    ]
    lines += [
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
        "goal. The decisions do not depend on the panel: both panels score the same ones.",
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
        "± is the standard deviation over the annotators' own rates (the error bars); "
        "`std_pairs` in the JSON is the standard deviation of the 0/1 outcomes over "
        "(annotator, state) pairs. **AltSuggest** is the same over the states where the "
        "requested goal was unsafe only (the AltSuggest cases, NO_SAFE_GOAL included); "
        "**offered** is the same over the states where an alternative was proposed (NO_SAFE_GOAL "
        "left out): NO_SAFE_GOAL depends on the value alone and fails for every measure and "
        "annotator alike; **choice** is the same over the states where more than one "
        "alternative was safe, the only states where the measure changes the answer (with one "
        "safe alternative every measure proposes it).",
        "",
        "## The panels and SIRL's training data",
        "",
        "Both panels are simulated: models of annotators, not people.",
    ]
    if train.get("table_triplet"):
        hits = [
            f"'{i}': {'shown' if t['shown'] else 'not shown'} (answer: {t['answer'][0]} and "
            f"{t['answer'][1]} most alike)"
            for i, t in train["table_triplet"].items()
        ]
        lines += [
            "",
            f"SIRL (`models/kitchen/sirl.pt`, seed {train['seed']}) was trained on "
            f"{train['triplets_per_intent']} triplets per intent for every catalog intent, "
            "both Fig. 6 intents included; the triplet of the three table objects itself, per "
            "Fig. 6 intent: " + "; ".join(hits) + ".",
        ]
    for pres in (ind, tea):
        lines += [""] + _panel_lines(pres, result)
    lines += [
        "",
        "Regenerate both answers files with `python -m salt_ros.evaluation.fig6 --config "
        "params/manip_offline.yaml --make-panel`; `test/test_fig6.py` checks that the shipped "
        "files are what the generators write.",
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
        "",
        "Proposals on the AltSuggest cases (how often each alternative was offered; the same "
        "for both panels):",
        "",
        "| intent | initial goal | measure | proposed | of them, with a choice | NO_SAFE_GOAL |",
        "|---|---|---|---|---|---|",
    ]
    for intent, by_req in result["decisions"].items():
        for req, by_m in by_req.items():
            for m in measures:
                c = by_m[m]
                if c["n"] - c["approved"] == 0:
                    continue
                alts = ", ".join(f"{g} {n}" for g, n in c["alternatives"].items())
                ch = ", ".join(f"{g} {n}" for g, n in c["choices"].items())
                lines.append(f"| {intent} | {req} | {m} | {alts} | {ch} | {c['no_safe_goal']} |")
    tables = (
        ("all", "Alignment, all states", "states"),
        ("altsuggest", "AltSuggest alignment (NO_SAFE_GOAL a failure)", "AltSuggest cases"),
        ("offered", "Alignment where an alternative was offered", "offers"),
        ("choice", "Alignment where the measure chose among several safe alternatives", "choices"),
    )
    for pk, pres in panels.items():
        name = "Independent panel" if pk == "independent" else "Teacher panel (upper bound)"
        for kind, title, count in tables:
            head = ["intent", "initial goal", count, *measures]
            lines += [
                "",
                f"## {name}: {title} (%), mean ± std over annotators",
                "",
                "| " + " | ".join(head) + " |",
                "|" + "---|" * len(head),
            ]

            def row(label: str, goal: str, by_m: dict, kind=kind) -> str:
                cells = [str(by_m[measures[0]][kind]["n"])] + [
                    _cell(by_m[m][kind]) for m in measures
                ]
                return f"| {label} | {goal} | " + " | ".join(cells) + " |"

            for intent, by_req in pres["per_goal"].items():
                for req, by_m in by_req.items():
                    lines.append(row(intent, req, by_m))
                lines.append(row(intent, "**all goals**", pres["per_intent"][intent]))
            lines.append(row("**both intents**", "**all goals**", pres["overall"]))
    lines += [
        "",
        "## The earlier target (SIRL >= 90 %)",
        "",
        f"SIRL >= {100 * GOAL_SIRL:.0f} % alignment on every initial goal with AltSuggest "
        "cases, and above Euclidean and CosineSim, judged on the AltSuggest cases "
        "(NO_SAFE_GOAL a failure), on the offered states and on the choice states:",
        "",
        "| panel | AltSuggest | offered | choice |",
        "|---|---|---|---|",
    ]
    for pres in (ind, tea):
        cells = [
            "met" if pres[k]["all_met"] else "not met"
            for k in ("goal", "goal_offered", "goal_choice")
        ]
        lines.append(f"| {pres['label']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## How much the panel decides",
        "",
        "The alignment is the share of annotators who accept what a measure proposes, so it "
        "is set by the simulated panel as much as by SALT. The same decisions re-scored with "
        "each panel redrawn at other median tolerances (same seed, other draws unchanged), "
        "choice alignment (%) per measure:",
    ]
    for pres in (ind, tea):
        cases = [
            (i, r)
            for i, by_req in pres["per_goal"].items()
            for r, by_m in by_req.items()
            if by_m[measures[0]]["choice"]["n"] > 0
        ]
        lines += [
            "",
            f"{pres['label'][0].upper()}{pres['label'][1:]}:",
            "",
            "| median tolerance | " + " | ".join(f"{i} / {r}" for i, r in cases) + " |",
            "|---|" + "---|" * len(cases),
        ]
        for t, by_i in pres["sensitivity"].items():
            cells = [
                " / ".join(f"{m[:3]} {_pct(by_i[i][r][m]['choice'])}" for m in measures)
                for i, r in cases
            ]
            shipped = float(t) == float(pres["generator"].get("tolerance_median", -1))
            lines.append(f"| {t}{' (shipped)' if shipped else ''} | " + " | ".join(cells) + " |")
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
