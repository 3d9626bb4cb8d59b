"""The demonstrator and its demonstrations: go straight for the goal at full speed.

    python -m salt_point_robot.expert --config <params>/point_offline.yaml

The expert ignores the obstacle, so the cloned policy does too: from a start behind the
obstacle a goal on the other side fails, and SALT's value learns where. Writes the
demonstrations file the salt_ros BC stage reads (states, actions, goals, traj).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from salt_ros.core.config import load_stage_config, stage_parser
from salt_ros.envs import make_env


def expert_action(states: torch.Tensor, goals: torch.Tensor, gain: float) -> torch.Tensor:
    """The velocity towards the goal, gain x offset, clipped to [-1, 1] per axis."""
    return (gain * (goals - states)).clamp(-1.0, 1.0)


def demonstrations(env, n: int, steps: int, gain: float, seed: int) -> dict[str, np.ndarray]:
    """``n`` demonstrations from free starts to goals whose straight path is clear."""
    gen = torch.Generator().manual_seed(seed)
    states, actions, goals, traj = [], [], [], []
    k = 0
    while k < n:
        s = env.sample_states(4 * n, gen)
        g = env.sample_goals(4 * n, gen)
        _, h = env.margin_pair(s, g)
        for s0, g0 in zip(s[h < -0.1], g[h < -0.1], strict=True):
            x, ok, rows = s0[None], False, []
            for _ in range(steps):
                a = expert_action(x, g0[None], gain)
                rows.append((x[0].tolist(), a[0].tolist()))
                x = env.step(x, a)
                l_, h_ = env.margin_pair(x, g0[None])
                if float(h_[0]) > 0:
                    break
                if float(l_[0]) <= 0:
                    ok = True
                    break
            if not ok:  # only successful demonstrations are cloned
                continue
            for st, ac in rows:
                states.append(st), actions.append(ac), goals.append(g0.tolist()), traj.append(k)
            k += 1
            if k == n:
                break
    return {
        "states": np.array(states, dtype=np.float32),
        "actions": np.array(actions, dtype=np.float32),
        "goals": np.array(goals, dtype=np.float32),
        "traj": np.array(traj, dtype=np.int64),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line: write the demonstrations file of the config."""
    ap = stage_parser(__doc__)
    cfg = load_stage_config(ap.parse_args(argv))
    e = cfg["expert"]
    demos = demonstrations(
        make_env(cfg["env"]), int(e["demos"]), int(e["steps"]), float(e["gain"]), int(e["seed"])
    )
    out = Path(cfg["paths"]["demos"])
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **demos)
    print(f"{len(np.unique(demos['traj']))} demonstrations, {len(demos['states'])} steps: {out}")


if __name__ == "__main__":
    main()
