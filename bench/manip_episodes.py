"""Tabletop deployment episodes per core: the fast control path against robosuite's own step.

The same deployment episodes (objects +-4 cm, the arm's joints with 0.25 rad of noise, the
500-step horizon, the shipped BC policy; seeds ``--seed`` + i, goals cycling over the three
objects) run in this process on two simulators, ``SimConfig(fast_control=False)`` (robosuite's
``MujocoEnv.step``, the code before this benchmark) and ``fast_control=True``
(:class:`salt_ros.envs.robosuite_tabletop.FastControl`), in alternating rounds, so that the
machine's load falls on both alike. One process is one core: the ratio is the speed-up per core
(goal >= 1.5). Every episode is recorded on both and must be identical, bit for bit: the same
outcome, step count, scene states and actions (the run fails otherwise).

    .venv/bin/python bench/manip_episodes.py [--episodes 24] [--rounds 2] [--seed 7000000]
        [--out docs/manip/bench_episodes.txt]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from salt_ros.core.model_store import load_model
from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
from salt_ros.envs.tabletop_spec import TabletopTask
from salt_ros.rollouts.pool import EpisodeTask, run_episode
from salt_ros.tasks import get_task

DEPLOYMENT = {"position_noise": 0.04, "joint_noise": 0.25}  # params/manip_offline.yaml


def main() -> int:
    """Run both, print episodes/s and steps/s per core and the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=24, help="per round and mode")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7_000_000, help="first episode seed")
    ap.add_argument("--out", default=None, help="also write the report here")
    args = ap.parse_args()
    torch.set_num_threads(1)
    env = TabletopTask()
    policy, _ = load_model(get_task("manip").model_dir, "policy.pt", kind="policy")

    def act(x: torch.Tensor) -> np.ndarray:
        with torch.inference_mode():
            return policy(x.unsqueeze(0))[0].numpy()

    modes = {"robosuite step": False, "fast control": True}
    sims = {
        name: TabletopSim(SimConfig(**DEPLOYMENT, fast_control=f)) for name, f in modes.items()
    }
    seconds = {name: 0.0 for name in modes}
    cpu = {name: 0.0 for name in modes}  # this process's CPU time: less noisy than the wall
    steps = {name: 0 for name in modes}
    episodes, different = 0, []
    t_start = time.perf_counter()
    for r in range(args.rounds):
        for i in range(args.episodes):
            k = r * args.episodes + i
            task = EpisodeTask(seed=args.seed + k, goal=k % 3, record=True)
            order = list(modes) if k % 2 == 0 else list(reversed(modes))
            res = {}
            for name in order:
                t0, c0 = time.perf_counter(), time.process_time()
                res[name] = run_episode(sims[name], act, task, env)
                seconds[name] += time.perf_counter() - t0
                cpu[name] += time.process_time() - c0
                steps[name] += res[name].steps
            a, b = res.values()
            same = (
                a.outcome == b.outcome
                and a.steps == b.steps
                and np.array_equal(a.scenes, b.scenes)
                and np.array_equal(a.actions, b.actions)
                and np.array_equal(a.final_scene, b.final_scene)
            )
            if not same:
                different.append(task.seed)
            episodes += 1
            print(
                f"\r{episodes} / {args.rounds * args.episodes} episodes "
                f"({time.perf_counter() - t_start:.0f} s)",
                end="",
                file=sys.stderr,
                flush=True,
            )
    print(file=sys.stderr)
    lines = [
        f"{episodes} deployment episodes per mode ({args.rounds} rounds, seeds {args.seed}.."
        f"{args.seed + episodes - 1}), one process (one core), alternating order:",
    ]
    for name in modes:
        lines.append(
            f"  {name:15s} {episodes / seconds[name]:6.3f} episodes/s  "
            f"{steps[name] / seconds[name]:6.1f} control steps/s  ({seconds[name]:.0f} s wall, "
            f"{cpu[name]:.0f} s CPU)"
        )
    ratio = seconds["robosuite step"] / seconds["fast control"]
    ratio_cpu = cpu["robosuite step"] / cpu["fast control"]
    lines.append(
        f"  ratio fast / robosuite step: {ratio:.2f} in wall time, {ratio_cpu:.2f} in CPU time "
        "(per core; goal >= 1.5)"
    )
    lines.append(
        f"  identical episodes (outcome, steps, scenes, actions): {episodes - len(different)} "
        f"of {episodes}" + (f"; different: seeds {different}" if different else "")
    )
    report = "\n".join(lines)
    print(report)
    if args.out:
        Path(args.out).write_text(report + "\n")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main())
