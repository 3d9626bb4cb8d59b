"""The ROS developer's workspace flow: the repository in src/ of a colcon workspace.

Protects what `colcon build` and `ros2 run` need: both packages found (salt_msgs is nested in
msg_defs/), salt_msgs built before salt_ros, the launch files and params installed, and every
node executable of the install space starting from the ament index's prefix and stopping
cleanly on SIGINT (tools/workspace_check.sh, tools/workspace_probe.py). About 45 s here: the
colcon build of both packages is most of it; the pinned colcon from PyPI is installed once into
build/colcon-pypi/.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)


@pytest.fixture(scope="module")
def workspace():
    """Run the whole check once, keeping the built workspace for the tests below."""
    env = {**os.environ, "KEEP_WS": "1", "ROS_DOMAIN_ID": str(20 + os.getpid() % 40)}
    proc = subprocess.run(
        [str(REPO / "tools" / "workspace_check.sh"), str(VENV)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    out = proc.stdout + proc.stderr
    kept = re.search(r"^workspace: (\S+)$", out, re.M)
    yield proc.returncode, out, Path(kept.group(1)) if kept else None
    if kept:
        shutil.rmtree(kept.group(1), ignore_errors=True)


def test_workspace_builds_and_every_node_runs(workspace):
    code, out, _ = workspace
    assert code == 0, out[-6000:]
    assert "colcon list, with colcon_defaults.yaml: salt_msgs salt_ros" in out
    for node in ("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"):
        assert re.search(rf"^  {node} +ok ", out, re.M), out[-4000:]
    assert "workspace check: OK" in out


def test_probe_fails_on_a_broken_install(workspace):
    """The probe is not vacuous: a launch file missing from share/ fails it."""
    _, out, tmp = workspace
    ws = tmp / "ws" if tmp else None
    assert ws and (ws / "install" / "salt_ros").is_dir(), out[-3000:]  # built, at least
    launch = ws / "install" / "salt_ros" / "share" / "salt_ros" / "launch"
    victim = sorted(launch.glob("*.launch.py"))[0]
    victim.unlink()
    env = {
        **os.environ,
        "AMENT_PREFIX_PATH": f"{ws / 'install' / 'salt_ros'}:{ws / 'install' / 'salt_msgs'}",
        "PYTHONPATH": os.pathsep.join(
            str(p) for p in sorted((ws / "install").glob("*/lib/python3*/site-packages"))
        ),
    }
    proc = subprocess.run(
        [
            sys.executable,
            str(ws / "src" / "salt_ros" / "tools" / "workspace_probe.py"),
            "--install",
            str(ws / "install"),
            "--src",
            str(ws / "src" / "salt_ros"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "share/salt_ros/launch" in proc.stderr
