"""The RewardSum baseline of Table II: the usual discounted sum of a sparse reward.

The paper gives no reward; this one is sparse: +1 on reaching the target, -1 on entering the
failure set, 0 otherwise, and an episode ends at either. For the base policy (deterministic, as
are the dynamics) the value of a state t steps before its rollout's outcome at step T is exactly
``gamma ** (T - t) * r`` (r = +1, -1, or 0 for a rollout that times out), so, like SALT's rollout
solver, the network regresses exact returns of uniform rollouts. It has SALT's size (3 x 512,
tanh, no structure). The monitor flags when V < threshold.

    python -m salt_ros.learning.rewardsum --config params/nav_offline.yaml

writes ``rewardsum.pt`` with its manifest entry (gamma, threshold, training record). In the
tabletop it trains on the episodes that ``python -m salt_ros.learning.value --deployment``
recorded (``artifacts/manip/value_train_deploy.pt``), with exact returns along them
(:func:`batch_returns`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import torch
from tqdm import tqdm

from salt_ros.core.outcome import Outcome
from salt_ros.core.seeds import block
from salt_ros.envs.base import Environment
from salt_ros.learning.networks import build_value
from salt_ros.learning.trajectories import TrajectoryBatch
from salt_ros.rollouts.kinds import BATCHED
from salt_ros.tasks import get_task


@dataclass
class RewardSumConfig:
    """The ``rewardsum`` section of a task's offline config."""

    gamma: float = 0.99
    threshold: float = 0.05  # flag when V < this (about gamma ** 300: success within 300 steps)
    trajectories: int = 20000
    steps: int = 5000
    batch_size: int = 1000
    lr: float = 1e-3
    seed: int = 0
    network: dict | None = None

    @classmethod
    def from_dict(cls, d: dict) -> RewardSumConfig:
        """Build from a config mapping (unknown keys raise TypeError)."""
        return cls(**d)


def returns_of(outcome: torch.Tensor, end_step: torch.Tensor, steps: int, gamma: float):
    """Exact discounted returns [steps + 1, N] of rollouts, and the mask of states kept.

    State t of rollout n is kept while t <= end_step[n]; its return is
    gamma ** (end_step[n] - t) times +1 (reached), -1 (failed) or 0 (timed out).
    """
    r = torch.zeros(outcome.shape[0])
    r[outcome == Outcome.REACHED] = 1.0
    r[outcome == Outcome.FAILED] = -1.0
    t = torch.arange(steps + 1).unsqueeze(1).float()
    to_go = end_step.unsqueeze(0).float() - t
    keep = to_go >= 0
    g = torch.where(keep, gamma ** to_go.clamp(min=0) * r.unsqueeze(0), torch.zeros(()))
    return g, keep


def batch_returns(batch, gamma: float) -> torch.Tensor:
    """Exact discounted returns [M] of the rows of a recorded ``TrajectoryBatch``.

    A recorded episode stops at its outcome, so the reward sits on its final row: -1 if that
    row failed (h > 0), +1 if it reached the target (l <= 0), 0 if the episode timed out.
    """
    traj = batch.trajectory
    last = torch.zeros(int(traj.max()) + 1, dtype=torch.long)
    last[traj[batch.final]] = torch.nonzero(batch.final)[:, 0]
    end = last[traj]
    r = torch.zeros(traj.shape[0])
    r[batch.l[end] <= 0] = 1.0
    r[batch.h[end] > 0] = -1.0  # a failure counts first, as in step_outcome
    to_go = (end - torch.arange(traj.shape[0])).float()
    return gamma**to_go * r


