"""Learning the goal- and policy-conditioned reach-avoid value V(s; g), two solvers, one switch.

``rarl`` (faithful to the paper): policy evaluation with the discounted reach-avoid backup,
a target network with soft updates, a replay buffer of transitions made by the fixed policy,
gamma annealed from 0.9 towards 0.9999, and a warm-up that fits max(l, h) on uniform samples.

``rollout`` (ours): the policy is deterministic and the dynamics known, so roll the policy
out from sampled (s, g) and label every visited state exactly with the undiscounted backup
applied backwards along its trajectory (:func:`salt_ros.core.backup.trajectory_values`),
then regress the same network on those labels, after the same margin warm-up.

Both regress the SymLog-squashed value (see :class:`salt_ros.core.backup.SymLog`) with a
Huber loss; the exported module returns V in margin units.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.backup import discounted_backup, trajectory_values
from salt_ros.core.batching import Policy, batched_forward
from salt_ros.core.metrics import value_confusion
from salt_ros.envs.base import Environment
from salt_ros.learning.networks import SymLog, ValueNet, build_value
from salt_ros.rollouts.batched import rollout_outcomes, rollout_trajectories

SOLVERS = ("rollout", "rarl")


@dataclass
class ValueConfig:
    """The ``value`` section of the offline config (per-solver settings in sub-mappings)."""

    solver: str = "rollout"
    chosen: str = "rollout"  # the solver whose network ships as value.pt
    seed: int = 0
    network: dict = field(default_factory=dict)
    batch_size: int = 1000
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 1000
    sign_weight: float = 0.0
    sign_temperature: float = 0.02
    validation_points: int = 20000
    eval_every: int = 500
    rollout: dict = field(default_factory=dict)
    rarl: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict) -> ValueConfig:
        """Build from a config mapping; an unknown solver or key raises ValueError/TypeError."""
        cfg = cls(**d)
        if cfg.solver not in SOLVERS:
            raise ValueError(f"unknown value solver {cfg.solver!r}; choose from {SOLVERS}")
        return cfg

    def resolved(self) -> ValueConfig:
        """Return this config with the active solver's own ``network`` / ``sign_weight`` applied.

        A solver's sub-mapping may override the shared network settings and the sign term, so
        that the paper-faithful ``rarl`` can run without our additions.
        """
        own = getattr(self, self.solver)
        out = copy.deepcopy(self)
        out.network = {**self.network, **own.get("network", {})}
        out.sign_weight = float(own.get("sign_weight", self.sign_weight))
        return out


@dataclass
class ValidationSet:
    """Uniform (s, g) points with rollout ground truth, to draw learning curves."""

    aug: torch.Tensor
    success: torch.Tensor

    @classmethod
    def make(cls, env: Environment, policy: Policy, n: int, seed: int) -> ValidationSet:
        """Sample ``n`` points (seeded apart from training) and roll the policy out from each."""
        gen = torch.Generator().manual_seed(10_000 + seed)
        s, g = env.sample_states(n, gen), env.sample_goals(n, gen)
        out = rollout_outcomes(env, policy, s, g)
        return cls(aug=torch.cat([s, g], dim=1), success=out.success)

    def f1(self, net: ValueNet) -> dict:
        """Confusion of the net's sign on this set."""
        v = batched_forward(net.squashed, self.aug)
        return value_confusion(v, self.success).as_dict()


