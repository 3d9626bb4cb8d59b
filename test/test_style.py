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


def test_the_equivalent_mutants_file_names_mutated_modules_with_reasons():
    import tomllib

    import yaml

    entries = yaml.safe_load((ROOT / "test/mutation_equivalent.yaml").read_text())
    mutated = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]["only_mutate"]
    modules = {m[: -len(".py")].replace("/", ".") for m in mutated}
    for name, reason in entries.items():
        assert any(name.startswith(m + ".") for m in modules), name
        assert "__mutmut_" in name and isinstance(reason, str) and len(reason) > 10, name
