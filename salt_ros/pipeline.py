"""The whole offline SALT pipeline of a task, stage by stage, from one config.

    python -m salt_ros.pipeline [--task nav|manip] [--stages ...] [--config ...] [--set k=v ...]

nav: expert grid solve -> demonstrations -> BC policy -> value (both solvers) -> Table I -> report.
manip: expert demonstrations -> BC policy -> value (both solvers) -> Table I.
Each stage is also its own command (docs/nav/README.md, docs/manip/README.md); this runs the
task's stages (``salt_ros.tasks``) in order. The config defaults to the task's own.
"""

from __future__ import annotations

import importlib

from salt_ros.core.config import load_stage_config, stage_parser
from salt_ros.tasks import TASKS, get_task

#: Extra arguments of a stage that runs a module with a fixed setting (navigation trains each
#: value solver on its own rollouts, so each is a stage; the tabletop's share one recording).
STAGE_ARGS = {
    "value_uniform": ["--uniform"],
    "value_rollout": ["--solvers", "rollout"],
    "value_rarl": ["--solvers", "rarl"],
}


def main(argv: list[str] | None = None) -> None:
    """Command line: run the selected stages of a task (default: all) in order."""
    ap = stage_parser(__doc__)
    ap.add_argument("--task", choices=sorted(TASKS), default="nav")
    ap.add_argument("--stages", nargs="*", default=None, help="default: all of the task's")
    ap.set_defaults(config=None)
    args = ap.parse_args(argv)
    task = get_task(args.task)
    stages = dict(task.stages)
    chosen = args.stages if args.stages is not None else list(stages)
    unknown = [s for s in chosen if s not in stages]
    if unknown:
        ap.error(f"task {task.name} has no stage {unknown}; its stages: {list(stages)}")
    args.config = args.config or task.offline_config
    load_stage_config(args)  # fail early on a bad config; also sets threads
    for stage in chosen:
        print(f"== {task.name} stage {stage}", flush=True)
        module = importlib.import_module(stages[stage])
        extra = STAGE_ARGS.get(stage, []) + (["--set", *args.set] if args.set else [])
        module.main(["--config", args.config, *extra])


if __name__ == "__main__":
    main()
