"""Timestamps of a decision's hops across processes (``bench/graph_latency.py --trace``).

With ``SALT_TRACE_DIR`` set when a process starts, :func:`point` appends a line
``<CLOCK_MONOTONIC ns> <name>`` to ``<dir>/<pid>.txt``; unset (the default) it costs a global
lookup and a comparison. ``CLOCK_MONOTONIC`` is one clock for every process of a host, so the
points of one request line up across the client, the filter, the monitor and the executor:
:func:`hops` splits the merged points at each client publication and gives the median time
between consecutive points, which says which hop (transport, a thread hand-off, a node's own
work) the latency is made of.
"""

from __future__ import annotations

import collections
import os
import statistics
import time
from pathlib import Path

ENV = "SALT_TRACE_DIR"
#: The point that starts a request's span (the client's publication).
START = "client_publish"

_dir = os.environ.get(ENV)
_file = open(Path(_dir) / f"{os.getpid()}.txt", "a", buffering=1) if _dir else None  # noqa: SIM115


def point(name: str) -> None:
    """Record that this process reached ``name`` now (only while tracing)."""
    if _file is not None:
        _file.write(f"{time.monotonic_ns()} {name}\n")


def read(folder: Path) -> list[tuple[int, str]]:
    """Every process's points in ``folder``, in time order."""
    out = []
    for f in Path(folder).glob("*.txt"):
        for line in f.read_text().splitlines():
            t, _, name = line.partition(" ")
            if name:
                out.append((int(t), name))
    return sorted(out)


def hops(points: list[tuple[int, str]], skip: int = 0) -> dict:
    """Median ms between consecutive points of each request (the first ``skip`` left out).

    A request's span runs from one ``client_publish`` to the next; within it each name counts
    once (its first time). Returns ``{"n": requests, "total_ms": median span end - start,
    "hops": [(from, to, median ms, share of spans that have this pair)]}``, the pairs in the
    order of the most common sequence.
    """
    spans: list[list[tuple[int, str]]] = []
    for t, name in points:
        if name == START:
            spans.append([])
        if spans:
            spans[-1].append((t, name))
    spans = spans[skip:]
    gaps: dict[tuple[str, str], list[float]] = collections.defaultdict(list)
    orders: collections.Counter = collections.Counter()
    totals = []
    for span in spans:
        seen, seq = set(), []
        for t, name in span:
            if name not in seen:
                seen.add(name)
                seq.append((t, name))
        orders[tuple(n for _, n in seq)] += 1
        totals.append(1e-6 * (seq[-1][0] - seq[0][0]))
        for (t0, a), (t1, b) in zip(seq, seq[1:], strict=False):
            gaps[(a, b)].append(1e-6 * (t1 - t0))
    if not spans:
        return {"n": 0, "total_ms": float("nan"), "hops": []}
    common = orders.most_common(1)[0][0]
    rows = [
        (a, b, statistics.median(gaps[(a, b)]), len(gaps[(a, b)]) / len(spans))
        for a, b in zip(common, common[1:], strict=False)
    ]
    return {"n": len(spans), "total_ms": statistics.median(totals), "hops": rows}
