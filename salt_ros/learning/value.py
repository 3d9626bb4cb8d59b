"""Learning the goal- and policy-conditioned reach-avoid value V(s; g): one learner, two solvers.

Both tasks train through :func:`train_value` on a :class:`TrajectoryBatch` (from tensor
rollouts for navigation, from robosuite episodes for the tabletop), with one config schema
(:class:`ValueConfig`, the ``value`` section of ``params/<task>_offline.yaml``):

``rarl`` (faithful to the paper): policy evaluation with the discounted reach-avoid backup
V = gamma max{h, min{l, V(s+)}} + (1 - gamma) max{l, h} through the next row of the batch,
a target network with soft updates, gamma annealed from ``gamma_start`` towards ``gamma_max``
(1 - gamma halves every ``gamma_period`` steps).

``rollout`` (ours): the policy is deterministic, so every kept state of a trajectory has an
exact label, the undiscounted backup applied backwards along it
(:func:`salt_ros.core.backup.trajectory_values`); the network regresses those labels.

Either may start with a warm-up that fits max(l, h) on uniform samples (navigation), and
regresses the SymLog-squashed value (see :class:`salt_ros.learning.networks.SymLog`) with a
Huber loss; the exported module returns V in margin units.

    python -m salt_ros.learning.value --config params/nav_offline.yaml [--solvers rarl]
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.backup import discounted_backup
from salt_ros.learning.networks import SymLog, ValueNet, build_value
from salt_ros.learning.trajectories import TrajectoryBatch, ValidationSet
from salt_ros.rollouts.kinds import BATCHED, POOL

SOLVERS = ("rollout", "rarl")
OPTIMIZERS = ("adamw", "adam")
LOSSES = ("huber", "logistic")
LR_SCHEDULES = ("cosine", "cosine_to_last", "step")


@dataclass
class ValueConfig:
    """The ``value`` section of an offline config; ``rollout:`` / ``rarl:`` override any key.

    Data: ``trajectories`` rolled out (navigation) or recorded (tabletop) for training, of
    ``length`` steps (None: the task's horizon), plus ``validation`` held-out ones whose starts
    score the sign. Optimisation: ``steps`` updates on batches of ``batch_size`` rows, a share
    ``start_fraction`` of them trajectory starts.
    """

    solver: str = "rollout"  # the solver these settings are for (set by ``for_solver``)
    chosen: str = "rollout"  # the solver whose network ships as value.pt
    seed: int = 0
    network: dict = field(default_factory=dict)
    trajectories: int = 50000
    length: int | None = None
    truncate: bool = True  # keep rollouts only up to their outcome (exact labels)
    validation: int = 20000
    seed_base: int = 4000000  # recorded episodes: seeds seed_base, seed_base + 1, ...
    steps: int = 6000
    batch_size: int = 1000
    start_fraction: float = 0.5
    optimizer: str = "adamw"
    lr: float = 1e-3
    min_lr: float = 1e-5
    lr_schedule: str = "cosine"  # cosine | cosine_to_last (min_lr at the last step) | step
    lr_decay: float = 0.8  # step schedule: x lr_decay every gamma_period
    weight_decay: float = 1e-4  # adamw only
    huber_beta: float = 1.0
    #: "huber": regress the label (what the paper does); "logistic": fit only its sign (the
    #: outcome), a cross-entropy on W / sign_temperature, where W > 0 means failure.
    loss: str = "huber"
    #: keep the network of the best validation F1 among the learning-curve points
    early_stopping: bool = False
    warmup_steps: int = 1000
    sign_weight: float = 0.0
    sign_temperature: float = 0.02
    eval_every: int = 500
    #: Navigation: more trajectories where an earlier value is unsure. ``focus_model`` (a value
    #: file, absolute or in the models folder; "" off) scores ``focus_pool`` uniform (s, g)
    #: drawn after the uniform trajectories' starts, and the first ``focus_trajectories`` with
    #: |V| < ``focus_band`` are rolled out beside them (exact labels near its zero level).
    focus_model: str = ""
    focus_pool: int = 0
    focus_band: float = 0.1
    focus_trajectories: int = 0
    gamma_start: float = 0.9
    gamma_max: float = 0.9999
    gamma_period: int = 4000
    tau: float = 0.01
    rollout: dict = field(default_factory=dict)
    rarl: dict = field(default_factory=dict)
    #: ``--uniform``: the rollout solver with these keys over its own (value_uniform.pt, the
    #: uniform-data value a focused value.pt draws its extra starts from)
    uniform: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict) -> ValueConfig:
        """Build from a config mapping; an unknown key, solver or choice raises an error."""
        cfg = cls(**d)
        for name in SOLVERS:
            cfg._override(getattr(cfg, name), name)._check()  # validate the sub-mappings now
        cfg.for_uniform()  # and the uniform variant's
        return cfg._check()

    def _override(self, own: dict, where: str) -> ValueConfig:
        known = {f.name for f in dataclasses.fields(self)} - {
            "solver",
            "rollout",
            "rarl",
            "uniform",
        }
        bad = sorted(set(own) - known)
        if bad:
            raise TypeError(f"value.{where}: unknown key(s) {bad}; known: {sorted(known)}")
        out = copy.deepcopy(self)
        for key, val in own.items():
            setattr(out, key, {**self.network, **val} if key == "network" else val)
        return out

    def _check(self) -> ValueConfig:
        for key, allowed in (
            ("solver", SOLVERS),
            ("chosen", SOLVERS),
            ("optimizer", OPTIMIZERS),
            ("lr_schedule", LR_SCHEDULES),
            ("loss", LOSSES),
        ):
            if getattr(self, key) not in allowed:
                raise ValueError(
                    f"unknown value {key} {getattr(self, key)!r}; choose from {allowed}"
                )
        return self

    def for_uniform(self) -> ValueConfig:
        """The rollout solver's settings with the ``uniform`` keys over them."""
        out = self.for_solver("rollout")._override(self.uniform, "uniform")
        out.solver = "rollout"
        return out._check()

    def for_solver(self, solver: str) -> ValueConfig:
        """These settings with ``solver``'s own sub-mapping applied over the shared keys."""
        if solver not in SOLVERS:
            raise ValueError(f"unknown value solver {solver!r}; choose from {SOLVERS}")
        out = self._override(getattr(self, solver), solver)
        out.solver = solver
        return out._check()


@dataclass
class ValueFit:
    """A trained value network and what its training measured."""

    net: ValueNet
    solver: str
    curve: list[dict]  # learning-curve points (step, seconds, loss, val_* confusion)
    info: dict  # wall and data seconds, rows, optimizer steps, final gamma, settings

    def metrics(self) -> dict:
        """What the manifest records: ``info`` without settings, with the last curve point."""
        out = {k: v for k, v in self.info.items() if k != "settings"}
        out["validation"] = self.curve[-1] if self.curve else {}
        return out


def rarl_target(
    lm: torch.Tensor, h: torch.Tensor, final: torch.Tensor, v_next: torch.Tensor, gamma: float
) -> torch.Tensor:
    """The rarl regression target: the discounted backup through V(s+), max(l, h) at a final row.

    A final row has no recorded future, so its value is the one with no future.
    """
    y = discounted_backup(lm, h, v_next, gamma)
    return torch.where(final, torch.maximum(lm, h), y)


def gamma_at(step: int, cfg: ValueConfig) -> float:
    """The discount 1 - (1 - gamma_start) 0.5^k, k = step // gamma_period, at most gamma_max."""
    k = step // cfg.gamma_period
    return min(1.0 - (1.0 - cfg.gamma_start) * 0.5**k, cfg.gamma_max)


def lr_at(step: int, cfg: ValueConfig) -> float:
    """The learning rate of an update under ``cfg.lr_schedule``."""
    if cfg.lr_schedule == "step":
        return cfg.lr * cfg.lr_decay ** (step // cfg.gamma_period)
    if cfg.lr_schedule == "cosine":
        c = math.cos(math.pi * step / cfg.steps)
    else:  # cosine_to_last: the last update runs at min_lr
        c = math.cos(math.pi * (step / max(cfg.steps - 1, 1)))
    return cfg.min_lr + 0.5 * (cfg.lr - cfg.min_lr) * (1 + c)


class _Trainer:
    """Optimiser, loss, warm-up and learning curve of one training run."""

    def __init__(self, env, cfg: ValueConfig, val: ValidationSet | None):
        torch.manual_seed(cfg.seed)
        self.env, self.cfg, self.val = env, cfg, val
        self.net = build_value(env, cfg.network)
        self.squash = SymLog(float(cfg.network.get("value_scale", 0.0)))
        self.scale = float(cfg.network.get("target_scale", 1.0))  # labels / scale, then f
        self.best: tuple[float, int, dict] | None = None  # (F1, step, weights) if early stopping
        if cfg.optimizer == "adamw":
            self.opt = torch.optim.AdamW(
                self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
            )
        else:
            self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.curve: list[dict] = []
        self.t0 = time.perf_counter()
        self.step_count = 0

    def fit(self, aug: torch.Tensor, target: torch.Tensor) -> float:
        """One optimiser step of Huber regression of the MLP's estimate on ``target``.

        With ``sign_weight > 0`` a logistic term on the sign of the target is added, which
        concentrates the fit on the zero level set (the only thing the filter reads).
        """
        pred = self.net.raw(aug)
        if self.cfg.loss == "logistic":
            fail = (target > 0).to(pred.dtype)
            loss = torch.nn.functional.binary_cross_entropy_with_logits(
                pred / self.cfg.sign_temperature, fail
            )
        else:
            loss = torch.nn.functional.smooth_l1_loss(pred, target, beta=self.cfg.huber_beta)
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

    def warmup(self, progress: bool) -> None:
        """Fit max(l, h) on fresh uniform samples: the value with no future."""
        steps = self.cfg.warmup_steps
        for _ in tqdm(range(steps), desc="value warm-up", disable=not progress, leave=False):
            n = self.cfg.batch_size
            try:
                s = self.env.sample_states(n, self.gen)
                aug = torch.cat([s, self.env.sample_goals(n, self.gen)], dim=1)
                s, g = self.env.split(aug)
            except (AttributeError, NotImplementedError, ValueError) as exc:
                raise ValueError(
                    f"value.warmup_steps = {steps}, but the {self.env.name} task cannot sample "
                    f"uniform states ({exc}); set it to 0"
                ) from exc
            lm = self.squash(self.env.target_margin(s, g) / self.scale)
            h = self.squash(self.env.failure_margin(s, g) / self.scale)
            self.fit(aug, torch.maximum(lm, h))

    def record(self, loss: float, **extra) -> None:
        """Append a learning-curve point, with validation confusion when a set is given."""
        point = {
            "step": self.step_count,
            "seconds": round(time.perf_counter() - self.t0, 2),
            "phase": self.cfg.solver,
            "loss": loss,
            **extra,
        }
        if self.val is not None:
            self.net.eval()
            point.update({f"val_{k}": v for k, v in self.val.score(self.net).items() if k != "n"})
            self.net.train()
            f1 = point.get("val_f1", float("nan"))
            if self.cfg.early_stopping and (self.best is None or f1 > self.best[0]):
                self.best = (f1, self.step_count, copy.deepcopy(self.net.state_dict()))
        self.curve.append(point)

    def set_lr(self, lr: float) -> None:
        """Set the learning rate of every parameter group."""
        for group in self.opt.param_groups:
            group["lr"] = lr


def train_value(
    env,
    cfg: ValueConfig,
    data: TrajectoryBatch | Callable[[torch.Generator], TrajectoryBatch],
    val: ValidationSet | None = None,
    progress: bool = True,
) -> ValueFit:
    """Train ``cfg.solver`` on ``data`` (a batch, or a function of the run's generator).

    A function is called after the warm-up with the run's seeded generator, so that sampling
    the training starts is part of the seeded run.
    """
    cfg = cfg._check()
    tr = _Trainer(env, cfg, val)
    tr.warmup(progress)
    t_data = time.perf_counter()
    batch = data(tr.gen) if callable(data) else data
    data_seconds = time.perf_counter() - t_data
    sl, sh, sv = (tr.squash(v / tr.scale) for v in (batch.l, batch.h, batch.value))
    start_rows = torch.nonzero(batch.start)[:, 0]
    pool_rows = torch.nonzero(batch.pool)[:, 0]
    b_start = int(round(cfg.batch_size * cfg.start_fraction))
    if (b_start and not len(start_rows)) or (cfg.batch_size > b_start and not len(pool_rows)):
        raise ValueError("value training data has no start or no pool rows to draw from")
    target_net = None
    if cfg.solver == "rarl":
        target_net = copy.deepcopy(tr.net).eval()
        for p in target_net.parameters():
            p.requires_grad_(False)
    bar = tqdm(range(cfg.steps), desc=f"value ({cfg.solver})", disable=not progress)
    loss, gamma = float("nan"), None
    for i in bar:
        tr.set_lr(lr_at(i, cfg))
        parts = []
        if b_start:
            draw = torch.randint(0, len(start_rows), (b_start,), generator=tr.gen)
            parts.append(start_rows[draw])
        if cfg.batch_size > b_start:
            draw = torch.randint(0, len(pool_rows), (cfg.batch_size - b_start,), generator=tr.gen)
            parts.append(pool_rows[draw])
        idx = torch.cat(parts)
        if target_net is None:
            y = sv[idx]
        else:
            gamma = gamma_at(i, cfg)
            with torch.no_grad():
                v_next = target_net.squashed(batch.x[batch.next_index[idx]])
                y = rarl_target(sl[idx], sh[idx], batch.final[idx], v_next, gamma)
        loss = tr.fit(batch.x[idx], y)
        if target_net is not None:
            with torch.no_grad():
                for pt, po in zip(target_net.parameters(), tr.net.parameters(), strict=True):
                    pt.mul_(1.0 - cfg.tau).add_(po, alpha=cfg.tau)
        if (i + 1) % cfg.eval_every == 0 or i + 1 == cfg.steps:
            tr.record(loss, **({"gamma": gamma} if gamma is not None else {}))
            bar.set_postfix(
                loss=f"{loss:.4g}", f1=f"{tr.curve[-1].get('val_f1', float('nan')):.4f}"
            )
    best_step = None
    if tr.best is not None:  # early stopping: the best point's network
        tr.net.load_state_dict(tr.best[2])
        best_step = tr.best[1]
    tr.net.eval()
    info = {
        "solver": cfg.solver,
        "best_step": best_step,
        "wall_seconds": round(time.perf_counter() - tr.t0, 2),
        "data_seconds": round(data_seconds, 2),
        "labelled_states": len(batch),
        "trajectories": int(batch.start.sum()),
        "optimizer_steps": tr.step_count,
        "final_loss": loss,
        "final_gamma": gamma,
        "settings": dataclasses.asdict(cfg),
    }
    return ValueFit(net=tr.net, solver=cfg.solver, curve=tr.curve, info=info)


def value_filename(solver: str, chosen: str) -> str:
    """``value.pt`` for the chosen solver, ``value_<solver>.pt`` for the other."""
    return "value.pt" if solver == chosen else f"value_{solver}.pt"


# ------------------------------------------------------------ where the trajectories come from


def focus_starts(env, cfg: ValueConfig, gen: torch.Generator, models: Path | None):
    """(s, g) where ``cfg.focus_model`` is unsure (|V| < focus_band), drawn with ``gen``."""
    from salt_ros.core.model_store import load_model

    path = Path(cfg.focus_model)
    if not path.is_absolute() and models is not None:
        path = Path(models) / path
    net, _ = load_model(path.parent, path.name, kind="value", env_description=env.describe())
    s = env.sample_states(cfg.focus_pool, gen)
    g = env.sample_goals(cfg.focus_pool, gen)
    with torch.no_grad():
        v = torch.cat([net(a) for a in env.augment(s, g).split(65536)]).reshape(-1)
    keep = torch.nonzero(v.abs() < cfg.focus_band)[:, 0][: cfg.focus_trajectories]
    return s[keep], g[keep]


def rollout_source(
    env, policy, cfg: ValueConfig, progress: bool = True, models=None, rollouts=BATCHED
):
    """A batched task: roll the policy out from uniform (s, g) drawn with the run's generator.

    With ``focus_model``, also from the (s, g) where that value is unsure (``focus_starts``).
    """

    def make(gen: torch.Generator) -> TrajectoryBatch:
        s0 = env.sample_states(cfg.trajectories, gen)
        g0 = env.sample_goals(cfg.trajectories, gen)
        if cfg.focus_model and cfg.focus_trajectories > 0:
            fs, fg = focus_starts(env, cfg, gen, models)
            s0, g0 = torch.cat([s0, fs]), torch.cat([g0, fg])
        traj = rollouts.trajectories(env, policy, s0, g0, horizon=cfg.length, progress=progress)
        return TrajectoryBatch.from_rollouts(traj, truncate=cfg.truncate)

    return make


def record_policy_episodes(pool, policy_spec, n: int, seed_base: int, horizon: int, progress=True):
    """``n`` robosuite episodes of the policy: seeds ``seed_base + i``, goals cycling."""
    from salt_ros.rollouts.pool import EpisodeTask

    tasks = [EpisodeTask(seed_base + i, i % 3, horizon, record=True) for i in range(n)]
    return pool.run(tasks, policy_spec, progress, desc="value episodes")


def final_scene(r) -> object:
    """The scene after the last recorded action (the episode's outcome state)."""
    if r.final_scene is None:
        raise ValueError("episode was recorded without its final scene")
    return r.final_scene


def recorded_batches(
    env, policy, cfg: ValueConfig, offline: dict, progress: bool = True, rollouts=POOL
):
    """A simulator task: record training and validation episodes in its rollouts' pool."""
    from salt_ros.rollouts.pool import PolicySpec

    if cfg.trajectories < 1 or cfg.validation < 1:
        raise ValueError("value.trajectories and value.validation must both be >= 1")
    horizon = int(cfg.length or offline["sim"]["horizon"])
    with rollouts.open(offline) as pool:
        spec = PolicySpec.of_module(policy, "shipped")
        results = record_policy_episodes(
            pool, spec, cfg.trajectories + cfg.validation, cfg.seed_base, horizon, progress
        )
    finals = [final_scene(r) for r in results]
    cut = cfg.trajectories
    train = TrajectoryBatch.from_episodes(env, results[:cut], finals[:cut])
    held = TrajectoryBatch.from_episodes(env, results[cut:], finals[cut:])
    return train, ValidationSet.from_starts(held)


def main(argv: list[str] | None = None) -> None:
    """Command line: train the value network with each solver and export it."""
    import json

    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser
    from salt_ros.core.model_store import load_model, save_model
    from salt_ros.tasks import get_task

    ap = stage_parser(__doc__)
    ap.add_argument("--solvers", nargs="+", choices=SOLVERS, default=None)
    ap.add_argument(
        "--deployment",
        action="store_true",
        help="train on the config's deployment distribution and export its value_file",
    )
    ap.add_argument(
        "--uniform",
        action="store_true",
        help="the rollout solver on uniform data only (value.uniform over value.rollout), "
        "exported as value_uniform.pt: the value a focused value.pt draws its extra starts from",
    )
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    if args.deployment:
        if "deployment" not in cfg:
            raise SystemExit(f"{args.config} has no deployment section")
        cfg = deployment_config(cfg)
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    models = Path(cfg["paths"]["models"])
    art = Path(cfg["paths"]["artifacts"])
    art.mkdir(parents=True, exist_ok=True)
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    shared = ValueConfig.from_dict(cfg["value"])
    solvers = args.solvers or ([shared.chosen] if args.deployment else list(SOLVERS))
    recorded: dict[tuple, tuple] = {}
    if args.uniform:
        solvers = ["rollout"]
    for solver in solvers:
        vcfg = shared.for_uniform() if args.uniform else shared.for_solver(solver)

        def batched(rollouts, vcfg=vcfg, solver=solver):
            focus = Path(vcfg.focus_model) if vcfg.focus_model else None
            if focus is not None and vcfg.focus_trajectories > 0:
                where = focus if focus.is_absolute() else models / focus
                if not where.is_file():
                    raise SystemExit(
                        f"value.{solver}.focus_model {where} not found: train it first "
                        "(python -m salt_ros.learning.value --uniform; make models does)"
                    )
            data = rollout_source(env, policy, vcfg, models=models, rollouts=rollouts)
            return data, ValidationSet.make(env, policy, vcfg.validation, vcfg.seed)

        def pool(rollouts, vcfg=vcfg):  # one recording serves every solver with these settings
            key = (vcfg.trajectories, vcfg.validation, vcfg.seed_base, vcfg.length)
            if key not in recorded:
                recorded[key] = recorded_batches(env, policy, vcfg, cfg, rollouts=rollouts)
                # The RewardSum baseline trains on these same episodes.
                tag = "_deploy" if args.deployment else ""
                torch.save(dataclasses.asdict(recorded[key][0]), art / f"value_train{tag}.pt")
            return recorded[key]

        data, val = task.rollouts.dispatch(batched=batched, pool=pool)
        fit = train_value(env, vcfg, data, val)
        name = "value_uniform.pt" if args.uniform else value_filename(solver, shared.chosen)
        if args.deployment:
            name = cfg["value_file"] if solver == shared.chosen else f"value_{solver}_deploy.pt"
        curve = {**fit.info, "curve": fit.curve}
        tag = "uniform" if args.uniform else solver
        (art / f"curve_{tag}.json").write_text(json.dumps(curve, indent=1))
        save_model(
            fit.net,
            models,
            name,
            kind="value",
            env_description=env.describe(),
            config={
                **cfg["value"],
                "solver": solver,
                **({"variant": "uniform"} if args.uniform else {}),
                **({"sim": cfg["sim"]} if args.deployment else {}),
            },
            seed=vcfg.seed,
            metrics=fit.metrics(),
            input_dim=env.aug_dim,
        )
        v = fit.metrics()["validation"]
        print(
            f"{solver}: {models / name} in {fit.info['wall_seconds']} s; validation F1 "
            f"{v.get('val_f1', float('nan')):.4f}, FSR {v.get('val_fsr', float('nan')):.2f} %"
        )


if __name__ == "__main__":
    main()
