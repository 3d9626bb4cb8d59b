"""Everything the README and the Makefile name runs: each Makefile target's module or script,
and every console script the package installs, answers ``--help`` with its usage.

A node's ``--help`` builds the node (so it lists the parameters it really declares) and leaves
without spinning; every parameter the shipped params files set for it must be among them.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NOT_OURS = {"pytest", "pip", "ruff"}  # tools the Makefile runs, not commands of this package


def makefile_commands() -> list[list[str]]:
    """``[-m, module]`` or ``[script.py]`` of every ``$(PY)`` recipe line of the Makefile."""
    out = []
    for line in (ROOT / "Makefile").read_text().splitlines():
        m = re.match(r"\t@?\$\(PY\) (?:-m (\S+)|(\S+\.py))", line)
        if not m:
            continue
        if m.group(1) and m.group(1) not in NOT_OURS:
            out.append(["-m", m.group(1)])
        elif m.group(2):
            out.append([m.group(2)])
    return out


def console_scripts() -> dict[str, str]:
    """Name -> ``module:function`` of every console script in setup.py."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values, strict=True):
                if isinstance(k, ast.Constant) and k.value == "console_scripts":
                    lines = [ast.literal_eval(e) for e in v.elts]
                    return {n.strip(): t.strip() for n, t in (x.split("=") for x in lines)}
    raise AssertionError("setup.py has no console_scripts")


NODES = {
    name for name, target in console_scripts().items() if target.startswith("salt_ros.ros.nodes.")
}


def _help(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*cmd, "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False
    )


def test_the_makefile_names_commands():
    cmds = makefile_commands()
    assert ["-m", "salt_ros.evaluation.table1"] in cmds  # make manip-table1
    assert ["-m", "salt_ros.evaluation.manip_study"] in cmds
    assert len(cmds) >= 20


@pytest.mark.parametrize("cmd", makefile_commands(), ids=" ".join)
def test_every_makefile_command_answers_help(cmd):
    if cmd[0] != "-m":
        assert (ROOT / cmd[0]).is_file(), f"the Makefile runs {cmd[0]}, which does not exist"
    r = _help([sys.executable, *cmd])
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage:" in r.stdout


@pytest.mark.parametrize("name", sorted(set(console_scripts()) - NODES))
def test_every_console_script_answers_help(name):
    r = _help([str(BIN / name)])
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage:" in r.stdout


def _params_for(node: str) -> set[str]:
    """Parameter names the shipped params files set for ``node`` (``/**``: every node's)."""
    names: set[str] = set()

    def flat(d: dict, prefix: str = "") -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                flat(v, f"{prefix}{k}.")
            else:
                names.add(f"{prefix}{k}")

    for f in ("nav_graph.yaml", "manip_graph.yaml"):
        for key, section in yaml.safe_load((ROOT / "params" / f).read_text()).items():
            if key == f"/**/{node}":
                flat(section["ros__parameters"])
    return names


@pytest.mark.graph
@pytest.mark.parametrize("name", sorted(NODES))
def test_every_node_lists_its_declared_parameters_on_help(name, tmp_path, monkeypatch):
    home = tmp_path / "ros_home"
    monkeypatch.setenv("ROS_HOME", str(home))
    before = sorted((ROOT / "bags").iterdir())
    r = _help([str(BIN / name)])
    # Listing parameters changes nothing: no bag file, no default secret made.
    assert sorted((ROOT / "bags").iterdir()) == before
    assert not (home / "salt_ros").exists()
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith(f"usage: ros2 run salt_ros {name}")
    listed = set(re.findall(r"^  (\S+) \(", r.stdout, re.M))
    assert listed, r.stdout
    assert _params_for(name) <= listed, _params_for(name) - listed
    for line in re.findall(r"^  \S+ \(.*\)$", r.stdout, re.M):
        assert ", read-only," in line or ", live," in line, line
    SEEN[name] = listed


SEEN: dict[str, set[str]] = {}


@pytest.mark.graph
def test_every_shared_parameter_is_declared_by_some_node():
    """The params files' ``/**`` section names nothing no node declares (after the above)."""
    if len(SEEN) < len(NODES):
        pytest.skip("runs after the per-node help tests (pytest's order, all selected)")
    shared: set[str] = set()
    for f in ("nav_graph.yaml", "manip_graph.yaml"):
        shared |= set(yaml.safe_load((ROOT / "params" / f).read_text())["/**"]["ros__parameters"])
    assert shared <= set().union(*SEEN.values())
