"""Behaviour cloning of the goal-conditioned policy from expert demonstrations.

MSE regression of the expert's action on the augmented state, with a held-out split by
trajectory (so no trajectory is in both), early stopping on the held-out loss, and the best
checkpoint kept.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.envs.base import Environment
from salt_ros.learning.networks import PolicyNet, build_policy


@dataclass
class BCConfig:
    """Behaviour-cloning settings (the ``bc`` section of the offline config)."""

    epochs: int = 500
    patience: int = 100
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.2
    seed: int = 0
    network: dict | None = None
    eval_every: int = 5  # epochs between evaluations, when an evaluation is given

    @classmethod
    def from_dict(cls, d: dict) -> BCConfig:
        """Build from a config mapping (unknown keys raise TypeError)."""
        return cls(**d)


def load_demonstrations(path: str | Path) -> dict[str, np.ndarray]:
    """Read a demonstrations .npz written by the expert stage, with a clear error if unusable."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"demonstrations file not found: {p} (run the expert stage)")
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    missing = {"states", "actions", "goals", "traj"} - set(arrays)
    if missing:
        raise ValueError(f"demonstrations file {p} lacks arrays {sorted(missing)}")
    return arrays


def train_bc(
    env: Environment,
    demos: dict[str, np.ndarray],
    cfg: BCConfig,
    progress: bool = True,
    evaluate: Callable[[PolicyNet], float] | None = None,
) -> tuple[PolicyNet, dict]:
    """Train a policy by behaviour cloning; returns the best policy and its training record.

    Without ``evaluate`` the best checkpoint is the one with the lowest held-out MSE. With it,
    ``evaluate(policy)`` (for example a success rate over rollouts) runs every
    ``cfg.eval_every`` epochs and the checkpoint with the highest score is kept (ties: the
    lower held-out MSE); early stopping is then off.
    """
    torch.manual_seed(cfg.seed)
    gen = np.random.default_rng(cfg.seed)
    x = env.augment(
        torch.as_tensor(demos["states"], dtype=torch.float32),
        torch.as_tensor(demos["goals"], dtype=torch.float32),
    )
    y = torch.as_tensor(demos["actions"], dtype=torch.float32).reshape(x.shape[0], -1)
    traj = demos["traj"]
    ids = np.unique(traj)
    if len(ids) < 2:
        raise ValueError(
            f"behaviour cloning needs at least 2 demonstration trajectories (one held out), "
            f"got {len(ids)}"
        )
    gen.shuffle(ids)
    n_val = max(1, int(round(cfg.val_fraction * len(ids))))
    val_mask = torch.as_tensor(np.isin(traj, ids[:n_val]))
    xt, yt, xv, yv = x[~val_mask], y[~val_mask], x[val_mask], y[val_mask]

    policy = build_policy(env, cfg.network or {})
    opt = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    best_state, best_val, best_epoch = None, float("inf"), -1
    best_score = -float("inf")
    history: dict[str, list] = {"train_loss": [], "val_loss": [], "eval": []}
    t0 = time.perf_counter()
    bar = tqdm(range(cfg.epochs), desc="behaviour cloning", disable=not progress)
    for epoch in bar:
        policy.train()
        perm = torch.randperm(xt.shape[0])
        total = 0.0
        for idx in perm.split(cfg.batch_size):
            loss = torch.nn.functional.mse_loss(policy.raw(xt[idx]), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * idx.numel()
        policy.eval()
        with torch.no_grad():
            val = float(torch.nn.functional.mse_loss(policy.raw(xv), yv))
        history["train_loss"].append(total / xt.shape[0])
        history["val_loss"].append(val)
        if evaluate is None:
            if val < best_val:
                best_val, best_epoch = val, epoch
                best_state = copy.deepcopy(policy.state_dict())
            if epoch - best_epoch >= cfg.patience:
                break
        elif (epoch + 1) % cfg.eval_every == 0 or epoch + 1 == cfg.epochs:
            score = float(evaluate(policy))
            history["eval"].append((epoch, score))
            if score > best_score or (score == best_score and val < best_val):
                best_score, best_val, best_epoch = score, val, epoch
                best_state = copy.deepcopy(policy.state_dict())
            bar.write(f"epoch {epoch + 1}: held-out MSE {val:.4f}, evaluation {score:.3f}")
        bar.set_postfix(train=f"{total / xt.shape[0]:.4f}", val=f"{val:.4f}")
    policy.load_state_dict(best_state)
    policy.eval()
    record = {
        "epochs_run": len(history["val_loss"]),
        "best_epoch": best_epoch,
        "best_val_mse": best_val,
        "best_evaluation": best_score if evaluate is not None else None,
        "train_samples": int(xt.shape[0]),
        "val_samples": int(xv.shape[0]),
        "train_trajectories": int(len(ids) - n_val),
        "val_trajectories": int(n_val),
        "seconds": round(time.perf_counter() - t0, 2),
        "history": history,
    }
    return policy, record


def main(argv: list[str] | None = None) -> None:
    """Command line: train the BC policy from the demonstrations and export it."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.envs import make_env

    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = make_env(cfg["env"])
    demos = load_demonstrations(cfg["paths"]["demos"])
    policy, record = train_bc(env, demos, BCConfig.from_dict(cfg["bc"]))
    out = export_policy(env, policy, record, cfg, cfg["bc"])
    print(f"policy exported to {out}; best held-out MSE {record['best_val_mse']:.4f}")


def export_policy(
    env: Environment, policy: PolicyNet, record: dict, cfg: dict, config: dict, **metrics
) -> Path:
    """Save ``policy.pt`` with its manifest entry and the training history (artifacts)."""
    from salt_ros.core.model_store import save_model

    out = save_model(
        policy,
        Path(cfg["paths"]["models"]),
        "policy.pt",
        kind="policy",
        env_description=env.describe(),
        config=config,
        seed=BCConfig.from_dict(cfg["bc"]).seed,
        metrics={**{k: v for k, v in record.items() if k != "history"}, **metrics},
        input_dim=env.aug_dim,
    )
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    (art / "bc_history.json").write_text(json.dumps(record["history"]))
    return out


if __name__ == "__main__":
    main()
