"""Calibration: thresholds whose approvals and suggestions fail at most alpha of the time.

Two operating points, calibrated apart because their goals come from different distributions:

- (a) approval: a request (uniform start and goal) is executed when V(s; g) <= tau_a;
- (b) suggestion: a request rejected at tau_a gets the goal filter's closest goal with
  V <= tau_b, and that goal is executed when the person accepts.

From rollouts on seeds that no training, selection or Table I run used, each threshold is
chosen by ``salt_ros.core.calibration`` (Clopper-Pearson bounds, fixed-sequence testing over a
grid fixed in the config), then checked on further fresh seeds: the measured failure rates with
their confidence intervals, and the cost (requests still approved, suggestions still made,
how far they move). The result goes into the value model's manifest, where the monitor and the
goal filter take their thresholds from.

    python -m salt_ros.evaluation.calibrate --task nav
    python -m salt_ros.evaluation.calibrate --task manip

writes ``calibration.md``, ``calibration.json`` and ``calibration.png`` into the task's report
folder. The manipulation task also reports its deployment distribution (Table II's starts).
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from tqdm import tqdm

from salt_ros.core.calibration import (
    calibrate,
    choose,
    clopper_pearson_interval,
    clopper_pearson_upper,
    make_grid,
    min_approved,
    sequence_stopped,
)
from salt_ros.core.config import load_stage_config, stage_parser
from salt_ros.core.model_store import load_model, set_calibration, sha256_of
from salt_ros.core.seeds import CALIBRATION_DRAWS, block
from salt_ros.rollouts.kinds import BATCHED
from salt_ros.safety.goal_filter import (
    DISCRETE,
    Evaluation,
    FilterConfig,
    GoalFilter,
    Request,
    Status,
)
from salt_ros.safety.goal_search import ContinuousSearchConfig, alternatives_at_thresholds
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.tasks import TASKS, get_task

#: Generator seeds of the batched task's calibration and test draws (apart from Table II's
#: 20,000 + k and every training seed).
BATCHED_SEEDS = {
    name: block("calibration_draws").at(0, k) for k, name in enumerate(CALIBRATION_DRAWS)
}
#: Episode seeds of the simulated task: calibration and test starts (apart from Table II's
#: 200,000,000 + 1,000,000 k and every other stage's).
POOL_SEEDS = {
    name: block("calibration_episodes").at(k, 0) for k, name in enumerate(CALIBRATION_DRAWS)
}


@dataclass
class Suggestions:
    """What the goal filter did with rejected requests at one suggestion threshold."""

    made: torch.Tensor  # bool [R]: a suggestion was made
    failed: torch.Tensor  # bool [R]: it was made and its rollout failed
    distance: torch.Tensor  # [R]: its distance from the request (NaN where none)


def grid_of(section: dict) -> list[float]:
    """The config's grid, ``{start, stop, step}``."""
    return make_grid(float(section["start"]), float(section["stop"]), float(section["step"]))


def measured(k: int, n: int, delta: float) -> dict:
    """A measured failure rate with its two-sided (1 - delta) Clopper-Pearson interval."""
    lo, hi = clopper_pearson_interval(k, n, delta) if n else (0.0, 1.0)
    return {"failures": k, "n": n, "rate": k / n if n else math.nan, "ci": [lo, hi]}


def _filter(env, ta: float, tb: float, search: ContinuousSearchConfig, seed: int, sim=None):
    """A goal filter on the monitor's operating point (ta, tb): what the graph runs."""
    own = dataclasses.replace(search, threshold=math.nan)  # the monitor's thresholds rule
    return GoalFilter(env, FilterConfig(search=own, seed=seed), similarity=sim)


def _evaluator(monitor, state, ta: float, tb: float):
    def evaluate(goals: torch.Tensor) -> Evaluation:
        return Evaluation(monitor.values_at(state, goals), 0.0, 0, "salt", ta, tb, "calibration")

    return evaluate


def or_never(t: float | None) -> float:
    """A certified threshold, or -inf where none is (nothing approved)."""
    return -math.inf if t is None else float(t)


def goal_grid(env, k: int) -> torch.Tensor:
    """About ``k`` goals on a regular grid over the goal space, [M, goal_dim]."""
    lo, hi = env.goal_space.low_tensor(), env.goal_space.high_tensor()
    d = lo.shape[0]
    per_axis = k if d == 1 else max(2, round(k ** (1.0 / d)))
    axes = [lo[i] + (hi[i] - lo[i]) * torch.linspace(0, 1, per_axis) for i in range(d)]
    return torch.cartesian_prod(*axes).reshape(-1, d)


