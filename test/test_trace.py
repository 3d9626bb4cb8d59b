"""salt_ros.ros.trace: points written only while tracing, and hops read back from them."""

import os
import subprocess
import sys

import pytest

from salt_ros.ros import trace

WRITE = "from salt_ros.ros import trace; trace.point('client_publish'); trace.point('x')"


def test_points_are_written_only_while_tracing(tmp_path):
    env = {**os.environ, trace.ENV: str(tmp_path)}
    subprocess.run([sys.executable, "-c", WRITE], env=env, check=True)
    points = trace.read(tmp_path)
    assert [n for _, n in points] == ["client_publish", "x"]
    assert points[0][0] <= points[1][0]
    off = tmp_path / "off"
    off.mkdir()
    env = {k: v for k, v in os.environ.items() if k != trace.ENV}
    subprocess.run([sys.executable, "-c", WRITE], env=env, check=True, cwd=off)
    assert list(off.iterdir()) == []


def test_hops_are_medians_between_consecutive_points():
    ms = 1_000_000
    points = []
    for i, (a, b) in enumerate([(1, 2), (3, 4), (5, 6), (100, 100)]):
        t = 1000 * ms * i
        # two processes' points, interleaved in time; "b" repeats (only its first counts)
        points += [(t, "client_publish"), (t + a * ms, "b"), (t + (a + b) * ms, "c")]
        points += [(t + (a + b + 1) * ms, "b")]
    h = trace.hops(sorted(points), skip=0)
    assert h["n"] == 4
    (p1, p2) = h["hops"]
    assert p1[:2] == ("client_publish", "b") and p1[2] == pytest.approx(4.0)  # 1, 3, 5, 100
    assert p2[:2] == ("b", "c") and p2[2] == pytest.approx(5.0)  # 2, 4, 6, 100
    assert p1[3] == 1.0
    assert h["total_ms"] == pytest.approx(9.0)  # spans 3, 7, 11, 200
    skipped = trace.hops(sorted(points), skip=3)
    assert skipped["n"] == 1 and skipped["hops"][0][2] == pytest.approx(100.0)


def test_no_requests_no_hops():
    assert trace.hops([(1, "b"), (2, "c")])["n"] == 0
