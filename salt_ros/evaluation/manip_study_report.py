"""The value study's report: Markdown and plots of a payload of :mod:`.manip_study`.

The study computes (``manip_study.summary``: every rate, reference run, choice and paired
gap); this module only writes what it computed, so the report can be written again from its
JSON (``python -m salt_ros.evaluation.manip_study_report``) without the episodes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from salt_ros.core.metrics import wilson
from salt_ros.evaluation.manip_study import SIGN_FITS, comparison_n, ship_states


def plot(rows: list[dict], never_f1: float, path: Path) -> None:
    """F1 against training episodes; F1 per state and loss at the largest n (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
    for kind, state, loss, style in (
        ("salt", "20D", "huber (m)", "o-"),
        ("salt", "20D", "logistic (sign)", "^-"),
        ("salt", "20D", "logistic (sign), unbounded", "v-"),
        ("rewardsum", "20D", "mse (return)", "s--"),
        ("reference", "20D", "gradient-boosted trees (starts)", "d-."),
    ):
        pts = sorted(
            (r["n"], r["f1"])
            for r in rows
            if (r["kind"], r["state"], r["loss"]) == (kind, state, loss)
        )
        if pts:
            a.plot(*zip(*pts, strict=True), style, label=f"{kind}, {state}, {loss}")
        chosen = sorted(
            (r["n"], r["f1_chosen"])
            for r in rows
            if (r["kind"], r["state"], r["loss"]) == (kind, state, loss)
        )
        if chosen and (kind, loss) == ("salt", "huber (m)"):
            a.plot(
                *zip(*chosen, strict=True),
                "o:",
                color="tab:blue",
                alpha=0.6,
                label=f"{kind}, {state}, {loss}, threshold from validation",
            )
    a.axhline(never_f1, color="grey", ls=":", label="never flag")
    a.set_xscale("log")
    a.set_xlabel("training episodes")
    a.set_ylabel("F1 on the 1,000 test starts")
    a.set_title("data")
    a.legend(fontsize=8)
    n_max = comparison_n(rows)
    top = [r for r in rows if r["n"] == n_max and r["kind"] != "reference"]
    labels = [f"{r['kind']}\n{r['state']}\n{r['loss']}" for r in top]
    b.barh(
        range(len(top)),
        [r["f1"] for r in top],
        color=["tab:blue" if r["kind"] == "salt" else "tab:orange" for r in top],
    )
    b.axvline(never_f1, color="grey", ls=":")
    b.set_yticks(range(len(top)), labels, fontsize=6)
    b.set_xlabel("test F1")
    b.set_xlim(0.5, 1.0)
    b.set_title(f"state and loss, {n_max} training episodes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _share(k: int, n: int) -> str:
    if n == 0:
        return "0 of 0"
    lo, hi = wilson(k, n)
    return f"{k} of {n} ({100 * k / n:.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"


def plot_probe(p: dict, path: Path) -> None:
    """One row per start, one column per posture (the start's own first): the outcome."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    rows = sorted(
        (s for s in p["per_start"] if len(s["outcomes"]) > 1),
        key=lambda s: (len(set(s["outcomes"])) > 1, s["outcomes"][0]),
    )
    cols = ["own"] + [f"{a:+.1f} rad" for a in p["amplitudes"]]
    grid = np.full((len(rows), len(cols)), np.nan)
    for i, s in enumerate(rows):
        for a, o in zip(s["postures"], s["outcomes"], strict=True):
            grid[i, 0 if a == 0.0 else 1 + p["amplitudes"].index(a)] = o
    fig, ax = plt.subplots(figsize=(4.5, 7))
    cmap = ListedColormap(["tab:green", "tab:red", "tab:orange"])
    ax.imshow(grid, aspect="auto", cmap=cmap, vmin=-0.5, vmax=2.5, interpolation="nearest")
    ax.set_xticks(range(len(cols)), cols, rotation=45, fontsize=8)
    ax.set_ylabel("start (sorted; changed outcomes at the bottom)")
    ax.set_title(
        "outcome by elbow posture, same 20D state\ngreen lifted, red failed, orange timed out",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def probe_lines(cfg: dict, p: dict) -> list[str]:
    """The probe's section of the report."""
    n = p["with_other_postures"]
    fails = n - p["nominal_success"]
    return [
        "## The joint hypothesis, directly: other elbow postures, the same 20D state",
        "",
        f"{p['starts']} fresh deployment starts (seeds {cfg['study']['probe_seed_base']:,} + k, "
        f"goal k % 3); for {n} of them other postures were found by moving the arm along the "
        f"null space of its end-effector Jacobian by {p['amplitudes']} rad and restoring the "
        f"end-effector pose (20D states equal within {p['max_state_gap']:.1e}), each run with "
        f"the policy to the horizon ({p['episodes']} episodes). The deployment's joint noise "
        "moves the end effector too, which the 20D state shows; what the state hides is the "
        "null-space (elbow) posture and the joints' velocities (zero at a start), so this is "
        "the variation the joint hypothesis is about.",
        "",
        f"- Success (lifted, against failed or timed out) changed with the posture alone from "
        f"{_share(p['success_changed'], n)} starts; any outcome from "
        f"{_share(p['outcome_changed'], n)}.",
        f"- Of the {p['other_postures']} other postures, "
        f"{_share(p['other_postures'] - p['other_postures_agreeing'], p['other_postures'])} "
        "end otherwise than the start's own posture (success or not).",
        f"- The own posture lifts from {p['nominal_success']} of the {n} starts; another "
        f"posture lifts from {_share(p['failing_starts_rescued'], fails)} of the failing ones "
        f"and fails from {_share(p['succeeding_starts_broken'], p['nominal_success'])} of the "
        "succeeding ones.",
        "",
        "![probe](value_study_probe.png)",
        "",
    ]


def write_report(cfg: dict, payload: dict, out: Path) -> dict:
    """The JSON, the PNGs and the Markdown report of ``payload`` (the runs' part if they ran)."""
    out.mkdir(parents=True, exist_ok=True)
    md = [
        "# What the manipulation value needs (generated by `python -m "
        "salt_ros.evaluation.manip_study`)",
        "",
    ]
    if payload["status"]:
        md += [f"**Status**: {payload['status']}", ""]
    if "never_flag" in payload:
        plot(
            payload["rows"] + payload["reference"],
            payload["never_flag"]["f1"],
            out / "value_study.png",
        )
        md += run_lines(cfg, payload)
    if payload["probe"]:
        plot_probe(payload["probe"], out / "value_study_probe.png")
        md += probe_lines(cfg, payload["probe"])
    (out / "value_study.json").write_text(json.dumps(payload, indent=1, default=float))
    (out / "value_study.md").write_text("\n".join(md) + "\n")
    return payload


def run_lines(cfg: dict, p: dict) -> list[str]:
    """The runs' sections of the report (``p``: :func:`.manip_study.summary`'s payload)."""
    rows, results, never, split = p["rows"], p["runs"], p["never_flag"], p["split"]
    n_max = comparison_n(rows)
    by_key = {r["key"]: r for r in results}

    def table(sel) -> list[str]:
        lines = [
            "| model | state | loss | training episodes | F1 (V <= 0) | F1 (threshold from "
            "validation) | FSR % | FFR % | failure recall | flag precision |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sel:
            lines.append(
                f"| {r['kind']} | {r['state']} | {r['loss']} | {r['n']} | {r['f1']:.3f} | "
                f"{r['f1_chosen']:.3f} | {r['fsr']:.1f} | {r['ffr']:.1f} | {r['recall']:.2f} | "
                f"{r['precision']:.2f} |"
            )
        return lines

    first_val, last_val = p["validation_episodes"]
    md = [
        f"Data: {p['episodes']} recorded deployment episodes (seeds 5,000,000 + i, goal "
        f"i % 3; objects +-4 cm, the arm's joints with 0.25 rad of noise, the shipped BC policy, "
        f"horizon 500). Test: episodes 0-{split['test'] - 1}, "
        f"{p['test_failed_pct']:.1f} % of which fail; no run trains on them or chooses anything "
        "on them. "
        f"Validation: episodes {first_val}-{last_val} "
        f"(early stopping, thresholds chosen on data). Training: the next "
        f"{split['train']}. "
        f"F1 has success as the positive class (Table I's); on the test starts 'never flag' "
        f"scores {never['f1']:.3f}, and an F1 there has a standard error of about "
        f"{p['never_flag_stderr']:.3f}. "
        "Figures are from one training seed each.",
        "",
        "![value study](value_study.png)",
        "",
        "## Data: the values against the number of training episodes",
        "",
        *table(
            sorted(
                (
                    r
                    for r in rows
                    if r["state"] == "20D"
                    and r["loss"] in ("huber (m)", "mse (return)", *SIGN_FITS)
                ),
                key=lambda r: (r["kind"] != "salt", r["loss"], r["n"]),
            )
        ),
        "",
        "### A non-value reference: how far the start state predicts the outcome",
        "",
        "Gradient-boosted trees (scikit-learn's `HistGradientBoostingClassifier`, 300 "
        "rounds, early stopping on a tenth of its data) trained on the training episodes' "
        "start states and outcomes alone, one row per episode; F1 at probability 1/2 (the "
        "'V <= 0' column) and at the threshold chosen on validation. Another learner family on "
        "the same episodes: where it stops too, the limit is the data or the state, not the "
        "value's network or loss.",
        "",
        *table(list(p["reference"])),
        "",
        f"## State and loss at {n_max} training episodes",
        "",
        *table([r for r in rows if r["n"] == n_max]),
        "",
    ]
    best, shipped = by_key[p["chosen"]["best"]], by_key[p["chosen"]["shipped"]]
    gaps = p["paired_gaps"]

    def said(r: dict) -> str:
        b = r["run"]
        return (
            f"{b['state']}, {b['loss']}, {b['n']} training episodes (run `{r['key']}`, "
            f"validation F1 {r['validation_fixed']['f1']:.3f}); on the test starts F1 "
            f"{r['test_fixed']['f1']:.3f}, failure recall "
            f"{r['test_fixed']['failure_recall']:.2f}, flag precision "
            f"{r['test_fixed']['flag_precision']:.2f}"
        )

    md += ["## The value chosen on validation", ""]
    md.append(f"Among all SALT runs, the best validation F1 at V <= 0 is {said(best)}.")
    if shipped is not best:
        md.append(
            f"Among the runs on the states the graph's bridge publishes today "
            f"({', '.join(ship_states(cfg))}; `study.ship_states`), it is {said(shipped)}: "
            "`--export FILE` ships this one."
        )
    else:
        md.append("`--export FILE` ships it.")
    md.append("")
    if gaps:
        sb = shipped["run"]
        md += [
            f"Paired comparison on the same {split['test']} test starts against "
            f"the shipped run ({sb['state']}, {sb['loss']}, {sb['n']}): test-F1 gap and its "
            "95 % paired-bootstrap interval (2,000 resamples of the starts; one training seed "
            "per run, so seed-to-seed spread is not in the interval).",
            "",
            "| run | state | loss | training episodes | F1 gap | 95 % CI |",
            "|---|---|---|---|---|---|",
        ]
        for g in gaps:
            r = g["run"]
            md.append(
                f"| {r['kind']} | {r['state']} | {r['loss']} | {r['n']} | {g['gap']:+.3f} | "
                f"{g['ci'][0]:+.3f} to {g['ci'][1]:+.3f} |"
            )
        md.append("")
    return md


def main(argv: list[str] | None = None) -> None:
    """Write the report again from its JSON (the study's settings from ``--config``)."""
    import argparse

    from salt_ros.core.config import load_config

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="params/manip_offline.yaml")
    ap.add_argument("--json", default="docs/manip/value_study.json")
    ap.add_argument("--out", default=None, help="default: the JSON's folder")
    args = ap.parse_args(argv)
    payload = json.loads(Path(args.json).read_text())
    write_report(load_config(args.config), payload, Path(args.out or Path(args.json).parent))


if __name__ == "__main__":
    main()
