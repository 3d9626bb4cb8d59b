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
    # The ROS side is salt_ros/ros/; everything else is the core library.
    import re

    imports = re.compile(r"^\s*(import|from)\s+(rclpy|salt_msgs|std_msgs|diagnostic_msgs)\b", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "salt_ros").rglob("*.py")
        if "ros" not in p.relative_to(ROOT / "salt_ros").parts and imports.search(p.read_text())
    ]
    assert offenders == []


# The layers, bottom to top: a module may import its own layer and the layers below it only.
LAYERS = [
    "core",
    "envs",
    "experts",
    "rollouts",
    "tasks",  # the task registry
    "similarity",
    "learning",
    "safety",
    "evaluation",
    "demo pipeline",  # offline commands
    "ros",
]
RANK = {pkg: i for i, line in enumerate(LAYERS) for pkg in line.split()}


def salt_imports(path):
    """(line, imported salt_ros package) for every salt_ros import in a file, lazy ones too."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "salt_ros" and len(parts) > 1:
                yield node.lineno, parts[1]


def test_every_module_belongs_to_a_layer_and_imports_point_down():
    up = []
    for path in sorted((ROOT / "salt_ros").rglob("*.py")):
        rel = path.relative_to(ROOT / "salt_ros")
        own = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        if own == "__init__":
            continue
        assert own in RANK, f"salt_ros/{rel} is in no layer of LAYERS"
        for line, pkg in salt_imports(path):
            assert pkg in RANK, f"salt_ros/{rel}:{line} imports salt_ros.{pkg}, in no layer"
            if RANK[pkg] > RANK[own]:
                up.append(f"salt_ros/{rel}:{line} ({own}) imports salt_ros.{pkg}")
    assert up == [], "imports that point up:\n" + "\n".join(up)


def test_the_layer_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from salt_ros.ros.client import GraphClient\n")
    assert list(salt_imports(bad)) == [(2, "ros")] and RANK["ros"] > RANK["core"]


def test_the_equivalent_mutants_file_names_mutated_modules_with_reasons():
    import tomllib

    import yaml

    entries = yaml.safe_load((ROOT / "test/mutation_equivalent.yaml").read_text())
    mutated = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]["only_mutate"]
    modules = {m[: -len(".py")].replace("/", ".") for m in mutated}
    for name, reason in entries.items():
        assert any(name.startswith(m + ".") for m in modules), name
        assert "__mutmut_" in name and isinstance(reason, str) and len(reason) > 10, name


def task_branches(path, names):
    """(line, text) of every comparison with a task's or environment's name, or of a task's
    ``rollouts`` (its kind is asked through ``dispatch``, never compared)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        consts = [
            c.value
            for side in sides
            for c in (side.elts if isinstance(side, ast.Tuple | ast.List | ast.Set) else [side])
            if isinstance(c, ast.Constant) and isinstance(c.value, str)
        ]
        attrs = [s.attr for s in sides if isinstance(s, ast.Attribute)]
        if set(consts) & names or "rollouts" in attrs:
            yield node.lineno, ast.unparse(node)


def test_no_module_outside_the_task_definitions_branches_on_which_task_it_is():
    from salt_ros.tasks import TASKS

    names = set(TASKS) | {t.env_name for t in TASKS.values()}
    found = [
        f"salt_ros/{path.relative_to(ROOT / 'salt_ros')}:{line}: {text}"
        for path in sorted((ROOT / "salt_ros").rglob("*.py"))
        if path.name != "tasks.py"
        for line, text in task_branches(path, names)
    ]
    assert found == []


def test_the_task_branch_check_sees_a_branch(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "if task.rollouts == 'pool':\n    pass\n"
        "if args.task == 'manip':\n    pass\n"
        "x = env.name in ('dubins', 'other')\n"
        "y = cfg['episodes'] == 'store'\n"
    )
    lines = [line for line, _ in task_branches(bad, {"manip", "nav", "dubins", "robosuite"})]
    assert lines == [1, 3, 5]
