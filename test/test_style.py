"""Style is part of the build: ruff (PEP 8 at line length 99, PEP 257 docstrings) must pass."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREES = ["salt_ros", "test", "bench", "tools", "launch"]


def _ruff(*args):
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args, *TREES], cwd=ROOT, capture_output=True, text=True
    )


def test_ruff_check():
    out = _ruff("check", "--no-cache")
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_format():
    out = _ruff("format", "--check", "--no-cache")
    assert out.returncode == 0, out.stdout + out.stderr


def test_core_library_never_imports_rclpy():
    # The ROS side is salt_ros/nodes/ and the session script; everything else is core.
    import re

    imports = re.compile(r"^\s*(import|from)\s+(rclpy|salt_msgs|std_msgs|diagnostic_msgs)\b", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "salt_ros").rglob("*.py")
        if "nodes" not in p.parts
        and p.name not in ("session.py", "replay.py")
        and imports.search(p.read_text())
    ]
    assert offenders == []
