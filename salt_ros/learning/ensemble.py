"""The Ensemble baseline of Table II: M behaviour-cloned policies that disagree off the data.

Lakshminarayanan et al.'s deep ensemble, as the SALT paper uses it: M = 5 policies of the shipped
architecture, trained on the same demonstrations with different seeds, each on its own bootstrap
resample of the demonstration trajectories (drawn with replacement, whole trajectories, so the
held-out split stays per trajectory). At run time the monitor flags when the variance of the
members' actions exceeds epsilon at any step of the execution (``EnsembleMonitor``).

    python -m salt_ros.learning.ensemble --config params/nav_offline.yaml

writes ``ensemble_<k>.pt`` (k = 1..M) beside the policy (or into the section's ``folder``),
each with its manifest entry.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from tqdm import tqdm

from salt_ros.envs.base import Environment
from salt_ros.learning.bc import BCConfig, load_demonstrations, train_bc

#: Members of the ensemble, as in the paper.
MEMBERS = 5


def member_filename(k: int) -> str:
    """File of ensemble member ``k`` (1-based) in the model folder."""
    return f"ensemble_{k}.pt"


def bootstrap(demos: dict[str, np.ndarray], seed: int) -> dict[str, np.ndarray]:
    """A resample of the demonstrations: as many trajectories, drawn with replacement.

    A trajectory drawn twice gets two ids, so the held-out split of behaviour cloning still
    holds out whole trajectories.
    """
    rng = np.random.default_rng(seed)
    traj = demos["traj"]
    ids = np.unique(traj)
    drawn = rng.choice(ids, size=len(ids), replace=True)
    # Per-row arrays follow their rows; per-trajectory ones (such as the starts, one per id in
    # id order) follow the drawn trajectories.
    per_traj = {k for k, v in demos.items() if len(v) == len(ids) and len(v) != len(traj)}
    parts: dict[str, list] = {k: [] for k in demos}
    for new_id, old in enumerate(drawn):
        rows = traj == old
        for k, v in demos.items():
            if k == "traj":
                parts[k].append(np.full(int(rows.sum()), new_id))
            elif k in per_traj:
                parts[k].append(v[np.searchsorted(ids, old)][None])
            else:
                parts[k].append(v[rows])
    return {k: np.concatenate(v) for k, v in parts.items()}


def train_ensemble(
    env: Environment,
    demos: dict[str, np.ndarray],
    cfg: BCConfig,
    members: int = MEMBERS,
    resample: bool = True,
    seed_base: int = 1,
    progress: bool = True,
) -> list[tuple]:
    """Train ``members`` policies (seeds seed_base, seed_base + 1, ...); [(policy, record)]."""
    out = []
    for k in tqdm(range(members), desc="ensemble members", disable=not progress):
        seed = seed_base + k
        data = bootstrap(demos, seed) if resample else demos
        policy, record = train_bc(env, data, dataclasses.replace(cfg, seed=seed), progress=False)
        record = {**record, "seed": seed, "bootstrap": resample}
        out.append((policy, record))
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: train the ensemble from the task's demonstrations and export it."""
    from pathlib import Path

    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import save_model
    from salt_ros.envs import make_env

    ap = stage_parser(__doc__)
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    env = make_env(cfg["env"])
    section = dict(cfg.get("ensemble", {}))
    members = int(section.pop("members", MEMBERS))
    resample = bool(section.pop("bootstrap", True))
    seed_base = int(section.pop("seed_base", 1))
    # Where the members go: the task's model folder, unless the section says (the tabletop's
    # members are 4.4 MB each, too big to ship; they stay in the artifacts).
    folder = Path(section.pop("folder", cfg["paths"]["models"]))
    bc = BCConfig.from_dict({**cfg["bc"], **section})
    demos = load_demonstrations(cfg["paths"]["demos"])
    for k, (policy, record) in enumerate(
        train_ensemble(env, demos, bc, members, resample, seed_base), start=1
    ):
        path = save_model(
            policy,
            folder,
            member_filename(k),
            kind="ensemble_member",
            env_description=env.describe(),
            config={**dataclasses.asdict(bc), "seed": record["seed"], "bootstrap": resample},
            seed=record["seed"],
            metrics={k2: v for k2, v in record.items() if k2 != "history"},
            input_dim=env.aug_dim,
        )
        print(f"{path}: held-out MSE {record['best_val_mse']:.4f} (seed {record['seed']})")


if __name__ == "__main__":
    main()
