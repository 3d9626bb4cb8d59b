"""What the manipulation value needs, by experiment: data, the state, the labels' scale and loss.

On the recorded deployment episodes (:mod:`salt_ros.rollouts.episode_store`, episode ``i`` with
seed ``5,000,000 + i`` and goal ``i % 3``; objects +-4 cm, the arm's joints with 0.25 rad of
noise, the shipped BC policy):

- **test**: episodes ``0 .. test - 1`` (1,000). No training run and no choice sees them; every
  figure of the report is on their starts, against their recorded outcome.
- **validation**: the next ``validation`` episodes (400): early stopping (the learning-curve
  point of the best validation F1) and the thresholds chosen on data.
- **training**: the episodes after them; a run with ``n`` training episodes takes the first
  ``n`` of them, so it is the same run however many more have been recorded since.
- **calibration**: the store's last ``calibration`` episodes (4,000 .. 4,999), which no run
  trains or chooses on: the approvals of ``calibrate --deployment`` (training stops before).

Each run trains SALT's value with the rollout solver (exact labels along each recorded
episode, ``salt_ros.learning.value``) or the RewardSum baseline on the same episodes and inputs,
and is cached by its settings in ``artifacts/manip/study/`` (a stopped study resumes):

1. **data**: today's value (20D state, Huber on labels in metres) with ``n`` training episodes;
2. **state**: the 20D state, plus the arm's 7 joint angles, plus their velocities (at the
   largest of ``train_sizes`` that is recorded, so that these runs are cached across sessions);
3. **labels and loss**: Huber in metres (today), Huber on targets divided by ``target_scale``,
   and the logistic loss on the label's sign alone, with and without the structured network's
   bounds (the sign fits also get their own data curves);
4. **RewardSum** (exact discounted returns of the sparse reward) on the same inputs;
5. **a non-value reference**: gradient-boosted trees on the start states alone, per data size;
6. **the joint hypothesis, directly**: from ``probe_starts`` fresh starts, the arm moved along
   the null space of its end-effector Jacobian to other elbow postures with the same 20D state
   (within 1e-5), each run with the policy; how often the outcome changes with the posture.

    python -m salt_ros.evaluation.manip_study --config params/manip_offline.yaml [--only probe]

writes ``docs/manip/value_study.md``, ``.json`` and ``.png``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import time
from pathlib import Path

import torch

from salt_ros.core.metrics import value_confusion
from salt_ros.core.outcome import Outcome
from salt_ros.envs.tabletop_spec import TabletopTask
from salt_ros.learning.trajectories import TrajectoryBatch, ValidationSet

STATES = {
    "20D": "none",
    "20D + joint angles": "angles",
    "20D + angles + velocities": ("angles_velocities"),
}

#: The losses that fit only the label's sign; "unbounded": the same without the structured
#: network's projection onto its bounds (``network.structured: false``).
SIGN_FITS = {
    "logistic (sign)": {"value": {"loss": "logistic", "sign_temperature": 1.0}},
    "logistic (sign), unbounded": {
        "value": {"loss": "logistic", "sign_temperature": 1.0},
        "network": {"structured": False},
    },
}
UNBOUNDED = ("logistic (sign), unbounded",)


# ------------------------------------------------------------------ data
def splits(
    n_episodes: int, test: int, validation: int, calibration: int = 0, count: int | None = None
) -> dict[str, list[int]]:
    """Episode indices of the test, validation, training and calibration sets (module doc).

    Fixed blocks: more recorded episodes extend training at its end and move neither the test
    nor the validation set, so a run with ``n`` training episodes is the same run in a study
    of 2,000 episodes and in one of 5,000 (and is read from the cache). ``calibration``: the
    last episodes of the store's ``count`` are kept from every run and every choice, for
    :mod:`salt_ros.evaluation.calibrate`'s store protocol; training stops before them.
    """
    end_val = min(test + validation, n_episodes)
    count = n_episodes if count is None else int(count)
    first_cal = max(end_val, count - int(calibration)) if calibration else count
    return {
        "test": list(range(min(test, n_episodes))),
        "validation": list(range(min(test, n_episodes), end_val)),
        "train": list(range(end_val, min(n_episodes, first_cal))),
        "calibration": list(range(first_cal, min(n_episodes, count))) if calibration else [],
    }


class StudyData:
    """The recorded episodes, and trajectory batches of them per state variant (cached)."""

    def __init__(
        self,
        episodes: list,
        test: int,
        validation: int,
        calibration: int = 0,
        count: int | None = None,
    ):
        self.episodes = episodes
        self.split = splits(len(episodes), test, validation, calibration, count)
        self._batches: dict = {}

    def env(self, joints: str) -> TabletopTask:
        """The task with the given joints mode."""
        return TabletopTask(joints=joints)

    def batch(self, joints: str, which: str, n: int | None = None) -> TrajectoryBatch:
        """The rows of a split's (first ``n``) episodes for a state variant."""
        key = (joints, which, n)
        if key not in self._batches:
            idx = self.split[which][:n] if n else self.split[which]
            res = [self.episodes[i] for i in idx]
            self._batches[key] = TrajectoryBatch.from_episodes(
                self.env(joints), res, [r.final_scene for r in res]
            )
        return self._batches[key]

    def starts(self, joints: str, which: str) -> ValidationSet:
        """A split's start states and their true outcome."""
        return ValidationSet.from_starts(self.batch(joints, which))


