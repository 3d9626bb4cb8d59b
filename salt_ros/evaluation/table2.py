"""Table II: SALT as a runtime monitor, beside the baselines and the trivial monitors.

The paper's protocol: per seed, uniform (state, goal) pairs (free starts, not near the
boundary), ground truth from rollouts of the base policy, a raised flag the positive class;
rates in percent of pairs, mean and standard deviation over seeds, F1 =
TNR / (TNR + (FPR + FNR) / 2) (``salt_ros.core.metrics.flag_rates``), with failure recall and
flag precision beside it. Rows: SALT (flags V > threshold), the Ensemble (flags when the members'
action variance exceeds epsilon at any step of the rollout), and the references "never flag"
and "always flag". The Ensemble's epsilon is also swept, and the sweep's best F1 reported, so
the comparison does not rest on one threshold.

    python -m salt_ros.evaluation.table2 --config params/nav_offline.yaml

writes ``table2.md``, ``table2.json`` and ``table2.png`` into the task's report folder.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.metrics import flag_rates
from salt_ros.core.model_store import load_model, read_manifest
from salt_ros.core.seeds import block
from salt_ros.learning.ensemble import MEMBERS
from salt_ros.rollouts.kinds import BATCHED, POOL
from salt_ros.safety.monitor import EnsembleMonitor, LearnedValueMonitor, RewardSumMonitor
from salt_ros.tasks import get_task

#: The paper's Table II F1 column, for the report.
PAPER_F1 = {
    "dubins": {"ensemble": 0.80, "rewardsum": 0.72, "salt": 0.95},
    "robosuite": {"ensemble": 0.65, "rewardsum": 0.81, "salt": 0.83},
}
RATES = ("tnr", "tpr", "fpr", "fnr", "f1", "recall", "precision")
#: Seeds of Table II pairs start here, apart from every training and Table I seed.
SEED_OFFSET = block("table2_draws").start


def seed_pairs(env, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` uniform pairs of seed ``seed``: free starts and goals."""
    gen = torch.Generator().manual_seed(SEED_OFFSET + seed)
    return env.sample_free_states(n, gen), env.sample_goals(n, gen)


def seed_rows(s, g, success, peak, value, threshold: float, ensemble, sweep, rewardsum):
    """Every monitor's rates on one seed's pairs, the Ensemble's sweep and the failure %.

    ``peak`` [N] is the largest action variance of the members along each rollout.
    """
    n = s.shape[0]
    flags = {
        "salt": value.values(s, g) > threshold,
        "ensemble": peak > ensemble.epsilon,
        "never flag": torch.zeros(n, dtype=torch.bool),
        "always flag": torch.ones(n, dtype=torch.bool),
    }
    if rewardsum is not None:
        flags["rewardsum"] = rewardsum.flags(s, g)
    rows = {name: flag_rates(f, success) for name, f in flags.items()}
    swept = {f"{eps:g}": flag_rates(peak > eps, success) for eps in sweep}
    return rows, swept, 100.0 * float((~success).float().mean())


def evaluate_seed(
    env,
    policy,
    value,
    threshold: float,
    ensemble,
    sweep,
    n: int,
    seed: int,
    rewardsum=None,
    rollouts=BATCHED,
):
    """One seed: every monitor's rates, and the Ensemble's rates over the epsilon sweep.

    ``rewardsum`` is a ``RewardSumMonitor`` or None.
    """
    s, g = seed_pairs(env, n, seed)
    peak = torch.zeros(n)  # the largest disagreement seen along each rollout, to its outcome

    def observe(rows: torch.Tensor, aug: torch.Tensor) -> None:
        peak[rows] = torch.maximum(peak[rows], ensemble.variance(aug))

    success = rollouts.outcomes(env, policy, s, g, observe=observe).success
    return seed_rows(s, g, success, peak, value, threshold, ensemble, sweep, rewardsum)


def _mean_std(values: list[float]) -> dict:
    vals = [v for v in values if not math.isnan(v)]
    if not vals:
        return {"mean": float("nan"), "std": float("nan")}
    return {"mean": statistics.fmean(vals), "std": statistics.pstdev(vals)}


def aggregate(per_seed: list[dict]) -> dict:
    """Mean and standard deviation over seeds of every rate of every row."""
    names = per_seed[0].keys()
    return {name: {r: _mean_std([s[name][r] for s in per_seed]) for r in RATES} for name in names}


