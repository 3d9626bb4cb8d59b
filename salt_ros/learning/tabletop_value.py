"""Reach-avoid value of the tabletop policy, from robosuite episodes, with both solvers.

The policy's episodes are recorded in the rollout pool (seeded starts, goals cycling over the
objects, up to the horizon or the outcome). Then:

- ``rollout``: every recorded state gets the exact label of its own trajectory,
  V_t = max{h_t, min{l_t, V_{t+1}}} backwards from max{l, h} at the last state
  (:func:`salt_ros.core.backup.trajectory_values`), and a 3 x 512 tanh network regresses it.
- ``rarl``: the discounted backup V = gamma max{h, min{l, V(s+)}} + (1 - gamma) max{l, h} on
  the recorded transitions, with a target network and gamma annealed towards 1 (the paper's
  solver, on the policy's own transitions instead of an exploring simulator).

Both export ``value.pt`` / ``value_rarl.pt`` (input the raw 20D state, output V) with the
F1 and confusion rates on held-out episodes' starts in the manifest.

    python -m salt_ros.learning.tabletop_value [--config params/manip_offline.yaml]
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.backup import discounted_backup, trajectory_values
from salt_ros.core.metrics import value_confusion
from salt_ros.envs.tabletop_spec import TabletopTask
from salt_ros.learning.networks import ValueNet, build_value
from salt_ros.rollouts.pool import EpisodeResult, EpisodeTask


@dataclass
class EpisodeData:
    """Recorded episodes as flat tensors of 20D states, with labels and next-state indices."""

    x: torch.Tensor  # [M, 20] every recorded state and each episode's final state
    value: torch.Tensor  # [M] exact undiscounted value along its own trajectory
    next_index: torch.Tensor  # [M] row of the next state (itself at a final state)
    final: torch.Tensor  # [M] bool: last state of an episode
    start: torch.Tensor  # [M] bool: first state of an episode
    episode: torch.Tensor  # [M] episode number


def episode_data(env: TabletopTask, results: list[EpisodeResult], final_scenes) -> EpisodeData:
    """Flatten recorded episodes (``final_scenes[i]``: the scene after the last action)."""
    xs, vs, nxt, fin, st, ep = [], [], [], [], [], []
    offset = 0
    for k, (r, last) in enumerate(zip(results, final_scenes, strict=True)):
        scenes = np.concatenate([r.scenes.reshape(-1, 30), np.asarray(last).reshape(1, 30)])
        s = torch.as_tensor(scenes, dtype=torch.float32)
        g = torch.full((s.shape[0], 1), float(r.goal))
        x = env.augment(s, g)
        lm, h = env.margin_module()(x)
        v = trajectory_values(lm.unsqueeze(1), h.unsqueeze(1))[:, 0]
        n = s.shape[0]
        xs.append(x)
        vs.append(v)
        idx = torch.arange(offset, offset + n)
        nxt.append(torch.cat([idx[1:], idx[-1:]]))
        f = torch.zeros(n, dtype=torch.bool)
        f[-1] = True
        fin.append(f)
        b = torch.zeros(n, dtype=torch.bool)
        b[0] = True
        st.append(b)
        ep.append(torch.full((n,), k))
        offset += n
    return EpisodeData(
        torch.cat(xs), torch.cat(vs), torch.cat(nxt), torch.cat(fin), torch.cat(st), torch.cat(ep)
    )


@dataclass
class TabletopValueConfig:
    """The ``value`` section of params/manip_offline.yaml."""

    episodes: int = 600
    held_out: int = 150  # episodes whose starts measure F1
    seed_base: int = 4000000
    steps: int = 4000
    batch_size: int = 512
    lr: float = 1e-3
    min_lr: float = 1e-5
    start_weight: float = 0.5  # share of each batch drawn from episode starts
    gamma_start: float = 0.9
    gamma_end: float = 0.999
    gamma_every: int = 500  # rarl: updates per gamma step (1 - gamma halves)
    tau: float = 0.01  # rarl: soft target update
    seed: int = 0
    network: dict | None = None

    @classmethod
    def from_dict(cls, d: dict) -> TabletopValueConfig:
        """Build from a config mapping (unknown keys raise TypeError)."""
        return cls(**d)


def _scores(net: ValueNet, data: EpisodeData) -> dict:
    """Confusion (percent) and F1 of V <= 0 at episode starts against their outcome."""
    with torch.no_grad():
        v = net(data.x[data.start])
    return value_confusion(v, data.value[data.start] <= 0).as_dict()


def rarl_target(
    lm: torch.Tensor, h: torch.Tensor, final: torch.Tensor, v_next: torch.Tensor, gamma: float
) -> torch.Tensor:
    """The rarl regression target at recorded states.

    The discounted backup through the next state's value, and max(l, h) at an episode's final
    state (it has no recorded future).
    """
    y = discounted_backup(lm, h, v_next, gamma)
    return torch.where(final, torch.maximum(lm, h), y)


def train_value(
    solver: str,
    data: EpisodeData,
    held: EpisodeData,
    cfg: TabletopValueConfig,
    env: TabletopTask,
    progress: bool = True,
) -> tuple[ValueNet, dict]:
    """Train one solver on ``data``; score on ``held``'s starts."""
    if solver not in ("rollout", "rarl"):
        raise ValueError(f"unknown solver {solver!r}; choose rollout or rarl")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    net = build_value(env, cfg.network or {})
    target = copy.deepcopy(net).eval() if solver == "rarl" else None
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    margins = env.margin_module()
    lm_all, h_all = margins(data.x)
    starts = torch.nonzero(data.start)[:, 0]
    b_start = int(round(cfg.batch_size * cfg.start_weight))
    gamma = cfg.gamma_start
    t0 = time.perf_counter()
    bar = tqdm(range(cfg.steps), desc=f"value ({solver})", disable=not progress)
    loss = torch.tensor(float("nan"))
    for i in bar:
        frac = i / max(cfg.steps - 1, 1)
        for grp in opt.param_groups:
            grp["lr"] = cfg.min_lr + 0.5 * (cfg.lr - cfg.min_lr) * (1 + np.cos(np.pi * frac))
        ia = starts[torch.randint(0, starts.numel(), (b_start,), generator=gen)]
        ib = torch.randint(0, data.x.shape[0], (cfg.batch_size - b_start,), generator=gen)
        idx = torch.cat([ia, ib])
        if solver == "rollout":
            y = data.value[idx]
        else:
            if i and i % cfg.gamma_every == 0:
                gamma = min(cfg.gamma_end, 1.0 - (1.0 - gamma) / 2)
            with torch.no_grad():
                v_next = target(data.x[data.next_index[idx]])
            y = rarl_target(lm_all[idx], h_all[idx], data.final[idx], v_next, gamma)
        # Regress the unprojected estimate: where the bound projection is active, net(x)
        # would pass no gradient (as in the navigation solvers).
        loss = torch.nn.functional.smooth_l1_loss(net.raw(data.x[idx]), net.squash(y), beta=0.01)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if target is not None:
            with torch.no_grad():
                for p, q in zip(target.parameters(), net.parameters(), strict=True):
                    p.mul_(1 - cfg.tau).add_(q, alpha=cfg.tau)
        if (i + 1) % 200 == 0:
            bar.set_postfix(loss=f"{float(loss.detach()):.4g}", gamma=f"{gamma:.4f}")
    net.eval()
    record = {
        "solver": solver,
        "seconds": round(time.perf_counter() - t0, 1),
        "final_loss": float(loss.detach()),
        "final_gamma": gamma if solver == "rarl" else None,
        "held_out": _scores(net, held),
        "train": _scores(net, data),
        "train_states": int(data.x.shape[0]),
    }
    return net, record


