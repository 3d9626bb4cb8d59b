"""Tabletop simulation speed: our environment against plain robosuite, and the rollout pool.

1. Control steps per second of ``TabletopSim.step`` (robosuite step plus reading the 30D scene
   state) beside the same robosuite environment stepped directly, and beside robosuite's own
   ``Lift`` with the same controller and physics settings, in alternating rounds in one run.
   Goal: ours / plain Lift >= 0.9.
2. Expert episodes per second through ``RolloutPool`` with 1 and 2 workers on the same tasks.
   Goal: 2 workers >= 1.8x one.

    .venv/bin/python bench/manip_sim.py [--steps 200] [--rounds 3] [--episodes 16]
"""

import argparse
import time

import numpy as np
import torch
from robosuite.controllers import load_composite_controller_config

from salt_ros.envs.robosuite_tabletop import TabletopSim
from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, RolloutPool


def steps_per_second(step, reset, n: int, rng) -> float:
    """Control steps per second over ``n`` random actions after a reset."""
    reset()
    actions = rng.uniform(-1, 1, (n, 7))
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return n / (time.perf_counter() - t0)


def main() -> None:
    """Run both measurements and print the ratios."""
    import robosuite

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    ours = TabletopSim()
    lift = robosuite.make(
        "Lift",
        robots="Panda",
        controller_configs=load_composite_controller_config(controller="BASIC", robot="Panda"),
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        control_freq=10,
        horizon=10**6,
        ignore_done=True,
        hard_reset=False,
        lite_physics=True,
    )
    rates = {"ours (TabletopSim.step)": [], "same env, env.step": [], "robosuite Lift": []}
    for _ in range(args.rounds):
        rates["ours (TabletopSim.step)"].append(
            steps_per_second(ours.step, lambda: ours.reset(1), args.steps, rng)
        )
        rates["same env, env.step"].append(
            steps_per_second(ours.env.step, lambda: ours.reset(1), args.steps, rng)
        )
        rates["robosuite Lift"].append(steps_per_second(lift.step, lift.reset, args.steps, rng))
    med = {k: float(np.median(v)) for k, v in rates.items()}
    for k, v in med.items():
        print(f"{k:28s} {v:7.1f} steps/s")
    ours_rate = med["ours (TabletopSim.step)"]
    print(
        f"ratio ours / robosuite Lift      {ours_rate / med['robosuite Lift']:.3f}   (goal >= 0.9)"
    )
    print(
        f"ratio ours / same env.step       "
        f"{ours_rate / med['same env, env.step']:.3f}   (the wrapper alone)"
    )
    ours.close()
    lift.close()

    tasks = [
        EpisodeTask(seed=s, goal=s % 3, max_steps=200, noise_seed=s) for s in range(args.episodes)
    ]
    eps = {}
    for n in (1, 2):
        with RolloutPool(workers=n) as pool:
            pool.run(tasks[:n], PolicySpec("expert"), progress=False)  # warm
            t0 = time.perf_counter()
            pool.run(tasks, PolicySpec("expert"), progress=False)
            eps[n] = len(tasks) / (time.perf_counter() - t0)
        print(f"rollout pool, {n} worker(s): {eps[n]:.2f} episodes/s")
    print(f"ratio 2 workers / 1 worker       {eps[2] / eps[1]:.3f}   (goal >= 1.8)")


if __name__ == "__main__":
    main()