def sweep_summary(sweeps: list[dict], sweep: list[float]) -> tuple[dict, float | None]:
    """The Ensemble's epsilon sweep over seeds, and the epsilon of the best mean F1."""
    if not sweep:
        return {}, None
    table = aggregate(sweeps)
    return table, max(table, key=lambda e: table[e]["f1"]["mean"])


def evaluate(cfg: dict, progress: bool = True) -> dict:
    """Table II for the config's task, by its rollouts (batched tensors or the simulator pool)."""

    def pool(rollouts):
        episodes = cfg.get("table2", {}).get("episodes", "pool")
        if episodes not in ("store", "pool"):
            raise ValueError(f"table2.episodes is {episodes!r}; expected 'store' or 'pool'")
        if episodes == "store":
            return evaluate_store(cfg, progress)
        return evaluate_pool(cfg, progress, rollouts)

    return get_task(cfg["env"]["name"]).rollouts.dispatch(
        batched=lambda rollouts: evaluate_batched(cfg, progress, rollouts), pool=pool
    )


def evaluate_batched(cfg: dict, progress: bool = True, rollouts=BATCHED) -> dict:
    """Table II of a task with tensor dynamics: ``table2.seeds`` x ``pairs`` uniform pairs."""
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    t2 = cfg.get("table2", {})
    models = Path(cfg["paths"]["models"])
    policy, _ = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    value = LearnedValueMonitor.from_folder(env, models)
    ens = t2.get("ensemble", {})
    ensemble = EnsembleMonitor.from_folder(
        env,
        float(ens.get("epsilon", 2.5)),
        models,
        # as many members as were trained (the ensemble section), unless the table says
        int(ens.get("members", cfg.get("ensemble", {}).get("members", MEMBERS))),
    )
    sweep = [float(e) for e in ens.get("sweep", [])]
    rewardsum = None
    if "rewardsum.pt" in read_manifest(models)["models"]:
        rewardsum = RewardSumMonitor.from_folder(env, models)
    threshold = float(t2.get("salt_threshold", 0.0))
    n, seeds = int(t2.get("pairs", 1000)), int(t2.get("seeds", 10))
    t0 = time.perf_counter()
    per_seed, sweeps, failed = [], [], []
    for seed in tqdm(range(seeds), desc="Table II seeds", disable=not progress):
        rows, swept, fail_pct = evaluate_seed(
            env, policy, value, threshold, ensemble, sweep, n, seed, rewardsum, rollouts
        )
        per_seed.append(rows)
        sweeps.append(swept)
        failed.append(fail_pct)
    head = {"task": task.name, "env": env.name, "pairs_per_seed": n, "seeds": seeds}
    monitors = (threshold, ensemble, rewardsum)
    return _result(head, env, monitors, per_seed, sweeps, sweep, failed, t0)


def _result(head: dict, env, monitors, per_seed, sweeps, sweep, failed, t0: float) -> dict:
    """Table II's result: ``head`` (which runs), the monitors' settings, the seeds' rows."""
    threshold, ensemble, rewardsum = monitors
    sweep_table, best = sweep_summary(sweeps, sweep)
    return {
        **head,
        "salt_threshold": threshold,
        "ensemble_epsilon": ensemble.epsilon,
        "ensemble_members": len(ensemble.members),
        "rewardsum_threshold": rewardsum.threshold if rewardsum is not None else None,
        "failed_pct": _mean_std(failed),
        "table": aggregate(per_seed),
        "per_seed": per_seed,
        "epsilon_sweep": sweep_table,
        "best_epsilon": best,
        "paper_f1": PAPER_F1.get(env.name, {}),
        "seconds": round(time.perf_counter() - t0, 1),
    }


# ------------------------------------------------------------------ the simulator (tabletop)

#: Episode seeds of the tabletop's Table II: seed k uses POOL_SEED_BASE + 1,000,000 k + i,
#: apart from the demonstrations (1e6), BC (2e6, 3e6), value (4e6, 4.5e6), Fig. 6 (9e6) and
#: Table I's candidates (1e7 (k + 1)).
POOL_SEED_BASE = block("table2").start


def pool_seed_tasks(n: int, seed: int, horizon: int) -> list:
    """The ``n`` recorded episodes of one seed: fresh starts, goals uniform over the objects."""
    from salt_ros.envs.tabletop_spec import OBJECT_IDS
    from salt_ros.rollouts.pool import EpisodeTask

    gen = torch.Generator().manual_seed(SEED_OFFSET + seed)
    goals = torch.randint(0, len(OBJECT_IDS), (n,), generator=gen).tolist()
    t2 = block("table2")
    return [EpisodeTask(t2.at(seed, i), g, horizon, record=True) for i, g in enumerate(goals)]