# ------------------------------------------------------------------ scoring
def scores_at_starts(net, starts: ValidationSet) -> torch.Tensor:
    """The network's output on the starts (V, or RewardSum's return)."""
    from salt_ros.core.batching import batched_forward

    with torch.no_grad():
        return batched_forward(net, starts.aug)


def best_threshold(score: torch.Tensor, success: torch.Tensor, safe_below: bool) -> float:
    """The threshold of the best validation F1 (``score <= t`` safe, or ``>= t`` if not)."""
    s = score.double()
    cands = torch.unique(s)
    best, best_t = -1.0, 0.0
    for t in cands.tolist():
        pred = s <= t if safe_below else s >= t
        f1 = value_confusion(torch.where(pred, -1.0, 1.0), success).f1
        if f1 > best:
            best, best_t = f1, t
    return float(best_t)


def rates(pred_success: torch.Tensor, success: torch.Tensor) -> dict:
    """Table I's rates, F1, and the monitor's failure recall and flag precision."""
    c = value_confusion(torch.where(pred_success, -1.0, 1.0), success).as_dict()
    caught, missed, false = c["tfr"], c["fsr"], c["ffr"]
    c["failure_recall"] = caught / (caught + missed) if caught + missed else float("nan")
    c["flag_precision"] = caught / (caught + false) if caught + false else float("nan")
    return c


def f1_stderr(f1: float, n: int) -> float:
    """A rough standard error of an F1 on n points (binomial, as for a proportion)."""
    return math.sqrt(max(f1 * (1 - f1), 1e-9) / max(n, 1))


def study_data(cfg: dict, episodes: list) -> StudyData:
    """The study's splits of the recorded episodes, as the config sets them."""
    st = cfg["study"]
    return StudyData(
        episodes,
        int(st["test"]),
        int(st["validation"]),
        int(st.get("calibration", 0)),
        int(cfg["episodes"]["count"]),
    )


# ------------------------------------------------------------------ a non-value reference
def reference_runs(data: StudyData, sizes: list[int], states=("20D", "20D + joint angles")):
    """Gradient-boosted trees on the start states alone: how far the start predicts success.

    Not a value (no margins, no Bellman structure, one row per episode): a learner of another
    family on the same episodes, so that "the value stops at F1 x" can be told apart from "the
    start state predicts the outcome to F1 x". Trained on the first ``n`` training episodes'
    starts, early-stopped on a share of them; scored on the test starts at probability 1/2 and
    at the threshold chosen on the validation starts. Seconds each; not cached.
    """
    from sklearn.ensemble import HistGradientBoostingClassifier

    rows = []
    for state in states:
        j = STATES[state]
        val, test = data.starts(j, "validation"), data.starts(j, "test")
        for n in sizes:
            tr = ValidationSet.from_starts(data.batch(j, "train", n))
            if tr.success.all() or not tr.success.any():
                continue  # one class only: nothing to learn (tiny test stores)
            m = HistGradientBoostingClassifier(
                max_iter=300, learning_rate=0.05, early_stopping=n >= 100, random_state=0
            )
            m.fit(tr.aug.numpy(), tr.success.numpy())
            pv = torch.as_tensor(m.predict_proba(val.aug.numpy())[:, 1])
            pt = torch.as_tensor(m.predict_proba(test.aug.numpy())[:, 1])
            t = best_threshold(pv, val.success, safe_below=False)
            fixed, chosen = rates(pt >= 0.5, test.success), rates(pt >= t, test.success)
            rows.append(
                {
                    "kind": "reference",
                    "state": state,
                    "loss": "gradient-boosted trees (starts)",
                    "n": n,
                    "f1": fixed["f1"],
                    "f1_chosen": chosen["f1"],
                    "fsr": fixed["fsr"],
                    "ffr": fixed["ffr"],
                    "recall": fixed["failure_recall"],
                    "precision": fixed["flag_precision"],
                    "best_step": None,
                }
            )
    return rows