def record_policy_episodes(
    pool, policy_spec, cfg: TabletopValueConfig, horizon: int, progress: bool = True
):
    """Record ``cfg.episodes`` episodes of the policy (seeded starts, goals cycling)."""
    tasks = [
        EpisodeTask(cfg.seed_base + i, i % 3, horizon, record=True) for i in range(cfg.episodes)
    ]
    results = pool.run(tasks, policy_spec, progress, desc="value episodes")
    return results


def main(argv: list[str] | None = None) -> None:
    """Command line: record episodes of the shipped policy, train both solvers, export."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import load_model, save_model
    from salt_ros.envs.robosuite_tabletop import SimConfig
    from salt_ros.rollouts.pool import PolicySpec, RolloutPool

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/manip_offline.yaml")
    ap.add_argument("--solvers", nargs="*", default=["rollout", "rarl"])
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = TabletopTask()
    vcfg = TabletopValueConfig.from_dict(cfg["value"])
    folder = Path(cfg["paths"]["models"])
    policy, _ = load_model(folder, "policy.pt", kind="policy", env_description=env.describe())
    with RolloutPool(int(cfg.get("workers", 2)), SimConfig(**cfg["sim"])) as pool:
        spec = PolicySpec.of_module(policy, "shipped")
        results = record_policy_episodes(pool, spec, vcfg, int(cfg["sim"]["horizon"]))
    finals = [final_scene(r) for r in results]
    if not 0 < vcfg.held_out < len(results):
        raise ValueError(f"held_out must be between 1 and {len(results) - 1}")
    cut = len(results) - vcfg.held_out
    data = episode_data(env, results[:cut], finals[:cut])
    held = episode_data(env, results[cut:], finals[cut:])
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    torch.save({"data": data, "held": held}, art / "value_episodes.pt")  # for inspection
    names = {"rollout": "value.pt", "rarl": "value_rarl.pt"}
    for solver in args.solvers:
        name = names[solver]
        net, record = train_value(solver, data, held, vcfg, env)
        save_model(
            net,
            folder,
            name,
            kind="value",
            env_description=env.describe(),
            config=cfg["value"],
            seed=vcfg.seed,
            metrics=record,
            input_dim=env.aug_dim,
        )
        h = record["held_out"]
        print(
            f"{solver}: held-out starts F1 {h['f1']:.3f}, FSR {h['fsr']:.2f} %, "
            f"FFR {h['ffr']:.2f} % ({record['seconds']} s) -> {folder / name}"
        )


def final_scene(r: EpisodeResult) -> np.ndarray:
    """The scene after the last recorded action (the episode's outcome state)."""
    if r.final_scene is None:
        raise ValueError("episode was recorded without its final scene")
    return r.final_scene


if __name__ == "__main__":
    main()