def cached_seed(cfg: dict, spec, seed: int):
    """(the cached episodes of ``seed`` if their settings match, else None; the key; path)."""
    n = int(cfg["table2"].get("pairs", 1000))
    key = {"seed": seed, "pairs": n, "sim": cfg["sim"], "policy": spec.version}
    path = Path(cfg["paths"]["artifacts"]) / f"table2_seed{seed}.pt"
    if path.is_file():
        cached = torch.load(path, weights_only=False)
        if cached.get("key") == key:
            return cached, key, path
    return None, key, path


def pool_seed_episodes(cfg: dict, pool, spec, seed: int, progress: bool) -> dict:
    """One seed's episodes, from the cache in the artifacts when it matches, else simulated.

    What is kept per episode is what every monitor needs: the start scene, the scenes the
    policy acted in (the Ensemble's per-step check), the goal and the outcome.
    """
    from salt_ros.core.outcome import Outcome

    cached, key, path = cached_seed(cfg, spec, seed)
    if cached is not None:
        return cached
    n, horizon = key["pairs"], int(cfg["sim"]["horizon"])
    res = pool.run(
        pool_seed_tasks(n, seed, horizon), spec, progress, desc=f"Table II rollouts (seed {seed})"
    )
    data = {
        "key": key,
        "goal": torch.tensor([r.goal for r in res], dtype=torch.float32).unsqueeze(1),
        "success": torch.tensor([r.outcome == Outcome.REACHED for r in res]),
        "outcome": torch.tensor([r.outcome for r in res]),
        "start": torch.stack(
            [
                torch.as_tensor(r.scenes[0] if r.steps else r.final_scene, dtype=torch.float32)
                for r in res
            ]
        ),
        "acting": [torch.as_tensor(r.scenes, dtype=torch.float32) for r in res],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(data, path)
    return data


def pool_seed_rows(env, data: dict, value, threshold: float, ensemble, sweep, rewardsum):
    """Every monitor's rates on one seed's recorded episodes, and the Ensemble's sweep."""
    s, g, success = data["start"], data["goal"], data["success"]
    peak = _peaks(env, data, ensemble)
    return seed_rows(s, g, success, peak, value, threshold, ensemble, sweep, rewardsum)


def store_seed_data(episodes: list, states_of) -> dict:
    """Table II's data of recorded store episodes (as ``pool_seed_episodes`` keeps it).

    ``states_of(episode)`` gives an episode's states [T + 1, D] (the scenes, and the joints
    where a monitor's state adds them), the last row being the final one.
    """
    from salt_ros.core.outcome import Outcome

    rows = [states_of(r) for r in episodes]
    return {
        "goal": torch.tensor([r.goal for r in episodes], dtype=torch.float32).unsqueeze(1),
        "success": torch.tensor([r.outcome == Outcome.REACHED for r in episodes]),
        "outcome": torch.tensor([r.outcome for r in episodes]),
        "start": torch.stack([x[0] for x in rows]),
        "acting": [x[:-1] for x in rows],
    }


def episode_states(r, joints: bool) -> torch.Tensor:
    """An episode's scenes and final scene (with the arm's joints if ``joints``), float32."""
    import numpy as np

    scenes = np.concatenate([r.scenes.reshape(-1, 30), r.final_scene.reshape(1, 30)])
    if joints:
        scenes = np.concatenate(
            [scenes, np.concatenate([r.joints, r.final_joints.reshape(1, -1)])], axis=1
        )
    return torch.as_tensor(scenes, dtype=torch.float32)


def evaluate_store(cfg: dict, progress: bool = True) -> dict:
    """Table II on the recorded deployment episodes' held-out test set (no new simulation).

    Seed k is test episodes ``k * pairs .. (k + 1) * pairs - 1`` of the episode store (the
    value study's test set: no model was trained or chosen on them). Each monitor sees the
    state its model was trained on (its manifest's environment). The Ensemble is scored at the
    paper's epsilon and at the epsilon of the best F1 on the store's validation episodes,
    never on the pairs it is scored on.
    """
    from salt_ros.core.config import deployment_config
    from salt_ros.envs import env_of_model
    from salt_ros.evaluation.manip_study import best_threshold, splits
    from salt_ros.rollouts.episode_store import store_of

    cfg = deployment_config(cfg)
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    t2 = cfg["table2"]
    models = Path(cfg["paths"]["models"])
    manifest = read_manifest(models)
    value_file = cfg.get("value_file", "value.pt")
    vent = manifest["models"][value_file]
    venv = env_of_model(vent, manifest["env"])
    value = LearnedValueMonitor.from_folder(venv, models, value_file)
    ens = t2.get("ensemble", {})
    ens_folder = Path(cfg.get("ensemble", {}).get("folder", models))
    members = int(ens.get("members", cfg.get("ensemble", {}).get("members", MEMBERS)))
    ensemble = EnsembleMonitor.from_folder(
        env, float(ens.get("epsilon", task.ensemble_epsilon)), ens_folder, members
    )
    sweep = [float(e) for e in ens.get("sweep", [])]
    rewardsum = renv = None
    if "rewardsum.pt" in manifest["models"]:
        renv = env_of_model(manifest["models"]["rewardsum.pt"], manifest["env"])
        rewardsum = RewardSumMonitor.from_folder(renv, models)
    threshold = float(t2.get("salt_threshold", 0.0))
    n, seeds = int(t2.get("pairs", 100)), int(t2.get("seeds", 10))
    store = store_of(cfg, manifest["models"]["policy.pt"]["sha256"])
    test = int(cfg["study"]["test"])
    if n * seeds > test:
        raise ValueError(f"{seeds} seeds x {n} pairs need {n * seeds} test episodes; {test}")
    episodes = store.recorded_prefix(int(cfg["episodes"]["count"]))
    if len(episodes) < test:
        raise ValueError(f"the store holds {len(episodes)} episodes; Table II needs {test}")
    joints = {
        "value": venv.state_space.dim > 30,
        "rewardsum": renv is not None and renv.state_space.dim > 30,
    }
    t0 = time.perf_counter()

    def seed_of(eps: list) -> tuple[dict, dict]:
        plain = store_seed_data(eps, lambda r: episode_states(r, False))
        rich = {
            k: store_seed_data(eps, lambda r, j=j: episode_states(r, j)) for k, j in joints.items()
        }
        return plain, rich

    # Operating points chosen on the validation episodes (never on scored ones): the Ensemble's
    # epsilon, and SALT's and RewardSum's thresholds beside their fixed rules.
    val_ids = splits(len(episodes), test, int(cfg["study"]["validation"]))["validation"]
    val_eps = [episodes[i] for i in val_ids]
    plain_val, rich_val = seed_of(val_eps)
    peak_val = _peaks(env, plain_val, ensemble)
    chosen = max(sweep, key=lambda e: flag_rates(peak_val > e, plain_val["success"])["f1"])
    tau_salt = best_threshold(
        value.values(rich_val["value"]["start"], plain_val["goal"]), plain_val["success"], True
    )
    tau_rs = None
    if rewardsum is not None:
        tau_rs = best_threshold(
            rewardsum.values(rich_val["rewardsum"]["start"], plain_val["goal"]),
            plain_val["success"],
            True,
        )
    # The same monitors watching every state the policy acts in, as the Ensemble does: a flag
    # at any step, thresholds from validation (the value's and RewardSum's are start-state fits).
    watchers = {"salt": (value.values, "value")}
    if rewardsum is not None:
        watchers["rewardsum"] = (rewardsum.values, "rewardsum")
    tau_any = {
        name: best_threshold(
            _episode_max(step_scores(fn, rich_val[key]["acting"], plain_val["goal"])),
            plain_val["success"],
            True,
        )
        for name, (fn, key) in watchers.items()
    }
    leads: dict[str, list] = {}
    per_seed, sweeps, failed = [], [], []
    for k in tqdm(range(seeds), desc="Table II seeds", disable=not progress):
        plain, rich = seed_of(episodes[k * n : (k + 1) * n])
        e_steps = _ensemble_steps(env, plain, ensemble)
        peak = _episode_max(e_steps)
        s_v, g = rich["value"]["start"], plain["goal"]
        ok = plain["success"].tolist()
        for name, eps in (
            ("ensemble", ensemble.epsilon),
            ("ensemble (validation epsilon)", chosen),
        ):
            leads.setdefault(name, []).extend(zip(first_flag_lead(e_steps, eps), ok, strict=True))
        rows, swept, fail_pct = seed_rows(
            s_v, g, plain["success"], peak, value, threshold, ensemble, sweep, None
        )
        rows["ensemble (validation epsilon)"] = flag_rates(peak > chosen, plain["success"])
        rows["salt (validation threshold)"] = flag_rates(
            value.values(s_v, g) > tau_salt, plain["success"]
        )
        if rewardsum is not None:
            v_rs = rewardsum.values(rich["rewardsum"]["start"], g)
            rows["rewardsum"] = flag_rates(
                rewardsum.flags(rich["rewardsum"]["start"], g), plain["success"]
            )
            rows["rewardsum (validation threshold)"] = flag_rates(v_rs > tau_rs, plain["success"])
        for name, (fn, key) in watchers.items():
            steps = step_scores(fn, rich[key]["acting"], g)
            row = f"{name} (any step, validation threshold)"
            rows[row] = flag_rates(_episode_max(steps) > tau_any[name], plain["success"])
            leads.setdefault(row, []).extend(
                zip(first_flag_lead(steps, tau_any[name]), ok, strict=True)
            )
        per_seed.append(rows)
        sweeps.append(swept)
        failed.append(fail_pct)
    sweep_table, best = sweep_summary(sweeps, sweep)
    return {
        "task": task.name,
        "env": env.name,
        "pairs_per_seed": n,
        "seeds": seeds,
        "seed_list": list(range(seeds)),
        "source": f"episode store {store.folder}, test episodes 0-{n * seeds - 1}",
        "distribution": {"sim": cfg["sim"], "value_file": value_file},
        "salt_threshold": threshold,
        "value_state": vent.get("env", manifest["env"]).get("joints", "none"),
        "ensemble_epsilon": ensemble.epsilon,
        "ensemble_validation_epsilon": chosen,
        # flag when V > this (SALT) / when threshold - R > this (RewardSum): from validation
        "salt_validation_threshold": tau_salt,
        "rewardsum_validation_offset": tau_rs,
        "any_step_validation_thresholds": tau_any,
        "dt": float(env.dt),
        # acting steps (0.1 s each on the tabletop) from a flag to a failing episode's end
        "lead_steps": {
            name: lead_summary([a for a, _ in pairs], torch.tensor([b for _, b in pairs]))
            for name, pairs in leads.items()
        },
        "ensemble_members": len(ensemble.members),
        "ensemble_bootstrap": bool(cfg.get("ensemble", {}).get("bootstrap", False)),
        "rewardsum_threshold": rewardsum.threshold if rewardsum is not None else None,
        "failed_pct": _mean_std(failed),
        "table": aggregate(per_seed),
        "per_seed": per_seed,
        "epsilon_sweep": sweep_table,
        "best_epsilon": best,
        "paper_f1": PAPER_F1.get(env.name, {}),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def _peaks(env, data: dict, ensemble) -> torch.Tensor:
    """The members' largest disagreement over the states the policy acted in, per episode."""
    return _episode_max(_ensemble_steps(env, data, ensemble))


def _episode_max(steps: list[torch.Tensor]) -> torch.Tensor:
    """Each episode's largest score over its steps [N]."""
    return torch.stack([s.max() for s in steps])


def _ensemble_steps(env, data: dict, ensemble) -> list[torch.Tensor]:
    """The members' disagreement at each state the policy acted in, per episode."""
    g = data["goal"]
    out = []
    for i, scenes in enumerate(data["acting"]):
        if scenes.shape[0]:
            aug = env.augment(scenes, g[i].expand(scenes.shape[0], 1))
            out.append(ensemble.variance(aug))
        else:
            out.append(torch.zeros(1))
    return out


def step_scores(values, acting: list[torch.Tensor], goal: torch.Tensor) -> list[torch.Tensor]:
    """A monitor's score (``values(s, g)``, flag above) at each state each episode acted in.

    One batched call over all episodes' states, split back per episode; an episode without
    acting states scores -inf (nothing to flag).
    """
    sizes = [int(a.shape[0]) for a in acting]
    if not sum(sizes):
        return [torch.full((1,), -math.inf) for _ in acting]
    goals = torch.cat([goal[i].expand(k, goal.shape[1]) for i, k in enumerate(sizes)])
    scores = values(torch.cat(acting), goals)
    parts = torch.split(scores, sizes)
    return [p if p.numel() else torch.full((1,), -math.inf) for p in parts]


def first_flag_lead(steps: list[torch.Tensor], threshold: float) -> list[int | None]:
    """Per episode, how many acting steps remain from the first score above ``threshold``.

    None where the score never exceeds it. A flag at the start of an episode of T acting steps
    leads by T; a flag at its last acting state by 1.
    """
    out: list[int | None] = []
    for s in steps:
        above = torch.nonzero(s > threshold)
        out.append(None if not above.numel() else int(s.numel() - int(above[0])))
    return out


def lead_summary(leads: list[int | None], success: torch.Tensor) -> dict:
    """Median and quartiles of the lead (acting steps) of the flags raised on failing episodes."""
    caught = [k for k, ok in zip(leads, success.tolist(), strict=True) if k is not None and not ok]
    if not caught:
        return {"n": 0, "median": float("nan"), "q1": float("nan"), "q3": float("nan")}
    q = torch.quantile(
        torch.tensor(caught, dtype=torch.float64),
        torch.tensor([0.25, 0.5, 0.75], dtype=torch.float64),
    )
    return {"n": len(caught), "q1": float(q[0]), "median": float(q[1]), "q3": float(q[2])}


def evaluate_pool(cfg: dict, progress: bool = True, rollouts=POOL) -> dict:
    """Table II in the simulator, on the config's deployment distribution.

    Seeds ``table2.first_seed`` .. + ``table2.seeds`` are simulated (or read from their cache);
    every cached seed of the same settings is reported beside them.
    """
    from salt_ros.core.config import deployment_config
    from salt_ros.rollouts.pool import PolicySpec

    cfg = deployment_config(cfg)
    task = get_task(cfg["env"]["name"])
    env = task.make_env()
    t2 = cfg["table2"]
    models = Path(cfg["paths"]["models"])
    policy, pentry = load_model(models, "policy.pt", kind="policy", env_description=env.describe())
    value_file = cfg.get("value_file", "value.pt")
    value = LearnedValueMonitor.from_folder(env, models, value_file)
    ens = t2.get("ensemble", {})
    ensemble = EnsembleMonitor.from_folder(
        env,
        float(ens.get("epsilon", task.ensemble_epsilon)),
        Path(cfg.get("ensemble", {}).get("folder", models)),
        int(ens.get("members", cfg.get("ensemble", {}).get("members", MEMBERS))),
    )
    sweep = [float(e) for e in ens.get("sweep", [])]
    rewardsum = (
        RewardSumMonitor.from_folder(env, models)
        if "rewardsum.pt" in read_manifest(models)["models"]
        else None
    )
    threshold = float(t2.get("salt_threshold", 0.0))
    first, count = int(t2.get("first_seed", 0)), int(t2.get("seeds", 1))
    spec = PolicySpec.of_module(policy, pentry["sha256"])
    t0 = time.perf_counter()
    art = Path(cfg["paths"]["artifacts"])
    wanted = set(range(first, first + count))
    cached = {int(p.stem.removeprefix("table2_seed")) for p in art.glob("table2_seed*.pt")}
    per_seed, sweeps, failed, seeds_done = [], [], [], []
    with rollouts.open(cfg) as pool:
        for seed in sorted(wanted | cached):
            if seed in wanted:
                data = pool_seed_episodes(cfg, pool, spec, seed, progress)
            else:  # an earlier run's seed: reported only if it had these settings
                data = cached_seed(cfg, spec, seed)[0]
                if data is None:
                    continue
            rows, swept, fail_pct = pool_seed_rows(
                env, data, value, threshold, ensemble, sweep, rewardsum
            )
            per_seed.append(rows)
            sweeps.append(swept)
            failed.append(fail_pct)
            seeds_done.append(seed)
    head = {
        "task": task.name,
        "env": env.name,
        "pairs_per_seed": int(t2.get("pairs", 1000)),
        "seeds": len(seeds_done),
        "seed_list": seeds_done,
        "distribution": {"sim": cfg["sim"], "value_file": value_file},
    }
    monitors = (threshold, ensemble, rewardsum)
    return _result(head, env, monitors, per_seed, sweeps, sweep, failed, t0)


def main(argv: list[str] | None = None) -> None:
    """Command line: evaluate Table II for a task and write its report."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.evaluation.table2_report import format_table, save

    args = stage_parser(__doc__).parse_args(argv)
    cfg = load_stage_config(args)
    result = evaluate(cfg)
    path = save(result, cfg)
    print(format_table(result))
    print(f"report: {path} ({result['seconds']} s)")


if __name__ == "__main__":
    main()