class _Trainer:
    """Shared optimisation loop pieces: optimiser, curves, timing."""

    def __init__(self, env: Environment, cfg: ValueConfig, val: ValidationSet | None):
        torch.manual_seed(cfg.seed)
        self.env, self.cfg, self.val = env, cfg, val
        self.net = build_value(env, cfg.network)
        self.squash = SymLog(float(cfg.network.get("value_scale", 0.0)))
        self.opt = torch.optim.AdamW(
            self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
        )
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.curve: list[dict] = []
        self.t0 = time.perf_counter()
        self.step_count = 0

    def fit(self, aug: torch.Tensor, target: torch.Tensor) -> float:
        """One optimiser step of Huber regression of the squashed value on ``target``.

        With ``sign_weight > 0`` a logistic term on the sign of the target is added, which
        concentrates the fit on the zero level set (the only thing the filter reads).
        """
        pred = self.net.raw(aug)
        loss = torch.nn.functional.smooth_l1_loss(pred, target)
        if self.cfg.sign_weight > 0:
            k = self.cfg.sign_temperature
            sign = torch.where(target > 0, 1.0, -1.0)
            loss = (
                loss
                + self.cfg.sign_weight * k * torch.nn.functional.softplus(-sign * pred / k).mean()
            )
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.step_count += 1
        return float(loss.detach())

    def margins(self, aug: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Squashed l and h at augmented states."""
        s, g = self.env.split(aug)
        return self.squash(self.env.target_margin(s, g)), self.squash(
            self.env.failure_margin(s, g)
        )

    def uniform(self, n: int) -> torch.Tensor:
        """Uniform augmented states."""
        s = self.env.sample_states(n, self.gen)
        return torch.cat([s, self.env.sample_goals(n, self.gen)], dim=1)

    def warmup(self, steps: int, progress: bool) -> None:
        """Fit max(l, h) on fresh uniform samples: the value with no future."""
        for _ in tqdm(range(steps), desc="value warm-up", disable=not progress, leave=False):
            aug = self.uniform(self.cfg.batch_size)
            lm, h = self.margins(aug)
            self.fit(aug, torch.maximum(lm, h))

    def record(self, phase: str, loss: float, **extra) -> None:
        """Append a learning-curve point, with validation F1 when a validation set is given."""
        point = {
            "step": self.step_count,
            "seconds": round(time.perf_counter() - self.t0, 2),
            "phase": phase,
            "loss": loss,
            **extra,
        }
        if self.val is not None:
            self.net.eval()
            point.update({f"val_{k}": v for k, v in self.val.f1(self.net).items() if k != "n"})
            self.net.train()
        self.curve.append(point)

    def set_lr(self, lr: float) -> None:
        """Set the learning rate of every parameter group."""
        for group in self.opt.param_groups:
            group["lr"] = lr


def _settings(cfg: ValueConfig, defaults: dict) -> tuple[ValueConfig, dict]:
    """The config resolved for its solver, and that solver's own settings over ``defaults``."""
    own = {
        k: v for k, v in getattr(cfg, cfg.solver).items() if k not in ("network", "sign_weight")
    }
    return cfg.resolved(), {**defaults, **own}


def train_rollout(
    env: Environment,
    policy: Policy,
    cfg: ValueConfig,
    val: ValidationSet | None = None,
    progress: bool = True,
) -> tuple[ValueNet, dict]:
    """The ``rollout`` solver: exact trajectory labels, then regression."""
    cfg, rc = _settings(
        cfg, {"starts": 50000, "steps": 6000, "start_fraction": 0.5, "min_lr": 1e-5}
    )
    tr = _Trainer(env, cfg, val)
    tr.warmup(cfg.warmup_steps, progress)
    t_data = time.perf_counter()
    n = int(rc["starts"])
    s0, g0 = env.sample_states(n, tr.gen), env.sample_goals(n, tr.gen)
    traj = rollout_trajectories(env, policy, s0, g0, progress=progress)
    values = trajectory_values(traj.l, traj.h)
    # Keep each trajectory up to its outcome step (first failure or first reach): from those
    # states the outcome happens within the horizon, so their labels are exact T-step labels.
    ended = (traj.h > 0) | (traj.l <= 0)
    first = torch.where(ended.any(0), ended.float().argmax(0), torch.tensor(env.horizon))
    t_idx = torch.arange(env.horizon + 1).unsqueeze(1)
    keep = t_idx <= first.unsqueeze(0)
    keep[0] = False  # starts are sampled separately below
    vis_aug = torch.cat(
        [traj.states[keep], g0.unsqueeze(0).expand(env.horizon + 1, -1, -1)[keep]], dim=1
    )
    vis_target = tr.squash(values[keep])
    start_aug = torch.cat([s0, g0], dim=1)
    start_target = tr.squash(values[0])
    data_seconds = time.perf_counter() - t_data
    del traj, values, ended, keep

    steps = int(rc["steps"])
    b_start = int(round(cfg.batch_size * float(rc["start_fraction"])))
    b_vis = cfg.batch_size - b_start
    bar = tqdm(range(steps), desc="value (rollout)", disable=not progress)
    loss = float("nan")
    for i in bar:
        # Cosine decay of the learning rate to min_lr.
        tr.set_lr(
            rc["min_lr"] + 0.5 * (cfg.lr - rc["min_lr"]) * (1 + math.cos(math.pi * i / steps))
        )
        ia = torch.randint(0, start_aug.shape[0], (b_start,), generator=tr.gen)
        ib = torch.randint(0, vis_aug.shape[0], (b_vis,), generator=tr.gen)
        aug = torch.cat([start_aug[ia], vis_aug[ib]])
        target = torch.cat([start_target[ia], vis_target[ib]])
        loss = tr.fit(aug, target)
        if (i + 1) % cfg.eval_every == 0 or i + 1 == steps:
            tr.record("rollout", loss)
            bar.set_postfix(
                loss=f"{loss:.4f}", f1=f"{tr.curve[-1].get('val_f1', float('nan')):.4f}"
            )
    tr.net.eval()
    info = {
        "solver": "rollout",
        "wall_seconds": round(time.perf_counter() - tr.t0, 2),
        "data_seconds": round(data_seconds, 2),
        "labelled_states": int(vis_aug.shape[0] + start_aug.shape[0]),
        "optimizer_steps": tr.step_count,
        "curve": tr.curve,
        "settings": rc,
    }
    return tr.net, info


def _gamma(k: int, gamma_max: float) -> float:
    return min(1.0 - 0.1 * 0.5**k, gamma_max)


def train_rarl(
    env: Environment,
    policy: Policy,
    cfg: ValueConfig,
    val: ValidationSet | None = None,
    progress: bool = True,
) -> tuple[ValueNet, dict]:
    """The ``rarl`` solver: discounted reach-avoid policy evaluation with a target network."""
    cfg, rc = _settings(
        cfg,
        {
            "iterations": 44000,
            "gamma_period": 4000,
            "gamma_max": 0.9999,
            "lr_decay": 0.8,
            "tau": 0.01,
            "buffer_size": 500000,
            "buffer_rollout_len": 50,
        },
    )
    tr = _Trainer(env, cfg, val)
    tr.warmup(cfg.warmup_steps, progress)
    # Replay buffer: transitions (s, g) -> (s+, g) made by the fixed policy from uniform starts.
    t_data = time.perf_counter()
    length = int(rc["buffer_rollout_len"])
    n_starts = max(1, int(rc["buffer_size"]) // length)
    s0, g0 = env.sample_states(n_starts, tr.gen), env.sample_goals(n_starts, tr.gen)
    traj = rollout_trajectories(env, policy, s0, g0, horizon=length, progress=progress)
    g_rep = g0.unsqueeze(0).expand(length, -1, -1).reshape(-1, g0.shape[1])
    aug = torch.cat([traj.states[:-1].reshape(-1, s0.shape[1]), g_rep], dim=1)
    aug_next = torch.cat([traj.states[1:].reshape(-1, s0.shape[1]), g_rep], dim=1)
    buf_l = tr.squash(traj.l[:-1].reshape(-1))
    buf_h = tr.squash(traj.h[:-1].reshape(-1))
    data_seconds = time.perf_counter() - t_data
    del traj

    target_net = copy.deepcopy(tr.net).eval()
    for p in target_net.parameters():
        p.requires_grad_(False)
    iters, period = int(rc["iterations"]), int(rc["gamma_period"])
    bar = tqdm(range(iters), desc="value (rarl)", disable=not progress)
    loss = float("nan")
    for i in bar:
        k = i // period
        gamma = _gamma(k, float(rc["gamma_max"]))
        if i % period == 0:
            tr.set_lr(cfg.lr * float(rc["lr_decay"]) ** k)
        idx = torch.randint(0, aug.shape[0], (cfg.batch_size,), generator=tr.gen)
        with torch.no_grad():
            v_next = target_net.squashed(aug_next[idx])
            y = discounted_backup(buf_l[idx], buf_h[idx], v_next, gamma)
        loss = tr.fit(aug[idx], y)
        with torch.no_grad():
            for pt, po in zip(target_net.parameters(), tr.net.parameters(), strict=True):
                pt.mul_(1.0 - rc["tau"]).add_(po, alpha=rc["tau"])
        if (i + 1) % cfg.eval_every == 0 or i + 1 == iters:
            tr.record("rarl", loss, gamma=gamma)
            bar.set_postfix(
                loss=f"{loss:.4f}",
                gamma=gamma,
                f1=f"{tr.curve[-1].get('val_f1', float('nan')):.4f}",
            )
    tr.net.eval()
    info = {
        "solver": "rarl",
        "wall_seconds": round(time.perf_counter() - tr.t0, 2),
        "data_seconds": round(data_seconds, 2),
        "buffer_transitions": int(aug.shape[0]),
        "optimizer_steps": tr.step_count,
        "final_gamma": _gamma((iters - 1) // period, float(rc["gamma_max"])),
        "curve": tr.curve,
        "settings": rc,
    }
    return tr.net, info


def train_value(
    env: Environment,
    policy: Policy,
    cfg: ValueConfig,
    val: ValidationSet | None = None,
    progress: bool = True,
) -> tuple[ValueNet, dict]:
    """Dispatch to the configured solver."""
    solver = {"rollout": train_rollout, "rarl": train_rarl}[cfg.solver]
    return solver(env, policy, cfg, val, progress)


def value_filename(solver: str, chosen: str) -> str:
    """``value.pt`` for the chosen solver, ``value_<solver>.pt`` for the other."""
    return "value.pt" if solver == chosen else f"value_{solver}.pt"


def main(argv: list[str] | None = None) -> None:
    """Command line: train a value network with the configured solver and export it."""
    import json

    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import load_model, save_model
    from salt_ros.envs import make_env

    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = make_env(cfg["env"])
    models = Path(cfg["paths"]["models"])
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    vcfg = ValueConfig.from_dict(cfg["value"])
    val = ValidationSet.make(env, policy, vcfg.validation_points, vcfg.seed)
    net, info = train_value(env, policy, vcfg, val)
    name = value_filename(vcfg.solver, vcfg.chosen)
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    (art / f"curve_{vcfg.solver}.json").write_text(json.dumps(info, indent=1))
    metrics = {k: v for k, v in info.items() if k not in ("curve", "settings")}
    metrics["validation"] = info["curve"][-1] if info["curve"] else {}
    save_model(
        net,
        models,
        name,
        kind="value",
        env_description=env.describe(),
        config={**cfg["value"], "solver": vcfg.solver},
        seed=vcfg.seed,
        metrics=metrics,
        input_dim=env.aug_dim,
    )
    print(f"{vcfg.solver}: {name} in {info['wall_seconds']} s, validation {metrics['validation']}")


if __name__ == "__main__":
    main()