# ----------------------------------------------------------------------------- batched task
class BatchedTask:
    """Calibration draws of a task with tensor dynamics (navigation): rollouts are cheap."""

    SEEDS = BATCHED_SEEDS

    def __init__(self, cfg: dict, progress: bool, rollouts=BATCHED):
        task = get_task(cfg["env"]["name"])
        self.env = task.make_env()
        self.cfg, self.progress, self.runner = cfg, progress, rollouts
        models = Path(cfg["paths"]["models"])
        self.policy, _ = load_model(
            models, "policy.pt", kind="policy", env_description=self.env.describe()
        )
        self.value_file = cfg["calibration"].get("value_file", "value.pt")
        self.monitor = LearnedValueMonitor.from_folder(self.env, models, self.value_file)
        self.search = ContinuousSearchConfig(
            **{k: v for k, v in cfg.get("search", {}).items() if k != "threshold"}
        )
        self.rollouts = 0

    def outcomes(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        """Failed [N] (not reached safely) of the policy's rollouts."""
        self.rollouts += s.shape[0]
        return ~self.runner.outcomes(self.env, self.policy, s, g).success

    def requests(self, n: int, which: str):
        """``n`` uniform requests (free starts, goals) of a seed set, their V and failures."""
        gen = torch.Generator().manual_seed(self.SEEDS[which])
        s = self.env.sample_free_states(n, gen)
        g = self.env.sample_goals(n, gen)
        return s, g, self.monitor.values(s, g), self.outcomes(s, g)

    def rejected(self, n: int, which: str, ta: float):
        """``n`` requests of a seed set that tau_a rejects (no rollout needed), ids None."""
        gen = torch.Generator().manual_seed(self.SEEDS[which])
        s = self.env.sample_free_states(8 * n, gen)
        g = self.env.sample_goals(8 * n, gen)
        keep = torch.nonzero(self.monitor.values(s, g) > ta)[:, 0][:n]
        return s[keep], g[keep], None

    def suggestions(self, s, g, ids, ta: float, thresholds: list[float], seed: int):
        """The goal filter's suggestions for rejected requests at (ta, tb), tb in ``thresholds``.

        Yields one :class:`Suggestions` per threshold, in order; rollouts are made as each is
        asked for. Request i is searched with the filter's generator seeded ``seed + i`` (so its
        draws are independent of the other requests'), and every threshold is answered from
        one set of draws (``alternatives_at_thresholds``: what the filter proposes, one call
        instead of one per threshold; ``test_calibrate_stage`` checks it against the filter).
        """
        rows = [
            alternatives_at_thresholds(
                self.env,
                lambda goals, i=i: self.monitor.values_at(s[i], goals),
                g[i],
                thresholds,
                self.search,
                torch.Generator().manual_seed(seed + i),
            )
            for i in tqdm(range(s.shape[0]), desc="searches", disable=not self.progress)
        ]
        for col in range(len(thresholds)):
            found = [r[col] for r in rows]
            made = torch.tensor([f is not None for f in found], dtype=torch.bool)
            dist = torch.tensor([f[1] if f is not None else math.nan for f in found])
            failed = torch.zeros_like(made)
            if bool(made.any()):
                goals = torch.stack([f[0] for f in found if f is not None])
                failed[made] = self.outcomes(s[made], goals.reshape(-1, g.shape[1]))
            yield Suggestions(made, failed, dist)

    def feasible_somewhere(self, s: torch.Tensor, ids, k: int = 401) -> torch.Tensor:
        """Whether some goal of a grid over the goal space succeeds from each start.

        About ``k`` goals: k points on a 1-D goal space, round(k ** (1 / d)) per axis on a d-D
        one (a 2-D space: 20 x 20).
        """
        goals = goal_grid(self.env, k)
        k = goals.shape[0]
        ss = s.repeat_interleave(k, 0)
        gg = goals.repeat(s.shape[0], 1)
        return (~self.outcomes(ss, gg)).reshape(s.shape[0], k).any(1)


# --------------------------------------------------------------------------- simulated task
class PoolTask:
    """Calibration draws of a simulated task (manipulation): every rollout is an episode."""

    SEEDS = POOL_SEEDS
    CACHE = "calibration_episodes.pt"

    def __init__(self, cfg: dict, progress: bool, pool):
        from salt_ros.rollouts.pool import PolicySpec
        from salt_ros.similarity import measure_for_env

        task = get_task(cfg["env"]["name"])
        self.env = task.make_env()
        self.cfg, self.progress, self.pool = cfg, progress, pool
        models = Path(cfg["paths"]["models"])
        policy, pentry = load_model(
            models, "policy.pt", kind="policy", env_description=self.env.describe()
        )
        self.spec = PolicySpec.of_module(policy, pentry["sha256"])
        self.value_file = cfg["calibration"].get("value_file", "value.pt")
        self.monitor = LearnedValueMonitor.from_folder(self.env, models, self.value_file)
        self.similarity = measure_for_env(
            self.env, cfg["calibration"].get("similarity", "euclidean")
        )
        self.search = ContinuousSearchConfig()
        self.horizon = int(cfg["sim"]["horizon"])
        self.used: set[tuple[int, int]] = set()
        key = {"sim": cfg["sim"], "policy": pentry["sha256"]}
        self.cache_path = Path(cfg["paths"]["artifacts"]) / self.CACHE
        self.cache: dict = {}
        if self.cache_path.is_file():
            saved = torch.load(self.cache_path, weights_only=False)
            if saved.get("key") == key:
                self.cache = saved["episodes"]
        self.key = key

    def _run(self, pairs: list[tuple[int, int]], max_steps: int | None, desc: str) -> dict:
        """Outcomes (or start scenes, ``max_steps`` 0) of (seed, goal) episodes, cached."""
        from salt_ros.rollouts.pool import EpisodeTask

        steps = self.horizon if max_steps is None else max_steps
        todo = sorted({p for p in pairs if (p[0], p[1], steps) not in self.cache})
        if todo:
            tasks = [EpisodeTask(seed, goal, steps, record=steps == 0) for seed, goal in todo]
            for t, r in zip(
                todo, self.pool.run(tasks, self.spec, self.progress, desc), strict=True
            ):
                self.cache[(t[0], t[1], steps)] = (
                    torch.as_tensor(r.final_scene, dtype=torch.float32)
                    if steps == 0
                    else not r.success
                )
            self.cache_path.parent.mkdir(parents=True, exist_ok=True)
            torch.save({"key": self.key, "episodes": self.cache}, self.cache_path)
        if steps:  # episodes this calibration uses, run now or read from the cache
            self.used.update(pairs)
        return {p: self.cache[(p[0], p[1], steps)] for p in pairs}

    @property
    def rollouts(self) -> int:
        """Episodes used so far (each (seed, object) once), whether run now or cached."""
        return len(self.used)

    def starts(self, which: str, n: int):
        """``n`` start scenes of a seed set, with a uniform requested object each."""
        seeds = [self.SEEDS[which] + i for i in range(n)]
        scenes = self._run([(s, 0) for s in seeds], 0, f"{which} starts")
        gen = torch.Generator().manual_seed(self.SEEDS[which])
        goals = torch.randint(0, len(self.env.object_ids()), (n,), generator=gen)
        return seeds, torch.stack([scenes[(s, 0)] for s in seeds]), goals

    def requests(self, n: int, which: str):
        """Requests of a seed set, their V and the outcomes of their episodes."""
        seeds, s, g = self.starts(which, n)
        out = self._run(list(zip(seeds, g.tolist(), strict=True)), None, f"{which} episodes")
        failed = torch.tensor([out[(a, b)] for a, b in zip(seeds, g.tolist(), strict=True)])
        return s, g.float().unsqueeze(1), self.monitor.values(s, g.float().unsqueeze(1)), failed

    def rejected(self, n: int, which: str, ta: float):
        """Starts of a seed set whose request tau_a rejects (``n`` drawn: V needs no episode).

        Their ids are their episode seeds.
        """
        seeds, s, g = self.starts(which, n)
        v = self.monitor.values(s, g.float().unsqueeze(1))
        cap = self.cfg["calibration"].get(f"{which}_max_rejected", n)
        keep = torch.nonzero(v > ta)[:, 0][: int(cap)]
        return s[keep], g[keep].float().unsqueeze(1), [seeds[i] for i in keep.tolist()]

    def suggestions(self, s, g, ids, ta: float, thresholds: list[float], seed: int):
        """The filter's suggestion (the most similar object with V <= tb) and its episode.

        Yields one :class:`Suggestions` per threshold tb, in order; episodes are run (or read
        from the cache) as each is asked for.
        """
        objects = self.env.object_ids()
        for tb in thresholds:
            filt = _filter(self.env, ta, tb, self.search, seed, self.similarity)
            made = torch.zeros(s.shape[0], dtype=torch.bool)
            chosen: list[tuple[int, int] | None] = []
            dist = torch.full((s.shape[0],), math.nan)
            for i in range(s.shape[0]):
                req = Request(f"c{i}", DISCRETE, object_id=objects[int(g[i, 0])])
                d = filt.decide(req, _evaluator(self.monitor, s[i], ta, tb))
                if d.status == Status.ALTERNATIVE:
                    made[i], dist[i] = True, d.distance
                    chosen.append((ids[i], objects.index(d.proposed.object_id)))
                else:
                    chosen.append(None)
            out = self._run([c for c in chosen if c], None, "suggestion episodes")
            failed = torch.tensor([bool(out[c]) if c else False for c in chosen])
            yield Suggestions(made, failed, dist)

    def feasible_somewhere(self, s: torch.Tensor, ids) -> torch.Tensor:
        """Whether some object can be lifted from each rejected start (all three episodes)."""
        n_obj = len(self.env.object_ids())
        out = self._run([(seed, o) for seed in ids for o in range(n_obj)], None, "feasibility")
        return torch.tensor([any(not out[(seed, o)] for o in range(n_obj)) for seed in ids])


class StoreTask(PoolTask):
    """The deployment distribution, approvals from recorded episodes (the store protocol).

    The approval threshold is calibrated on the episode store's calibration block (its last
    ``study.calibration`` episodes, which no value study run trains or chooses on) and tested on
    its test block (episodes ``0 .. study.test - 1``: the shipped value was chosen on
    validation, never on them). Each is a start with its requested object (episode ``i``: goal
    ``i % 3``) and the recorded outcome of the policy's episode: what a fresh rollout of that
    (seed, object) gives, since an episode is a pure function of its task. Suggestions need
    episodes of other objects from the same start, which the store does not hold: they run on
    fresh deployment seeds through the pool, as in :class:`PoolTask`.
    """

    BLOCKS = {"approve": "calibration", "test": "test"}
    CACHE = "calibration_episodes_deploy.pt"  # another distribution: its own cache

    def __init__(self, cfg: dict, progress: bool, pool, episodes: list, split: dict):
        super().__init__(cfg, progress, pool)
        self.episodes, self.split = episodes, split
        need = int(cfg["study"].get("calibration", 0))
        if len(split["calibration"]) < need or not need:
            raise SystemExit(
                f"the store's calibration block needs {need:,} episodes (study.calibration) "
                f"and holds {len(split['calibration']):,}: record the store first "
                "(python -m salt_ros.rollouts.episode_store)"
            )

    def requests(self, n: int, which: str):
        """The first ``n`` recorded episodes of a block: starts, goals, V and outcomes."""
        if which not in self.BLOCKS:
            return super().requests(n, which)
        eps = [self.episodes[i] for i in self.split[self.BLOCKS[which]][:n]]
        s = torch.stack([torch.as_tensor(e.scenes[0], dtype=torch.float32) for e in eps])
        g = torch.tensor([[float(e.goal)] for e in eps])
        failed = torch.tensor([not e.success for e in eps])
        self.used.update((e.seed, e.goal) for e in eps)
        return s, g, self.monitor.values(s, g), failed


# -------------------------------------------------------------------------------- protocol
def calibrate_task(draws, cfg: dict) -> dict:
    """Both operating points from calibration draws, then the test on fresh ones."""
    c = cfg["calibration"]
    alpha, method = float(c["alpha"]), c.get("method", "fixed_sequence")
    # ``delta`` is 1 - the confidence of each point; with ``split`` it is the joint level and
    # each point gets half of it, so approvals and suggestions hold together at 1 - delta.
    split = bool(c.get("split", False))
    delta = float(c["delta"]) / 2 if split else float(c["delta"])
    joint = min(1.0, 2 * delta)
    grid_a, grid_b = grid_of(c["approve_grid"]), grid_of(c["suggest_grid"])
    t0 = time.perf_counter()
    # (a) approvals, on uniform requests
    s, g, v, failed = draws.requests(int(c["approve_requests"]), "approve")
    cal_a = calibrate(v, failed, grid_a, alpha, delta, method)
    rollouts_a = draws.rollouts
    ta = or_never(cal_a.tau)
    # (b) suggestions, on the requests tau_a rejects; one filter run per threshold tested
    sb, gb, ids = draws.rejected(int(c["suggest_requests"]), "suggest", ta)
    rows = []
    found = draws.suggestions(sb, gb, ids, ta, grid_b, seed=int(c.get("seed", 0)))
    for sug in tqdm(
        found, total=len(grid_b), desc="suggestion thresholds", disable=not draws.progress
    ):
        rows.append((int(sug.made.sum()), int(sug.failed.sum())))
        if method == "fixed_sequence" and sequence_stopped(rows, alpha, delta):
            break  # larger thresholds are not tested: no rollouts for them
    grid_b_tested = grid_b[: len(rows)]
    cal_b = choose(rows, grid_b_tested, alpha, delta, method, total=sb.shape[0])
    cal_b.grid = list(grid_b)
    tb = or_never(cal_b.tau)
    # the trade-off of (b) on the calibration draws, at every threshold the sequence tested
    curve_b = [
        {
            "tau": t,
            "made": made,
            "failures": fails,
            "bound": clopper_pearson_upper(fails, made, delta),
            "suggested_of_rejected": made / max(1, sb.shape[0]),
        }
        for t, (made, fails) in zip(grid_b_tested, rows, strict=True)
    ]
    rollouts_b = draws.rollouts - rollouts_a
    # the test, on fresh seeds
    test = test_point(draws, c, ta, tb, grid_a, delta)
    return {
        "env": draws.env.name,
        "value_file": draws.value_file,
        "approve": cal_a.as_dict() | {"rollouts": rollouts_a, "seed": draws.SEEDS["approve"]},
        "suggest": cal_b.as_dict()
        | {
            "rollouts": rollouts_b,
            "seed": draws.SEEDS["suggest"],
            "rejected": sb.shape[0],
            "curve": curve_b,
        },
        "min_approved": min_approved(alpha, delta),
        "joint_delta": joint,
        "test": test,
        "rollouts": draws.rollouts,
        "seconds": time.perf_counter() - t0,
    }


def test_point(draws, c: dict, ta: float, tb: float, grid_a: list[float], delta: float) -> dict:
    """Failure rates and availability at (ta, tb) on fresh seeds, and the trade-off curves."""
    s, g, v, failed = draws.requests(int(c["test_requests"]), "test")
    ok = v <= ta
    feasible = ~failed
    curve_a = [
        {
            "tau": t,
            "bound": clopper_pearson_upper(
                int(((v <= t) & failed).sum()), int((v <= t).sum()), delta
            ),
            "availability": float(((v <= t) & feasible).sum() / max(1, int(feasible.sum()))),
        }
        for t in grid_a
    ]
    sr, gr, ids = draws.rejected(int(c["test_suggest_requests"]), "test_suggest", ta)
    sug = next(draws.suggestions(sr, gr, ids, ta, [tb], seed=int(c.get("seed", 0)) + 1))
    somewhere = draws.feasible_somewhere(sr, ids)
    made = sug.made
    return {
        "seed": draws.SEEDS["test"],
        "approve": measured(int((ok & failed).sum()), int(ok.sum()), delta)
        | {
            "requests": v.shape[0],
            "feasible": int(feasible.sum()),
            "approved_of_feasible": float((ok & feasible).sum() / max(1, int(feasible.sum()))),
        },
        "suggest": measured(int(sug.failed.sum()), int(made.sum()), delta)
        | {
            "rejected": sr.shape[0],
            "suggested_of_rejected": float(made.float().mean()) if sr.shape[0] else math.nan,
            "feasible_somewhere": int(somewhere.sum()),
            "suggested_of_feasible_somewhere": float(
                (made & somewhere).sum() / max(1, int(somewhere.sum()))
            ),
            "median_distance": statistics.median(sug.distance[made].tolist())
            if bool(made.any())
            else math.nan,
        },
        "curve_approve": curve_a,
    }


def manifest_record(result: dict, folder: Path) -> dict:
    """The calibration record of the value model's manifest (what the monitor reads)."""
    a, b = result["approve"], result["suggest"]
    return {
        "approve_threshold": a["tau"],
        "suggest_threshold": b["tau"],
        "alpha": a["alpha"],
        "delta": a["delta"],
        "joint_delta": result.get("joint_delta", min(1.0, 2 * a["delta"])),
        "method": f"Clopper-Pearson, {a['method']}",
        "approve_n": a["n"],
        "approve_approved": a["approved"],
        "approve_failures": a["failures"],
        "approve_bound": a["bound"],
        "suggest_n": b["n"],
        "suggest_made": b["approved"],
        "suggest_failures": b["failures"],
        "suggest_bound": b["bound"],
        "rollouts": result["rollouts"],
        "seeds": {"approve": a["seed"], "suggest": b["seed"], "test": result["test"]["seed"]},
        "value_sha256": sha256_of(folder / result["value_file"]),
        "test": {
            "approve_rate": result["test"]["approve"]["rate"],
            "approve_ci": result["test"]["approve"]["ci"],
            "suggest_rate": result["test"]["suggest"]["rate"],
            "suggest_ci": result["test"]["suggest"]["ci"],
        },
    }


def save(result: dict, cfg: dict, name: str = "calibration") -> Path:
    """Write the report files (Markdown, JSON, PNG)."""
    from salt_ros.evaluation.calibration_report import format_report, plot

    out = Path(cfg["paths"]["report"])
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
    (out / f"{name}.md").write_text(f"# Calibration\n\n{format_report(result)}")
    plot(result, out / f"{name}.png")
    return out


def main(argv: list[str] | None = None) -> None:
    """Entry point: calibrate a task's value and record the operating point in its manifest."""
    ap = stage_parser(__doc__)
    ap.add_argument("--task", choices=sorted(TASKS), help="the task (its offline config)")
    ap.add_argument(
        "--deployment",
        action="store_true",
        help="manipulation: the deployment value on the deployment distribution, approvals "
        "from the episode store (StoreTask; calibration.deployment overrides the section)",
    )
    args = ap.parse_args(argv)
    if args.task:
        args.config = get_task(args.task).offline_config
    cfg = load_stage_config(args)
    models = Path(cfg["paths"]["models"])

    def batched(rollouts):
        if args.deployment:
            raise SystemExit("--deployment is a simulated task's (manip) store protocol")
        return calibrate_task(BatchedTask(cfg, True, rollouts), cfg), cfg, "calibration"

    def pool(rollouts):
        run_cfg, name = cfg, "calibration"
        if args.deployment:
            run_cfg, episodes, split = deployment_draws(cfg)
            name = "calibration_deploy"
        with rollouts.open(run_cfg) as workers:
            if args.deployment:
                draws = StoreTask(run_cfg, True, workers, episodes, split)
            else:
                draws = PoolTask(run_cfg, True, workers)
            return calibrate_task(draws, run_cfg), run_cfg, name

    task = get_task(cfg["env"]["name"])
    result, cfg, name = task.rollouts.dispatch(batched=batched, pool=pool)
    out = save(result, cfg, name)
    from salt_ros.evaluation.calibration_report import format_report

    print(format_report(result))
    if result["approve"]["tau"] is None:
        # An uncertified record would make the monitor approve nothing; the manifest keeps
        # what it had, and the graph says it runs uncalibrated.
        print(
            f"wrote {out}/{name}.md, .json, .png; nothing certified, so {models}/manifest.json "
            f"is left as it was ({result['value_file']})"
        )
        return
    set_calibration(models, result["value_file"], manifest_record(result, models))
    print(
        f"wrote {out}/{name}.md, .json, .png; the operating point is in "
        f"{models}/manifest.json ({result['value_file']})"
    )


def deployment_draws(cfg: dict) -> tuple[dict, list, dict]:
    """The deployment config (with ``calibration.deployment``), the store's episodes, splits."""
    from salt_ros.core.config import deployment_config
    from salt_ros.core.model_store import read_manifest
    from salt_ros.evaluation.manip_study import study_data
    from salt_ros.rollouts.episode_store import store_of

    cfg = deployment_config(cfg)
    cfg["calibration"] = {**cfg["calibration"], **cfg["calibration"].get("deployment", {})}
    cfg["calibration"].pop("deployment", None)
    sha = read_manifest(cfg["paths"]["models"])["models"]["policy.pt"]["sha256"]
    episodes = store_of(cfg, sha).recorded_prefix(int(cfg["episodes"]["count"]))
    return cfg, episodes, study_data(cfg, episodes).split


if __name__ == "__main__":
    main()
