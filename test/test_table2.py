"""Table II: the Ensemble baseline, the rollout observer, and the protocol on a small run.

The ensemble's bootstrap and variance are checked by hand; the rollout observer is checked to
see exactly the states at which the policy acts, and only while a rollout is live; a small Table
II run (shipped policy and value, a freshly trained 2-member ensemble) checks the table's
bookkeeping against independent counts.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import load_model, read_manifest
from salt_ros.envs import make_env
from salt_ros.learning.bc import BCConfig, load_demonstrations
from salt_ros.learning.ensemble import bootstrap, train_ensemble
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.safety.monitor import (
    EnsembleMonitor,
    LearnedValueMonitor,
    RewardSumMonitor,
    load_monitor,
)
from salt_ros.tasks import get_task


def test_bootstrap_draws_whole_trajectories_with_replacement_and_new_ids():
    demos = {
        "traj": np.array([0, 0, 1, 1, 1, 2]),
        "states": np.arange(6.0).reshape(6, 1),
        "actions": np.arange(6.0),
        "starts": np.array([[0.0], [2.0], [5.0]]),  # one per trajectory: its first state
    }
    out = bootstrap(demos, seed=3)
    ids = np.unique(out["traj"])
    assert len(ids) == 3 and len(out["starts"]) == 3  # as many trajectories, each its own id
    for i in ids:
        rows = out["states"][out["traj"] == i, 0]
        # every drawn trajectory is one of the originals, whole and in order, with its start
        assert any(np.array_equal(rows, demos["states"][demos["traj"] == t, 0]) for t in range(3))
        assert out["starts"][i, 0] == rows[0]
    # Seeds differ: over 20 trajectories two seeds never draw the same multiset.
    many = {"traj": np.repeat(np.arange(20), 2), "states": np.arange(40.0).reshape(40, 1)}
    a, b = bootstrap(many, 1)["states"][:, 0], bootstrap(many, 2)["states"][:, 0]
    assert sorted(a) != sorted(b)
    assert bootstrap(many, 1)["states"].tolist() == bootstrap(many, 1)["states"].tolist()


class Const(torch.nn.Module):
    def __init__(self, a):
        super().__init__()
        self.a = torch.tensor(a, dtype=torch.float32)

    def forward(self, aug):
        return self.a.expand(aug.shape[0], -1)


def test_ensemble_variance_is_the_trace_of_the_members_population_covariance():
    env = make_env("dubins")
    m = EnsembleMonitor(env, [Const([1.0, 0.0]), Const([3.0, 2.0])], epsilon=1.5)
    aug = torch.zeros(4, env.aug_dim)
    # per dimension: var(1, 3) = 1, var(0, 2) = 1 (population), summed: 2
    assert torch.allclose(m.variance(aug), torch.full((4,), 2.0))
    assert bool(m.step_flags(aug).all())
    assert not bool(EnsembleMonitor(env, m.members, epsilon=2.0).step_flags(aug).any())
    with pytest.raises(InvalidInputError, match="at least 2"):
        EnsembleMonitor(env, [Const([0.0])], 1.0)
    with pytest.raises(InvalidInputError, match="epsilon"):
        EnsembleMonitor(env, m.members, float("nan"))
    # Behind the common interface its score is variance - epsilon and it flags above 0.
    s, g = env.sample_states(4), env.sample_goals(4)
    assert torch.allclose(m.values(s, g), torch.full((4,), 0.5))
    assert bool(m.flags(s, g).all()) and m.open_loop
    assert not bool(EnsembleMonitor(env, m.members, epsilon=2.0).flags(s, g).any())


class Ret(torch.nn.Module):
    """A RewardSum stand-in: the return is the first input column."""

    def forward(self, aug):
        return aug[:, :1]


def test_rewardsum_scores_threshold_minus_return_and_flags_below_its_threshold():
    env = make_env("dubins")
    m = RewardSumMonitor(env, Ret(), threshold=0.05)
    s = env.sample_states(3)
    s[:, 0] = torch.tensor([0.04, 0.05, 0.5])
    g = env.sample_goals(3)
    assert torch.allclose(m.values(s, g), torch.tensor([0.01, 0.0, -0.45]), atol=1e-6)
    assert m.flags(s, g).tolist() == [True, False, False]  # exactly at the threshold: no flag
    assert not m.open_loop and not bool(m.step_flags(torch.zeros(3, env.aug_dim)).any())
    with pytest.raises(InvalidInputError, match="finite"):
        RewardSumMonitor(env, Ret(), threshold=float("nan"))


def test_every_monitor_loads_by_name_from_the_shipped_models_and_flags_like_its_rule():
    env = make_env("dubins")
    s, g = env.sample_free_states(256, torch.Generator().manual_seed(0)), env.sample_goals(256)
    salt = load_monitor("salt", env, threshold=-0.1)
    assert isinstance(salt, LearnedValueMonitor)
    assert torch.equal(salt.flags(s, g), salt.values(s, g) > -0.1)
    ens = load_monitor("ensemble", env)
    assert ens.epsilon == get_task("nav").ensemble_epsilon == 2.5
    aug = env.augment(s, g)
    assert torch.equal(ens.flags(s, g), ens.variance(aug) > 2.5)
    rs = load_monitor("rewardsum", env)
    entry = read_manifest(get_task("nav").model_dir)["models"]["rewardsum.pt"]
    assert rs.threshold == entry["config"]["threshold"]
    assert torch.equal(rs.flags(s, g), rs.returns(aug) < rs.threshold)
    assert load_monitor("rewardsum", env, rewardsum_threshold=0.5).threshold == 0.5
    with pytest.raises(InvalidInputError, match="unknown monitor 'oracle'; known: salt"):
        load_monitor("oracle", env)


def test_the_rollout_observer_sees_each_acting_state_of_live_rollouts_only():
    env = make_env("dubins")
    policy, _ = load_model(get_task("nav").model_dir, "policy.pt", kind="policy")
    gen = torch.Generator().manual_seed(1)
    s, g = env.sample_free_states(64, gen), env.sample_goals(64, gen)
    seen = torch.zeros(64, dtype=torch.long)
    first = {}

    def observe(rows, aug):
        seen[rows] += 1
        for r, a in zip(rows.tolist(), aug, strict=True):
            first.setdefault(r, a.clone())

    out = rollout_outcomes(env, policy, s, g, observe=observe)
    # A rollout ending at step t had the policy act t times; one that started in its outcome
    # (t = 0) never.
    assert torch.equal(seen, out.end_step.long())
    for r, a in first.items():  # the first state seen is the start, with its goal
        assert torch.allclose(a, torch.cat([s[r], g[r]]))
    # Observing changes nothing.
    again = rollout_outcomes(env, policy, s, g)
    assert torch.equal(again.outcome, out.outcome)


@pytest.mark.sim
def test_table2_small_run_counts_match_an_independent_evaluation(tmp_path):
    from salt_ros.evaluation import table2, table2_report

    env = make_env("dubins")
    shipped = get_task("nav").model_dir
    demos = load_demonstrations(shipped / "demos.npz")
    members = train_ensemble(
        env, demos, BCConfig(epochs=3, patience=3, seed=0), members=2, progress=False
    )
    from salt_ros.core.model_store import save_model

    # a model folder of its own: the shipped policy and value, plus the tiny ensemble
    folder = tmp_path / "models"
    folder.mkdir()
    manifest = read_manifest(shipped)
    for f in ("policy.pt", "value.pt"):
        (folder / f).write_bytes((shipped / f).read_bytes())
    (folder / "manifest.json").write_text(
        json.dumps(
            {
                "env": manifest["env"],
                "models": {f: manifest["models"][f] for f in ("policy.pt", "value.pt")},
            }
        )
    )
    for k, (p, rec) in enumerate(members, start=1):
        save_model(
            p,
            folder,
            f"ensemble_{k}.pt",
            kind="ensemble_member",
            env_description=env.describe(),
            config={},
            seed=rec["seed"],
            metrics={},
            input_dim=env.aug_dim,
        )
    cfg = {
        "env": {"name": "dubins"},
        "paths": {"models": str(folder), "report": str(tmp_path / "report")},
        "table2": {
            "pairs": 200,
            "seeds": 2,
            "salt_threshold": 0.0,
            "ensemble": {"members": 2, "epsilon": 0.05, "sweep": [0.01, 0.05, 1.0]},
        },
    }
    result = table2.evaluate(cfg, progress=False)
    assert result["seeds"] == 2 and len(result["per_seed"]) == 2
    # Independent recount of seed 1: pairs, ground truth and SALT's flags from scratch.
    s, g = table2.seed_pairs(env, 200, 1)
    policy, _ = load_model(folder, "policy.pt", kind="policy")
    value, _ = load_model(folder, "value.pt", kind="value")
    success = rollout_outcomes(env, policy, s, g).success
    with torch.inference_mode():
        flags = value(torch.cat([s, g], dim=1)).reshape(-1) > 0.0
    row = result["per_seed"][1]["salt"]
    assert row["tpr"] == pytest.approx(100.0 * float((flags & ~success).float().mean()))
    assert row["fnr"] == pytest.approx(100.0 * float((~flags & ~success).float().mean()))
    never = result["per_seed"][1]["never flag"]
    assert never["fnr"] == pytest.approx(100.0 * float((~success).float().mean()))
    # The sweep's row at the configured epsilon is the Ensemble's row.
    assert result["epsilon_sweep"]["0.05"]["f1"]["mean"] == pytest.approx(
        result["table"]["ensemble"]["f1"]["mean"]
    )
    for name in ("salt", "ensemble", "never flag", "always flag"):
        r = result["table"][name]
        total = sum(r[k]["mean"] for k in ("tnr", "tpr", "fpr", "fnr"))
        assert total == pytest.approx(100.0)
    path = table2_report.save(result, cfg)
    text = path.read_text()
    assert "| salt |" in text and "epsilon sweep" in text
    assert (path.parent / "table2.png").stat().st_size > 10_000


def test_rewardsum_returns_are_the_discounted_sparse_reward_up_to_the_outcome():
    from salt_ros.core.outcome import Outcome
    from salt_ros.learning.rewardsum import returns_of

    outcome = torch.tensor([Outcome.REACHED, Outcome.FAILED, Outcome.TIMED_OUT], dtype=torch.int8)
    end = torch.tensor([2, 1, 3], dtype=torch.int32)
    g, keep = returns_of(outcome, end, 3, 0.5)
    assert keep[:, 0].tolist() == [True, True, True, False]  # reached at step 2
    assert g[:3, 0].tolist() == [0.25, 0.5, 1.0] and g[3, 0] == 0.0
    assert keep[:, 1].tolist() == [True, True, False, False]
    assert g[:2, 1].tolist() == [-0.5, -1.0]
    assert keep[:, 2].all() and (g[:, 2] == 0).all()  # a timeout earns nothing


def test_rewardsum_returns_of_recorded_episodes_sit_on_their_final_rows():
    from salt_ros.learning.rewardsum import batch_returns
    from salt_ros.learning.trajectories import TrajectoryBatch

    # Three episodes of 3, 2 and 2 rows: lifted (l <= 0 at the end), failed (h > 0), timed out.
    traj = torch.tensor([0, 0, 0, 1, 1, 2, 2])
    final = torch.tensor([False, False, True, False, True, False, True])
    lm = torch.tensor([0.07, 0.03, -0.001, 0.07, 0.05, 0.07, 0.06])
    h = torch.tensor([-0.1, -0.1, -0.1, -0.1, 0.2, -0.1, -0.1])
    # A final row both failed and in the target counts as failed (as step_outcome says).
    lm[4] = -0.01
    batch = TrajectoryBatch(
        x=torch.zeros(7, 2),
        l=lm,
        h=h,
        value=torch.zeros(7),
        next_index=torch.zeros(7, dtype=torch.long),
        final=final,
        start=torch.tensor([True, False, False, True, False, True, False]),
        pool=torch.ones(7, dtype=torch.bool),
        trajectory=traj,
    )
    g = 0.9
    expected = [g**2, g, 1.0, -g, -1.0, 0.0, 0.0]
    assert torch.allclose(batch_returns(batch, g), torch.tensor(expected))


@pytest.mark.sim
def test_tabletop_table2_counts_match_episodes_run_here_and_the_cache_is_reused(tmp_path):
    """A 6-episode Table II in the pool against the same episodes run in this process."""
    from salt_ros.core.config import deployment_config, load_config
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.evaluation import table2
    from salt_ros.rollouts.pool import make_actor, run_episode

    env = make_env("robosuite")
    shipped = get_task("manip").model_dir
    policy, _ = load_model(shipped, "policy.pt", kind="policy")
    members = _two_members(tmp_path, env, policy)
    cfg = load_config("params/manip_offline.yaml")
    cfg["paths"]["artifacts"] = str(tmp_path / "art")
    cfg["ensemble"]["folder"] = str(members)
    # Fresh episodes in the pool (the protocol before the episode store), cached under art/.
    cfg["table2"].update(pairs=6, seeds=1, first_seed=3, episodes="pool")
    cfg["table2"]["ensemble"].update(members=2, epsilon=0.001, sweep=[0.001, 1.0])
    result = table2.evaluate(cfg, progress=False)
    assert result["seeds"] == 1 and result["seed_list"] == [3]
    # The same six episodes, in this process, on the deployment distribution.
    dep = deployment_config(cfg)
    sim = TabletopSim(SimConfig(**dep["sim"]))
    tasks = table2.pool_seed_tasks(6, 3, int(dep["sim"]["horizon"]))
    runs = [run_episode(sim, make_actor(_spec(policy), {}), t) for t in tasks]
    sim.close()
    success = torch.tensor([r.success for r in runs])
    value = LearnedValueMonitor.from_folder(env, shipped, dep["value_file"])
    start = torch.stack(
        [torch.as_tensor(r.scenes[0] if r.steps else r.final_scene).float() for r in runs]
    )
    goals = torch.tensor([[float(t.goal)] for t in tasks])
    salt = value.values(start, goals) > 0.0
    row = result["per_seed"][0]["salt"]
    assert row["n"] == 6
    assert row["tpr"] == pytest.approx(100.0 * float((salt & ~success).float().mean()))
    assert row["tnr"] == pytest.approx(100.0 * float((~salt & success).float().mean()))
    assert result["per_seed"][0]["always flag"]["fpr"] == pytest.approx(
        100.0 * float(success.float().mean())
    )
    # A second run reads the cached episodes (same settings) and gives the same table.
    again = table2.evaluate(cfg, progress=False)
    assert json.dumps(again["per_seed"]) == json.dumps(result["per_seed"])  # NaN == NaN here


def _two_members(tmp_path, env, policy):
    """Two Ensemble members that disagree: the policy and a copy with its output layer moved."""
    from salt_ros.core.model_store import save_model

    other = torch.jit.load(str(get_task("manip").model_dir / "policy.pt"))
    with torch.no_grad():
        list(other.parameters())[-1].add_(0.05)
    members = tmp_path / "ensemble"
    for k, net in enumerate((policy, other), start=1):
        save_model(
            net,
            members,
            f"ensemble_{k}.pt",
            kind="ensemble_member",
            env_description=env.describe(),
            config={},
            seed=k,
            metrics={},
            input_dim=env.aug_dim,
        )
    return members


def _spec(policy):
    from salt_ros.rollouts.pool import PolicySpec

    return PolicySpec.of_module(policy, "test")


@pytest.mark.sim
def test_tabletop_table2_on_the_episode_store_scores_test_episodes_at_validation_points(
    tmp_path,
):
    """The store protocol: seed k is test episodes k*n..; thresholds come from validation."""
    from salt_ros.core.config import deployment_config, load_config
    from salt_ros.core.outcome import Outcome
    from salt_ros.evaluation import table2
    from salt_ros.evaluation.manip_study import best_threshold
    from salt_ros.rollouts import episode_store
    from salt_ros.safety.monitor import RewardSumMonitor

    env = make_env("robosuite")
    shipped = get_task("manip").model_dir
    policy, _ = load_model(shipped, "policy.pt", kind="policy")
    members = _two_members(tmp_path, env, policy)
    sets = [
        f"episodes.folder={tmp_path / 'episodes'}",
        "episodes.chunk=6",
        "episodes.count=24",
        "sim.horizon=15",
        "workers=1",
    ]
    episode_store.main(["--config", "params/manip_offline.yaml", "--set", *sets])
    cfg = load_config("params/manip_offline.yaml", sets)
    cfg["ensemble"]["folder"] = str(members)
    cfg["study"].update(test=12, validation=6)
    cfg["table2"].update(pairs=4, seeds=3, episodes="store")
    cfg["table2"]["ensemble"].update(members=2, sweep=[0.001, 1.0])
    result = table2.evaluate(cfg, progress=False)
    assert result["seeds"] == 3 and "test episodes 0-11" in result["source"]

    # The same numbers by hand, from the store's episodes.
    dep = deployment_config(cfg)
    store = episode_store.store_of(dep, read_manifest(shipped)["models"]["policy.pt"]["sha256"])
    eps = [r for c in range(4) for r in store.load_chunk(c)]
    value = LearnedValueMonitor.from_folder(env, shipped, dep["value_file"])
    rs = RewardSumMonitor.from_folder(env, shipped)

    def starts(rs_):
        s = torch.stack([table2.episode_states(r, False)[0] for r in rs_])
        g = torch.tensor([[float(r.goal)] for r in rs_])
        ok = torch.tensor([r.outcome == Outcome.REACHED for r in rs_])
        return s, g, ok

    s, g, ok = starts(eps[12:18])  # validation
    tau = best_threshold(value.values(s, g), ok, True)
    tau_rs = best_threshold(rs.values(s, g), ok, True)
    assert result["salt_validation_threshold"] == pytest.approx(tau)
    assert result["rewardsum_validation_offset"] == pytest.approx(tau_rs)
    for k in range(3):
        s, g, ok = starts(eps[4 * k : 4 * k + 4])
        row = result["per_seed"][k]
        for name, flags in (
            ("salt", value.values(s, g) > 0.0),
            ("salt (validation threshold)", value.values(s, g) > tau),
            ("rewardsum", rs.flags(s, g)),
            ("rewardsum (validation threshold)", rs.values(s, g) > tau_rs),
        ):
            assert row[name]["n"] == 4
            assert row[name]["tpr"] == pytest.approx(100.0 * float((flags & ~ok).float().mean()))
            assert row[name]["tnr"] == pytest.approx(100.0 * float((~flags & ok).float().mean()))

    # The watching rows: each episode's largest score over the states the policy acted in,
    # the threshold chosen on validation's, as the Ensemble's rule applies to the variance.
    def watched(rs_, fn):
        out = []
        for r in rs_:
            x = table2.episode_states(r, False)[:-1]
            g_ = torch.full((x.shape[0], 1), float(r.goal))
            out.append(fn(x, g_).max() if x.shape[0] else torch.tensor(float("-inf")))
        return torch.stack(out)

    _, _, ok_val = starts(eps[12:18])
    for name, fn in (("salt", value.values), ("rewardsum", rs.values)):
        tau_any = best_threshold(watched(eps[12:18], fn), ok_val, True)
        assert result["any_step_validation_thresholds"][name] == pytest.approx(tau_any)
        for k in range(3):
            _, _, ok = starts(eps[4 * k : 4 * k + 4])
            flags = watched(eps[4 * k : 4 * k + 4], fn) > tau_any
            row = result["per_seed"][k][f"{name} (any step, validation threshold)"]
            assert row["tpr"] == pytest.approx(100.0 * float((flags & ~ok).float().mean()))
            assert row["fpr"] == pytest.approx(100.0 * float((flags & ok).float().mean()))
    assert set(result["lead_steps"]) >= {"ensemble", "salt (any step, validation threshold)"}


def test_watching_scores_split_back_per_episode_and_leads_count_steps_to_the_end():
    """step_scores batches every episode's states once; the lead counts from the first flag."""
    from salt_ros.evaluation.table2 import first_flag_lead, lead_summary, step_scores

    acting = [torch.tensor([[1.0], [3.0], [2.0]]), torch.zeros(0, 1), torch.tensor([[5.0]])]
    goal = torch.tensor([[10.0], [20.0], [30.0]])
    calls = []

    def values(s, g):
        calls.append(s.shape[0])
        return s[:, 0] + g[:, 0]

    steps = step_scores(values, acting, goal)
    assert calls == [4]
    assert steps[0].tolist() == [11.0, 13.0, 12.0]
    assert steps[1].tolist() == [float("-inf")]
    assert steps[2].tolist() == [35.0]
    # first above 12: index 1 of 3 steps, so 2 steps remain; never; the only step: 1
    assert first_flag_lead(steps, 12.0) == [2, None, 1]
    assert first_flag_lead(steps, 10.0) == [3, None, 1]
    summary = lead_summary([2, None, 1, 4], torch.tensor([False, False, True, False]))
    assert summary["n"] == 2 and summary["median"] == pytest.approx(3.0)
    assert lead_summary([None], torch.tensor([False]))["n"] == 0


def test_the_manipulation_graph_watches_at_table2s_any_step_threshold():
    """params/manip_graph.yaml's watch_threshold is the one Table II chose on validation."""
    import yaml

    graph = yaml.safe_load(open("params/manip_graph.yaml"))
    watch = graph["/**/policy_executor"]["ros__parameters"]["watch_threshold"]
    report = json.loads(open("docs/manip/table2.json").read())
    chosen = report["any_step_validation_thresholds"]["salt"]
    assert watch == pytest.approx(chosen, abs=1e-4)
    value_file = graph["/**/reach_avoid_monitor"]["ros__parameters"]["model_file"]
    assert report["distribution"]["value_file"] == value_file  # the value it was chosen for
