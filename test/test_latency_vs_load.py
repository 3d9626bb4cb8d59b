"""tools/latency_vs_load.py: the runs it reads, the counts it prints and the plot it writes."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "latency_vs_load.py"


def _tool():
    spec = importlib.util.spec_from_file_location("latency_vs_load", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _result(path: Path, layout: str, pp_idle: float, p50: float, p99: float, svc=None) -> Path:
    d = {
        "ping_pong": {"n": 300, "p50_ms": pp_idle / 2, "p99_ms": pp_idle},
        "ping_pong_idle": {"n": 300, "p50_ms": pp_idle, "p99_ms": 2 * pp_idle},
        "executing": {"n": 300, "p50_ms": p50, "p99_ms": p99, "statuses": {"0": 300}},
        "processes": layout,
    }
    if svc is not None:  # (back to back, after idling)
        d["service"] = {"n": 300, "p50_ms": svc[0], "p99_ms": 2 * svc[0]}
        d["service_idle"] = {"n": 300, "p50_ms": svc[1], "p99_ms": 2 * svc[1]}
    path.write_text(json.dumps(d))
    return path


def test_the_table_counts_the_runs_that_meet_each_requirement(tmp_path):
    files = [
        _result(tmp_path / "a.json", "separate", 0.5, 4.0, 9.0),
        _result(tmp_path / "b.json", "separate", 1.5, 7.5, 21.0),
        _result(tmp_path / "c.json", "composed", 1.0, 5.0, 12.0),
    ]
    (tmp_path / "rates.json").write_text(json.dumps({"ping_pong": {}, "rates": []}))
    tool = _tool()
    rows = tool.load([*files, tmp_path / "rates.json"])
    assert [r["file"] for r in rows] == ["a.json", "b.json", "c.json"]  # no executing phase: out
    text = tool.table(rows)
    assert "- separate: p50 <= 5 ms in 1 of 2 runs, p99 <= 20 ms in 1 of 2" in text
    assert "- composed: p50 <= 5 ms in 1 of 1 runs, p99 <= 20 ms in 1 of 1" in text  # at the limit
    assert "| b.json | separate | 0.75 / 1.50 ms | nan / nan ms | 7.50 / 21.00 ms |" in text
    assert "service round trip, median" not in text  # none of these runs measured it


def test_the_service_round_trip_ratio_counts_only_the_runs_that_measured_it(tmp_path):
    files = [
        _result(tmp_path / "a.json", "separate", 0.5, 6.0, 9.0, svc=(1.0, 2.0)),
        _result(tmp_path / "b.json", "separate", 0.5, 9.0, 9.0, svc=(1.5, 3.0)),
        _result(tmp_path / "c.json", "separate", 0.5, 100.0, 9.0),
    ]
    tool = _tool()
    text = tool.table(tool.load(files))
    assert "| a.json | separate | 0.25 / 0.50 ms | 1.00 / 2.00 ms | 6.00 / 9.00 ms |" in text
    assert "median 6.0x back to back and 3.0x after idling (2 runs)" in text


def test_the_command_writes_its_plot(tmp_path):
    res = _result(tmp_path / "r.json", "composed", 0.6, 3.2, 6.0)
    png = tmp_path / "out" / "load.png"
    r = subprocess.run(
        [sys.executable, str(TOOL), str(res), "--png", str(png)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "composed: p50 <= 5 ms in 1 of 1 runs" in r.stdout