# ------------------------------------------------------------------ runs
def run_key(run: dict, data_ids: dict) -> str:
    """A run's cache name: its settings and which episodes it used."""
    text = json.dumps({"run": run, "data": data_ids}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def salt_run(data: StudyData, base_cfg: dict, run: dict, progress: bool) -> dict:
    """Train one value variant; its test and validation scores."""
    from salt_ros.learning.value import ValueConfig, train_value

    joints = STATES[run["state"]]
    env = data.env(joints)
    cfg = copy.deepcopy(base_cfg)
    cfg.update(run.get("value", {}))
    cfg["network"] = {**base_cfg.get("network", {}), **run.get("network", {})}
    vcfg = ValueConfig.from_dict(cfg).for_solver("rollout")
    train = data.batch(joints, "train", run["n"])
    val = data.starts(joints, "validation")
    fit = train_value(env, vcfg, train, val, progress=progress)
    return score_run(fit.net, data, joints, True, fit.info, fit.curve), fit.net


def rewardsum_run(data: StudyData, base_cfg: dict, run: dict, progress: bool) -> dict:
    """Train RewardSum on the same episodes and inputs; its scores."""
    from salt_ros.learning.rewardsum import RewardSumConfig, train_rewardsum_on_batch

    joints = STATES[run["state"]]
    env = data.env(joints)
    rs = RewardSumConfig.from_dict(base_cfg)
    net, record = train_rewardsum_on_batch(
        env, data.batch(joints, "train", run["n"]), rs, progress
    )
    return score_run(net, data, joints, False, record, [], fixed=rs.threshold), net


def score_run(net, data, joints, safe_below: bool, info, curve, fixed: float = 0.0) -> dict:
    """Test rates at the fixed rule and at the threshold chosen on validation."""
    val, test = data.starts(joints, "validation"), data.starts(joints, "test")
    v_val, v_test = scores_at_starts(net, val), scores_at_starts(net, test)
    chosen = best_threshold(v_val, val.success, safe_below)

    def predict(v, t):
        return v <= t if safe_below else v >= t

    return {
        "test_fixed": rates(predict(v_test, fixed), test.success),
        "test_chosen": rates(predict(v_test, chosen), test.success),
        "validation_fixed": rates(predict(v_val, fixed), val.success),
        "fixed_threshold": fixed,
        "chosen_threshold": chosen,
        "test_score_abs_median": float(v_test.abs().median()),
        "info": {k: v for k, v in info.items() if k != "settings"},
        "curve": curve,
    }


def plan(cfg: dict, n_train: int) -> list[dict]:
    """The study's runs: the data curve, the states, the losses, RewardSum."""
    st = cfg["study"]
    sizes = sorted({n for n in st["train_sizes"] if n < n_train} | {n_train})
    # The comparisons run at a listed size, not at "all": the same runs (read from the cache)
    # as more episodes are recorded. ``comparison_size`` fixes it; else the largest recorded.
    listed = [n for n in st["train_sizes"] if n <= n_train]
    n_cmp = max(listed) if listed else n_train
    if st.get("comparison_size") is not None:
        n_cmp = min(int(st["comparison_size"]), n_train)
    today = {"state": "20D", "loss": "huber (m)"}
    runs = [{"kind": "salt", **today, "n": n} for n in sizes]
    # The sign fits' own data curves (the shipped loss), with and without the structured
    # network's bounds (its projection keeps the sign and loses the ranking: docs/calibration.md)
    for loss, extra in SIGN_FITS.items():
        runs += [
            {"kind": "salt", "state": "20D", "loss": loss, "n": n, **extra}
            for n in sizes
            if n != n_cmp
        ]
    for state in list(STATES)[1:]:
        runs.append({"kind": "salt", "state": state, "loss": "huber (m)", "n": n_cmp})
    for state in STATES:
        for loss, extra in (
            (
                "huber (scaled)",  # the same loss shape, targets of order one
                {
                    "network": {"target_scale": float(st["target_scale"])},
                    "value": {
                        "huber_beta": float(cfg["value"]["huber_beta"]) / float(st["target_scale"])
                    },
                },
            ),
            *SIGN_FITS.items(),
        ):
            if loss in UNBOUNDED and state != "20D":
                continue
            runs.append({"kind": "salt", "state": state, "loss": loss, "n": n_cmp, **extra})
    for state in STATES:
        runs.append({"kind": "rewardsum", "state": state, "loss": "mse (return)", "n": n_cmp})
    for n in sizes:  # RewardSum's own data curve, at the paper's state
        if n != n_cmp:
            runs.append({"kind": "rewardsum", "state": "20D", "loss": "mse (return)", "n": n})
    return runs


def run_all(
    cfg: dict, data: StudyData, store: str, progress: bool = True, budget: int | None = None
) -> list[dict]:
    """Every planned run, from the cache where it was run before with the same data.

    ``budget``: train at most this many runs that are not cached (None: all); the others are
    left out of the result, for a later session.

    ``store`` names the recorded episodes (the episode store's digest: simulator, policy,
    horizon, seeds). Each run leaves ``<key>.json`` (its scores) and ``<key>.pt`` (its network,
    TorchScript) in ``artifacts/manip/study/``; ``result["key"]`` names them.
    """
    ids = data_ids(data, store)
    runs = plan(cfg, len(data.split["train"]))
    out = []
    for k, run in enumerate(runs):
        done = cached_run(cfg, ids, run)
        if done is None and budget is not None and budget <= 0:
            continue  # left for a later session (the report lists it)
        if done is None and budget is not None:
            budget -= 1
        out.append(done or run_one(cfg, data, ids, run, f"{k + 1} of {len(runs)}", progress))
    return out


def data_ids(data: StudyData, store: str) -> dict:
    """What names a run's data besides its ``n`` (its training episodes)."""
    return {
        "store": store,
        "first_seed": data.episodes[0].seed,
        "test": len(data.split["test"]),
        "validation": len(data.split["validation"]),
    }


def _run_files(cfg: dict, ids: dict, run: dict) -> tuple[dict, str, Path, Path]:
    base = {**cfg["value"], **cfg["study"]["value"]} if run["kind"] == "salt" else cfg["rewardsum"]
    key = run_key({**run, "base": base}, ids)
    folder = Path(cfg["paths"]["artifacts"]) / "study"
    return base, key, folder / f"{key}.json", folder / f"{key}.pt"


def cached_run(cfg: dict, ids: dict, run: dict) -> dict | None:
    """A run's result where it ran before with the same settings and data, else None."""
    _, _, path, net_path = _run_files(cfg, ids, run)
    if path.is_file() and net_path.is_file():
        return json.loads(path.read_text())
    return None


def run_one(
    cfg: dict, data: StudyData, ids: dict, run: dict, label: str = "", progress: bool = True
) -> dict:
    """One run, from ``artifacts/<task>/study/<key>`` where it ran before with the same data."""
    done = cached_run(cfg, ids, run)
    if done is not None:
        return done
    base, key, path, net_path = _run_files(cfg, ids, run)
    path.parent.mkdir(parents=True, exist_ok=True)
    print(f"study run {label}: {run}", flush=True)
    t0 = time.perf_counter()
    fn = salt_run if run["kind"] == "salt" else rewardsum_run
    scores, net = fn(data, base, run, progress)
    result = {"run": run, "key": key, "base": base, **scores}
    result["seconds"] = round(time.perf_counter() - t0, 1)
    torch.jit.script(net.eval()).save(str(net_path))  # before the json: it marks done
    path.write_text(json.dumps(result, default=float))
    return result


# ------------------------------------------------------------------ the null-space probe
def probe(cfg: dict, progress: bool = True) -> dict:
    """Outcomes of the same 20D start with other elbow postures (see the module doc)."""
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.rollouts.kinds import POOL
    from salt_ros.rollouts.pool import EpisodeTask, PolicySpec

    st = cfg["study"]
    amps = [float(a) for a in st["probe_amplitudes"]]
    env = TabletopTask()
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    tasks, starts = [], []
    for k in range(int(st["probe_starts"])):
        seed, goal = int(st["probe_seed_base"]) + k, k % 3
        s0 = sim.reset(seed)
        q0 = sim.joints()[:7]
        postures = [(0.0, q0)] + [
            (a, q) for a, q in sim.null_space_postures(amps) if q is not None
        ]
        x0 = env.augment(
            torch.tensor(s0, dtype=torch.float32)[None], torch.tensor([[float(goal)]])
        )
        gap = 0.0
        for _, q in postures[1:]:
            s = sim.set_arm(q)
            x = env.augment(
                torch.tensor(s, dtype=torch.float32)[None], torch.tensor([[float(goal)]])
            )
            gap = max(gap, float((x - x0).abs().max()))
        starts.append(
            {"seed": seed, "goal": goal, "postures": [a for a, _ in postures], "state_gap": gap}
        )
        for _, q in postures:
            tasks.append(EpisodeTask(seed, goal, int(cfg["sim"]["horizon"]), arm=tuple(q)))
    policy, info = load_model(cfg["paths"]["models"], "policy.pt", kind="policy")
    # Cached per chunk of starts (a stopped probe resumes), keyed by everything that decides
    # its episodes.
    size = int(st.get("probe_chunk", 10))
    key = hashlib.sha256(
        json.dumps(
            {
                "sim": cfg["sim"],
                "policy": info["sha256"],
                "amplitudes": amps,
                "seed_base": int(st["probe_seed_base"]),
                "chunk": size,
            },
            sort_keys=True,
            default=str,
        ).encode()
    ).hexdigest()[:16]
    folder = Path(cfg["paths"]["artifacts"]) / "study" / f"probe_{key}"
    folder.mkdir(parents=True, exist_ok=True)
    first = [0]  # index of each start's first task
    for s in starts:
        first.append(first[-1] + len(s["postures"]))
    chunks = [range(c, min(c + size, len(starts))) for c in range(0, len(starts), size)]
    outcomes: dict[int, list[int]] = {}
    for c, idx in enumerate(chunks):
        path = folder / f"chunk_{c:03d}.json"
        if path.is_file():
            saved = json.loads(path.read_text())
            if saved.get("seeds") == [starts[i]["seed"] for i in idx]:
                outcomes.update({i: o for i, o in zip(idx, saved["outcomes"], strict=True)})
    todo = [i for i in range(len(starts)) if i not in outcomes]
    pending = {i: {} for i in todo}
    run_tasks = [(i, j) for i in todo for j in range(first[i], first[i + 1])]

    def keep(t: int, result) -> None:
        i, j = run_tasks[t]
        pending[i][j] = int(result.outcome)
        c = i // size
        if all(
            len(pending.get(k, {})) == len(starts[k]["postures"])
            for k in chunks[c]
            if k not in outcomes
        ):
            for k in chunks[c]:
                if k not in outcomes:
                    outcomes[k] = [pending[k][j] for j in range(first[k], first[k + 1])]
            tmp = folder / f".chunk_{c:03d}.json.tmp"
            tmp.write_text(
                json.dumps(
                    {
                        "seeds": [starts[k]["seed"] for k in chunks[c]],
                        "outcomes": [outcomes[k] for k in chunks[c]],
                    }
                )
            )
            tmp.replace(folder / f"chunk_{c:03d}.json")

    if run_tasks:
        print(
            f"null-space probe {folder}: {len(starts) - len(todo)} of {len(starts)} starts "
            f"cached; simulating {len(run_tasks)} episodes",
            flush=True,
        )
    workers = int(st.get("probe_workers", cfg.get("workers", 2)))
    if run_tasks and workers > 0:
        sim.close()
        spec = PolicySpec.of_module(policy, info["sha256"])
        with POOL.open(cfg, workers) as pool:
            pool.run(
                [tasks[j] for _, j in run_tasks],
                spec,
                progress,
                desc="null-space probe",
                on_result=keep,
            )
    elif run_tasks:  # in this process (beside another run that holds the machine's Ray)
        from tqdm import tqdm

        from salt_ros.rollouts.pool import run_episode

        def act(x: torch.Tensor):
            with torch.inference_mode():
                return policy(x.unsqueeze(0))[0].numpy()

        for t, (_, j) in enumerate(tqdm(run_tasks, desc="null-space probe", disable=not progress)):
            keep(t, run_episode(sim, act, tasks[j], env))
        sim.close()
    else:
        sim.close()
    for i, s in enumerate(starts):
        s["outcomes"] = outcomes[i]
    with_alt = [s for s in starts if len(s["outcomes"]) > 1]
    changed = [s for s in with_alt if len(set(s["outcomes"])) > 1]
    success_changed = [
        s for s in with_alt if len({o == Outcome.REACHED for o in s["outcomes"]}) > 1
    ]
    ok = [[o == Outcome.REACHED for o in s["outcomes"]] for s in with_alt]
    others = [x for row in ok for x in row[1:]]
    agree = [x == row[0] for row in ok for x in row[1:]]
    return {
        "starts": len(starts),
        "nominal_success": sum(row[0] for row in ok),
        "other_postures": len(others),
        "other_postures_success": sum(others),
        "other_postures_agreeing": sum(agree),  # same success as the nominal posture's
        "failing_starts_rescued": sum(1 for row in ok if not row[0] and any(row[1:])),
        "succeeding_starts_broken": sum(1 for row in ok if row[0] and not all(row[1:])),
        "with_other_postures": len(with_alt),
        "outcome_changed": len(changed),
        "success_changed": len(success_changed),
        "amplitudes": amps,
        "max_state_gap": max(s["state_gap"] for s in starts),
        "episodes": len(tasks),
        "per_start": starts,
    }


# ------------------------------------------------------------------ what the report says
def summarise(results: list[dict]) -> list[dict]:
    """One row per run for the report's tables."""
    rows = []
    for r in results:
        run, t = r["run"], r["test_fixed"]
        rows.append(
            {
                "kind": run["kind"],
                "state": run["state"],
                "loss": run["loss"],
                "n": run["n"],
                "f1": t["f1"],
                "f1_chosen": r["test_chosen"]["f1"],
                "fsr": t["fsr"],
                "ffr": t["ffr"],
                "recall": t["failure_recall"],
                "precision": t["flag_precision"],
                "best_step": r["info"].get("best_step"),
            }
        )
    return rows


def comparison_n(rows: list[dict]) -> int:
    """The training episodes of the state and loss comparisons (see :func:`plan`)."""
    rows = [r for r in rows if r["kind"] != "reference"]
    return next((r["n"] for r in rows if r["state"] != "20D"), max(r["n"] for r in rows))


def summary(cfg: dict, data: StudyData | None, results: list[dict], probe_result, status=""):
    """Everything the report says, computed: the JSON payload :mod:`.manip_study_report` writes.

    ``data`` None (too few episodes recorded): only the probe and the status.
    """
    rows = summarise(results)
    payload = {"status": status, "rows": rows, "probe": probe_result, "runs": results}
    if data is not None and results:
        test = data.starts("none", "test")
        never = rates(torch.ones_like(test.success), test.success)
        split = data.split
        payload.update(
            episodes=len(data.episodes),
            split={k: len(v) for k, v in split.items()},
            validation_episodes=[split["validation"][0], split["validation"][-1]],
            test_failed_pct=100.0 * float((~test.success).float().mean()),
            never_flag=never,
            never_flag_stderr=f1_stderr(never["f1"], len(split["test"])),
        )
        sizes = sorted({r["n"] for r in rows if r["state"] == "20D"})
        payload["reference"] = reference_runs(data, sizes)
        best, shipped = chosen_run(results), chosen_run(results, ship_states(cfg))
        payload["chosen"] = {"best": best["key"], "shipped": shipped["key"]}
        n_cmp = comparison_n(rows)
        others = [r for r in results if r["run"]["n"] == n_cmp and r is not shipped]
        payload["paired_gaps"] = paired_gaps(cfg, data, shipped, others)
    return payload


def chosen_run(results: list[dict], states=None) -> dict:
    """The SALT value run with the best validation F1 at V <= 0 (never chosen on test).

    ``states``: only runs on these states (those the graph can feed); None: any.
    """
    salt = [
        r
        for r in results
        if r["run"]["kind"] == "salt" and (states is None or r["run"]["state"] in states)
    ]
    if not salt:
        raise ValueError(f"no SALT run on the states {states}")
    # Ties on F1 go to the better ranking of the validation starts (what a calibrated
    # threshold needs: docs/calibration.md), then to less data.
    return max(
        salt,
        key=lambda r: (
            round(r["validation_fixed"]["f1"], 6),
            r.get("validation_auc", 0.0),
            -r["run"]["n"],
        ),
    )


def auc(score: torch.Tensor, positive: torch.Tensor) -> float:
    """Area under the ROC curve of ``score`` ranking the positives first (ties count 1/2)."""
    s, pos = score.double().reshape(-1), positive.reshape(-1).bool()
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if not n_pos or not n_neg:
        return float("nan")
    ranks = torch.empty_like(s)
    order = torch.argsort(s)
    ranks[order] = torch.arange(1, s.numel() + 1, dtype=s.dtype)
    for v in torch.unique(s[order][1:][s[order][1:] == s[order][:-1]]):  # average tied ranks
        tied = s == v
        ranks[tied] = ranks[tied].mean()
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def add_validation_auc(cfg: dict, data: StudyData, results: list[dict]) -> None:
    """Give each SALT run its validation AUC (failures ranked above successes by V), cached.

    Computed from the run's saved network on the validation starts; written back into the
    run's JSON so that a later session reads it.
    """
    folder = Path(cfg["paths"]["artifacts"]) / "study"
    for r in results:
        if r["run"]["kind"] != "salt" or "validation_auc" in r:
            continue
        starts = data.starts(STATES[r["run"]["state"]], "validation")
        net = torch.jit.load(str(folder / f"{r['key']}.pt"))
        r["validation_auc"] = auc(scores_at_starts(net, starts).reshape(-1), ~starts.success)
        path = folder / f"{r['key']}.json"
        if path.is_file():
            path.write_text(json.dumps(r, default=float))


def ship_states(cfg: dict) -> list[str]:
    """The states a shipped value may take: what the graph's bridge publishes today."""
    return list(cfg["study"].get("ship_states", list(STATES)))


def _f1(pred: torch.Tensor, ok: torch.Tensor) -> float:
    tp = int((pred & ok).sum())
    wrong = int((pred & ~ok).sum()) + int((~pred & ok).sum())
    return 2 * tp / (2 * tp + wrong) if tp or wrong else float("nan")


def predictions_on_test(cfg: dict, data: StudyData, result: dict) -> tuple:
    """A run's predicted success on the test starts at its fixed rule, and the truth."""
    starts = data.starts(STATES[result["run"]["state"]], "test")
    net = torch.jit.load(str(Path(cfg["paths"]["artifacts"]) / "study" / f"{result['key']}.pt"))
    v = scores_at_starts(net, starts).reshape(-1)
    t = float(result["fixed_threshold"])
    return (v <= t if result["run"]["kind"] == "salt" else v >= t), starts.success


def paired_gaps(cfg: dict, data: StudyData, base: dict, others: list[dict], draws: int = 2000):
    """Test-F1 gaps of other runs over ``base`` on the same starts, with paired bootstrap CIs.

    Each draw resamples the test starts once for both runs, so what the two share (the starts'
    difficulty) cancels; what remains is the runs' difference (one training seed each).
    """
    pb, ok = predictions_on_test(cfg, data, base)
    gen = torch.Generator().manual_seed(0)
    idx = torch.randint(0, ok.shape[0], (draws, ok.shape[0]), generator=gen)
    out = []
    for other in others:
        po, _ = predictions_on_test(cfg, data, other)
        gaps = torch.tensor([_f1(po[i], ok[i]) - _f1(pb[i], ok[i]) for i in idx])
        lo, hi = torch.quantile(gaps, torch.tensor([0.025, 0.975], dtype=gaps.dtype)).tolist()
        out.append({"run": other["run"], "gap": _f1(po, ok) - _f1(pb, ok), "ci": [lo, hi]})
    return out


def export(cfg: dict, data: StudyData, results: list[dict], store: str, filename: str) -> Path:
    """Ship the run chosen on validation as ``filename`` beside the task's models.

    Its manifest entry records the run's settings, its training episodes and store, and its
    rates on the test starts (held out from every run and every choice).
    """
    from salt_ros.core.model_store import save_model

    best = chosen_run(results, ship_states(cfg))
    run = best["run"]
    env = data.env(STATES[run["state"]])
    net = torch.jit.load(str(Path(cfg["paths"]["artifacts"]) / "study" / f"{best['key']}.pt"))
    split = data.split
    metrics = {
        "selection": "best validation F1 at V <= 0 among the value study's SALT runs on "
        f"the states {ship_states(cfg)}",
        "study_run": best["key"],
        "episode_store": store,
        "training_episodes": run["n"],
        "validation_episodes": [split["validation"][0], split["validation"][-1]],
        "test_episodes": [split["test"][0], split["test"][-1]],
        "test": best["test_fixed"],
        "test_threshold_from_validation": best["test_chosen"],
        "validation": best["validation_fixed"],
        "best_step": best["info"].get("best_step"),
    }
    config = {**best["base"], **run.get("value", {}), "run": run}
    return save_model(
        net,
        Path(cfg["paths"]["models"]),
        filename,
        kind="value",
        env_description=env.describe(),
        config=config,
        seed=int(best["base"].get("seed", 0)),
        metrics=metrics,
        input_dim=env.aug_dim,
    )


def export_rewardsum(
    cfg: dict, data: StudyData, results: list[dict], store: str, filename: str
) -> Path:
    """Ship RewardSum trained on the chosen SALT run's state and training episodes.

    Table II then compares the two learned values on the same input and the same episodes
    (trained here if the study did not run that pair). Its threshold is RewardSum's fixed one.
    """
    from salt_ros.core.model_store import save_model

    chosen = chosen_run(results, ship_states(cfg))["run"]
    run = {"kind": "rewardsum", "state": chosen["state"], "loss": "mse (return)", "n": chosen["n"]}
    result = run_one(cfg, data, data_ids(data, store), run, "for the export")
    env = data.env(STATES[run["state"]])
    net = torch.jit.load(str(Path(cfg["paths"]["artifacts"]) / "study" / f"{result['key']}.pt"))
    split = data.split
    metrics = {
        "selection": "the state and training episodes of the shipped value's study run",
        "study_run": result["key"],
        "episode_store": store,
        "training_episodes": run["n"],
        "test_episodes": [split["test"][0], split["test"][-1]],
        "test": result["test_fixed"],
        "test_threshold_from_validation": result["test_chosen"],
        "validation": result["validation_fixed"],
        **{k: v for k, v in result["info"].items() if k != "seconds"},
    }
    return save_model(
        net,
        Path(cfg["paths"]["models"]),
        filename,
        kind="rewardsum",
        env_description=env.describe(),
        config={**result["base"], "run": run},
        seed=int(result["base"].get("seed", 0)),
        metrics=metrics,
        input_dim=env.aug_dim,
    )


def main(argv: list[str] | None = None) -> None:
    """Command line: the study on the recorded episodes, and the probe."""
    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser
    from salt_ros.core.model_store import read_manifest
    from salt_ros.evaluation.manip_study_report import write_report
    from salt_ros.rollouts.episode_store import store_of

    ap = stage_parser(__doc__)
    ap.add_argument("--only", choices=("runs", "probe"), default=None)
    ap.add_argument("--episodes", type=int, default=None, help="default: every recorded chunk")
    ap.add_argument(
        "--export",
        metavar="FILE",
        default=None,
        help="ship the SALT run chosen on validation as FILE in the task's model folder",
    )
    ap.add_argument(
        "--export-rewardsum",
        metavar="FILE",
        default=None,
        help="with --export: ship RewardSum trained on the chosen run's state and episodes",
    )
    ap.add_argument(
        "--max-new-runs",
        type=int,
        default=None,
        metavar="K",
        help="train at most K runs that are not cached; the report lists the rest as not run",
    )
    args = ap.parse_args(argv)
    cfg = deployment_config(load_stage_config(args))
    sha = read_manifest(cfg["paths"]["models"])["models"]["policy.pt"]["sha256"]
    store = store_of(cfg, sha)
    art = Path(cfg["paths"]["artifacts"])
    probe_path = art / "study" / "probe.json"
    probe_result = json.loads(probe_path.read_text()) if probe_path.is_file() else None
    if args.only in (None, "probe"):  # from its cached chunks where it ran before
        probe_result = probe(cfg)
        probe_path.parent.mkdir(parents=True, exist_ok=True)
        probe_path.write_text(json.dumps(probe_result, indent=1))
    if args.only == "probe":
        print({k: v for k, v in probe_result.items() if k != "per_start"})
        return
    want = args.episodes or int(cfg["episodes"]["count"])
    episodes = store.recorded_prefix(want)
    test, validation = int(cfg["study"]["test"]), int(cfg["study"]["validation"])
    least = test + validation + min(int(n) for n in cfg["study"]["train_sizes"])
    out = Path(cfg["paths"]["report"])
    if len(episodes) < least:
        status = (
            f"partial: the runs need {least:,} recorded episodes (test {test:,}, validation "
            f"{validation:,}, the smallest training size); {len(episodes):,} are recorded "
            "(`make manip-episodes` resumes the recording). Only the null-space probe has run."
        )
        if args.export:
            raise SystemExit(f"nothing to export: {status}")
        write_report(cfg, summary(cfg, None, [], probe_result, status), out)
        print(status)
        return
    if args.export_rewardsum and not args.export:
        raise SystemExit("--export-rewardsum ships RewardSum beside --export's value: name both")
    data = study_data(cfg, episodes)
    results = run_all(cfg, data, store.key.digest(), budget=args.max_new_runs)
    add_validation_auc(cfg, data, results)
    count = int(cfg["episodes"]["count"])
    parts = []
    if len(episodes) < count:
        parts.append(
            f"{len(episodes):,} of the {count:,} episodes are recorded, so the data curve "
            f"stops at {len(data.split['train']):,} training episodes"
        )
    left = len(plan(cfg, len(data.split["train"]))) - len(results)
    if left:
        parts.append(f"{left} planned runs have not run yet (`--max-new-runs`); not shown")
    status = "partial: " + "; ".join(parts) if parts else ""
    payload = summary(cfg, data, results, probe_result, status)
    write_report(cfg, payload, out)
    if args.export:
        path = export(cfg, data, results, store.key.digest(), args.export)
        print(f"shipped {path} (study run {chosen_run(results, ship_states(cfg))['key']})")
    if args.export_rewardsum:
        path = export_rewardsum(cfg, data, results, store.key.digest(), args.export_rewardsum)
        print(f"shipped {path}")
    for r in payload["rows"]:
        print(r)


if __name__ == "__main__":
    main()