def fit_rewardsum(env: Environment, x, y, cfg: RewardSumConfig, gen, progress: bool = True):
    """Regress returns ``y`` on augmented states ``x`` with SALT's network size."""
    torch.manual_seed(cfg.seed)
    net = build_value(
        env, {"hidden": 512, "layers": 3, "activation": "tanh", **(cfg.network or {})}
    )
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    losses = []
    for _ in tqdm(range(cfg.steps), desc="RewardSum", disable=not progress):
        idx = torch.randint(0, x.shape[0], (cfg.batch_size,), generator=gen)
        loss = torch.nn.functional.mse_loss(net(x[idx]).reshape(-1), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    net.eval()
    return net, sum(losses[-100:]) / max(1, len(losses[-100:]))


def train_rewardsum(
    env: Environment, policy, cfg: RewardSumConfig, progress: bool = True, rollouts=BATCHED
):
    """Train the RewardSum network on uniform rollouts of ``policy``; returns (net, record)."""
    t0 = time.perf_counter()
    gen = torch.Generator().manual_seed(block("rewardsum_draws").at(0, cfg.seed))
    s = env.sample_free_states(cfg.trajectories, gen)
    g = env.sample_goals(cfg.trajectories, gen)
    out = rollouts.outcomes(env, policy, s, g, progress=progress)
    traj = rollouts.trajectories(env, policy, s, g, progress=progress)
    ret, keep = returns_of(out.outcome, out.end_step, traj.states.shape[0] - 1, cfg.gamma)
    goals = g.unsqueeze(0).expand(traj.states.shape[0], -1, -1)
    x = torch.cat([traj.states, goals], dim=2)[keep]
    y = ret[keep]
    data_seconds = time.perf_counter() - t0
    net, final_loss = fit_rewardsum(env, x, y, cfg, gen, progress)
    record = {
        "labelled_states": int(x.shape[0]),
        "rollouts": cfg.trajectories,
        "reached_pct": 100.0 * float((out.outcome == Outcome.REACHED).float().mean()),
        "failed_pct": 100.0 * float((out.outcome == Outcome.FAILED).float().mean()),
        "final_loss": final_loss,
        "data_seconds": round(data_seconds, 2),
        "seconds": round(time.perf_counter() - t0, 2),
    }
    return net, record


def train_rewardsum_on_batch(env: Environment, batch, cfg: RewardSumConfig, progress=True):
    """Train the RewardSum network on recorded episodes (the value stage's); (net, record)."""
    t0 = time.perf_counter()
    gen = torch.Generator().manual_seed(block("rewardsum_draws").at(0, cfg.seed))
    y = batch_returns(batch, cfg.gamma)
    net, final_loss = fit_rewardsum(env, batch.x, y, cfg, gen, progress)
    ends = y[batch.final]
    record = {
        "labelled_states": int(batch.x.shape[0]),
        "rollouts": int(batch.final.sum()),
        "reached_pct": 100.0 * float((ends > 0).float().mean()),
        "failed_pct": 100.0 * float((ends < 0).float().mean()),
        "final_loss": final_loss,
        "seconds": round(time.perf_counter() - t0, 2),
    }
    return net, record


def main(argv: list[str] | None = None) -> None:
    """Command line: train RewardSum on the task's policy and export it."""
    from pathlib import Path

    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import load_model, save_model
    from salt_ros.envs import make_env

    args = stage_parser(__doc__).parse_args(argv)
    cfg = load_stage_config(args)
    env = make_env(cfg["env"])
    rs = RewardSumConfig.from_dict(cfg.get("rewardsum", {}))
    models = Path(cfg["paths"]["models"])

    def pool(rollouts):
        # Simulator tasks: the episodes the deployment value stage recorded (Table II's
        # distribution), so that RewardSum and SALT learn from the same rollouts.
        data = Path(cfg["paths"]["artifacts"]) / "value_train_deploy.pt"
        if not data.is_file():
            raise SystemExit(f"{data} not found: run the value stage with --deployment first")
        return train_rewardsum_on_batch(env, TrajectoryBatch(**torch.load(data)), rs)

    def batched(rollouts):
        policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
        return train_rewardsum(env, policy, rs, rollouts=rollouts)

    net, record = get_task(env.name).rollouts.dispatch(batched=batched, pool=pool)
    path = save_model(
        net,
        models,
        "rewardsum.pt",
        kind="rewardsum",
        env_description=env.describe(),
        config=asdict(rs),
        seed=rs.seed,
        metrics=record,
        input_dim=env.aug_dim,
    )
    print(f"{path}: {record}")


if __name__ == "__main__":
    main()
