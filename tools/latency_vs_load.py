"""Decision latency against the host's own round trip, from runs of bench/graph_latency.py.

Each result file of ``bench/graph_latency.py --phases executing`` holds the executing phase's
p50 and p99 and the DDS ping-pong of the same run, back to back and after 10 ms of idling (and,
from 2026-12-25 on, the bare service round trip, the same two ways).
This plots the decision's p50 and p99 against the ping-pong after idling (the wake a node of
the graph pays before its turn), one point per run and one colour per layout, with the
required 5 ms and 20 ms, and prints the runs as a Markdown table.

    .venv/bin/python tools/latency_vs_load.py RESULT.json [...] --png docs/graph_latency_load.png
"""

import argparse
import json
from pathlib import Path

import numpy as np

REQUIRED_P50_MS = 5.0
REQUIRED_P99_MS = 20.0
LAYOUTS = {
    "separate": ("two processes (default)", "tab:blue"),
    "composed": ("filter_with_monitor", "tab:orange"),
}


def load(paths):
    """One row per result file that has an executing phase: layout, ping-pongs, p50, p99."""
    rows = []
    for path in paths:
        d = json.loads(Path(path).read_text())
        ex = d.get("executing")
        if not ex:
            continue
        rows.append(
            {
                "file": Path(path).name,
                "layout": d.get("processes", "separate"),
                "pp": d["ping_pong"]["p50_ms"],
                "pp_idle": d["ping_pong_idle"]["p50_ms"],
                # the bare service round trip (runs from 2026-12-25 on; NaN before)
                "svc": d.get("service", {}).get("p50_ms", float("nan")),
                "svc_idle": d.get("service_idle", {}).get("p50_ms", float("nan")),
                "p50": ex["p50_ms"],
                "p99": ex["p99_ms"],
                "n": ex["n"],
            }
        )
    return rows


def table(rows) -> str:
    """The runs in file order, and per layout how many met each requirement."""
    out = [
        "| run | layout | ping-pong p50, back to back / after idling "
        "| service round trip p50, back to back / after idling | executing p50 / p99 |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['file']} | {r['layout']} | {r['pp']:.2f} / {r['pp_idle']:.2f} ms "
            f"| {r['svc']:.2f} / {r['svc_idle']:.2f} ms | {r['p50']:.2f} / {r['p99']:.2f} ms |"
        )
    out.append("")
    for layout in LAYOUTS:
        sel = [r for r in rows if r["layout"] == layout]
        if not sel:
            continue
        met50 = sum(r["p50"] <= REQUIRED_P50_MS for r in sel)
        met99 = sum(r["p99"] <= REQUIRED_P99_MS for r in sel)
        ratio = np.median([r["p50"] / r["pp_idle"] for r in sel])
        line = (
            f"- {layout}: p50 <= {REQUIRED_P50_MS:g} ms in {met50} of {len(sel)} runs, "
            f"p99 <= {REQUIRED_P99_MS:g} ms in {met99} of {len(sel)}; p50 / ping-pong "
            f"after idling, median {ratio:.1f}x"
        )
        svc = [r for r in sel if np.isfinite(r["svc"])]
        if svc:
            back = np.median([r["p50"] / r["svc"] for r in svc])
            idle = np.median([r["p50"] / r["svc_idle"] for r in svc])
            line += (
                f"; p50 / service round trip, median {back:.1f}x back to back and "
                f"{idle:.1f}x after idling ({len(svc)} runs)"
            )
        out.append(line)
    return "\n".join(out)


def plot(rows, png: Path) -> None:
    """p50 (filled) and p99 (open) against the ping-pong after idling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a50, a99) = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for layout, (label, colour) in LAYOUTS.items():
        sel = [r for r in rows if r["layout"] == layout]
        if not sel:
            continue
        x = [r["pp_idle"] for r in sel]
        a50.scatter(x, [r["p50"] for r in sel], color=colour, label=label)
        a99.scatter(x, [r["p99"] for r in sel], facecolors="none", edgecolors=colour, label=label)
    for ax, req, what in ((a50, REQUIRED_P50_MS, "p50"), (a99, REQUIRED_P99_MS, "p99")):
        ax.axhline(req, color="k", ls="--", lw=1, label=f"required {what} <= {req:g} ms")
        ax.set_xlabel("DDS ping-pong after 10 ms idle, p50 of the same run (ms)")
        ax.set_ylabel(f"decision while executing, {what} (ms)")
        ax.set_ylim(bottom=0)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    a50.set_title("median")
    a99.set_title("99th percentile")
    fig.suptitle("bench/graph_latency.py --phases executing --n 300, one point per run")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> None:
    """Print the table of the given runs and, with --png, write the plot."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="graph_latency.py JSON files")
    ap.add_argument("--png", type=Path, help="write the plot here")
    args = ap.parse_args()
    rows = load(args.results)
    if not rows:
        raise SystemExit("no executing phase in these files")
    print(table(rows))
    if args.png:
        plot(rows, args.png)
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
