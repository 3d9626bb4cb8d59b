"""The calibration report: the Markdown and the plot of a calibration result.

:mod:`salt_ros.evaluation.calibrate` computes; this module only writes.
"""

from __future__ import annotations

import math
from pathlib import Path

from salt_ros.core.calibration import guarantee_text


def _pct(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.2f} %"


def format_report(result: dict) -> str:
    """The calibration report (Markdown)."""
    a, b, t = result["approve"], result["suggest"], result["test"]
    lines = [
        f"Calibration of `{result['value_file']}` ({result['env']}): "
        f"{guarantee_text(a['alpha'], a['delta'], result.get('joint_delta'))} "
        f"(Clopper-Pearson, {a['method'].replace('_', '-')}). The suggestion bound assumes "
        "that whether a person accepts a suggestion does not depend on its outcome.",
        "",
        "| operating point | tau | calibration goals | approved | failed | bound | rollouts |",
        "|---|---|---|---|---|---|---|",
        f"| (a) approve a request | {a['tau']} | {a['n']} | {a['approved']} | {a['failures']} | "
        f"{_pct(a['bound'])} | {a['rollouts']} |",
        f"| (b) suggest an alternative | {b['tau']} | {b['n']} rejected | {b['approved']} | "
        f"{b['failures']} | {_pct(b['bound'])} | {b['rollouts']} |",
        "",
        f"At least {result['min_approved']} approved goals without a failure are needed to "
        "certify at all.",
        "",
        "Test on fresh seeds:",
        "",
        "| | measured failure rate | 95 % CI | n |",
        "|---|---|---|---|",
        f"| approved requests | {_pct(t['approve']['rate'])} | "
        f"{_pct(t['approve']['ci'][0])} - {_pct(t['approve']['ci'][1])} | {t['approve']['n']} |",
        f"| accepted suggestions | {_pct(t['suggest']['rate'])} | "
        f"{_pct(t['suggest']['ci'][0])} - {_pct(t['suggest']['ci'][1])} | {t['suggest']['n']} |",
        "",
        f"- Truly feasible requests approved: {_pct(t['approve']['approved_of_feasible'])} "
        f"({t['approve']['feasible']} of {t['approve']['requests']} requests feasible).",
        f"- Rejected requests given a suggestion: {_pct(t['suggest']['suggested_of_rejected'])}; "
        f"of those where some goal is truly feasible ({t['suggest']['feasible_somewhere']} of "
        f"{t['suggest']['rejected']}): {_pct(t['suggest']['suggested_of_feasible_somewhere'])}.",
        f"- Median distance of a suggestion from its request: "
        f"{t['suggest']['median_distance']:.3f}.",
        f"- Rollouts in all: {result['rollouts']} ({result['seconds']:.0f} s).",
    ]
    if b.get("curve"):
        lines += [
            "",
            "(b) on the calibration draws, at each threshold the fixed sequence tested:",
            "",
            "| tau_b | suggestions | failed | bound | rejected requests with a suggestion |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['tau']} | {r['made']} | {r['failures']} | {_pct(r['bound'])} | "
            f"{_pct(r['suggested_of_rejected'])} |"
            for r in b["curve"]
            if r["made"]  # thresholds at which nothing is suggested say nothing
        ]
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> None:
    """Failure bound and availability against tau: (a) approvals, (b) suggestions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2))
    curve = result["test"]["curve_approve"]
    taus = [r["tau"] for r in curve]
    ax.plot(taus, [100 * r["bound"] for r in curve], label="failure bound of approvals (test)")
    ax.plot(taus, [100 * r["availability"] for r in curve], label="feasible requests approved")
    ax.axhline(100 * result["approve"]["alpha"], color="grey", ls=":", label="alpha")
    if result["approve"]["tau"] is not None:
        ax.axvline(result["approve"]["tau"], color="k", ls="--", label="calibrated tau_a")
    ax.set_xlabel("approval threshold tau_a (V <= tau_a approved)")
    ax.set_title("(a) approving a request")
    curve_b = result["suggest"].get("curve", [])
    if curve_b:
        tb = [r["tau"] for r in curve_b]
        bx.plot(tb, [100 * r["bound"] for r in curve_b], "o-", label="failure bound (calibration)")
        bx.plot(
            tb,
            [100 * r["suggested_of_rejected"] for r in curve_b],
            "s-",
            label="rejected requests with a suggestion",
        )
    bx.axhline(100 * result["suggest"]["alpha"], color="grey", ls=":", label="alpha")
    if result["suggest"]["tau"] is not None:
        bx.axvline(result["suggest"]["tau"], color="k", ls="--", label="calibrated tau_b")
    bx.set_xlabel("suggestion threshold tau_b (thresholds the fixed sequence tested)")
    bx.set_title("(b) executing a suggestion")
    for a in (ax, bx):
        a.set_ylabel("%")
        a.set_yscale("symlog", linthresh=1.0)
        a.set_ylim(0, 105)
        a.legend(fontsize=8)
    fig.suptitle(f"Calibration trade-off ({result['env']}, {result['value_file']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
