"""The manipulation value study: held-out sets stay held out, thresholds and rates are right,
and the null-space probe changes the elbow and nothing the 20D state shows.
"""

import json

import numpy as np
import pytest
import torch

from salt_ros.evaluation.manip_study import best_threshold, rates, splits
from salt_ros.learning.trajectories import ValidationSet


def test_the_splits_are_disjoint_and_more_data_only_extends_training():
    a, b = splits(3000, 1000, 400), splits(5000, 1000, 400)
    for s in (a, b):
        assert set(s["test"]).isdisjoint(s["validation"]) and set(s["test"]).isdisjoint(s["train"])
        assert set(s["validation"]).isdisjoint(s["train"])
        assert sorted(s["test"] + s["validation"] + s["train"]) == list(
            range(len(s["test"]) + len(s["validation"]) + len(s["train"]))
        )
    assert a["test"] == b["test"] == list(range(1000))  # more data never changes the test set
    assert a["validation"] == b["validation"] == list(range(1000, 1400))  # nor validation
    assert a["train"] == b["train"][: len(a["train"])]  # and extends training at its end
    assert len(a["train"]) == 1600
    short = splits(1200, 1000, 400)  # too few for all three: test first, no training
    assert len(short["test"]) == 1000 and len(short["validation"]) == 200 and not short["train"]


def test_the_calibration_block_is_the_stores_end_and_training_stops_before_it():
    full = splits(5000, 1000, 400, calibration=1000, count=5000)
    assert full["calibration"] == list(range(4000, 5000))
    assert full["train"] == list(range(1400, 4000))
    part = splits(3000, 1000, 400, calibration=1000, count=5000)  # still recording
    assert part["train"] == list(range(1400, 3000)) and part["calibration"] == []
    more = splits(4500, 1000, 400, calibration=1000, count=5000)
    assert more["train"] == full["train"] and more["calibration"] == list(range(4000, 4500))
    assert splits(5000, 1000, 400)["train"] == list(range(1400, 5000))  # none kept: as before


def test_the_plan_keeps_its_comparisons_at_the_comparison_size():
    from salt_ros.core.config import load_config
    from salt_ros.evaluation.manip_study import SIGN_FITS, plan

    cfg = load_config("params/manip_offline.yaml")
    cfg["study"].update(train_sizes=[250, 500, 1000, 2000], comparison_size=1000)
    runs = plan(cfg, 2600)
    keys = [json.dumps(r, sort_keys=True) for r in runs]
    assert len(set(keys)) == len(keys)  # each run once
    assert {r["n"] for r in runs if r["state"] != "20D"} == {1000}
    for loss in ("huber (m)", *SIGN_FITS):  # the data curves reach all training episodes
        got = {r["n"] for r in runs if r["state"] == "20D" and r["loss"] == loss}
        assert got == {250, 500, 1000, 2000, 2600}, loss
    unbounded = [r for r in runs if r["loss"] == "logistic (sign), unbounded"]
    assert all(r["network"] == {"structured": False} for r in unbounded)
    # runs at 1,000 are the same runs when more episodes are recorded (their cache keys)
    at_1000 = [k for k, r in zip(keys, runs, strict=True) if r["n"] == 1000]
    later = [json.dumps(r, sort_keys=True) for r in plan(cfg, 4000) if r["n"] == 1000]
    assert at_1000 == later


def test_the_validation_threshold_maximises_f1_and_respects_the_direction():
    success = torch.tensor([True, True, True, False, False])
    v = torch.tensor([-0.3, -0.2, 0.1, 0.2, 0.4])  # a threshold of 0.1 separates them
    assert best_threshold(v, success, safe_below=True) == pytest.approx(0.1)
    # RewardSum's return: higher is safer
    assert best_threshold(-v, success, safe_below=False) == pytest.approx(-0.1)


def test_rates_match_hand_counts():
    success = torch.tensor([True, True, False, False, True, False])
    pred = torch.tensor([True, False, True, False, True, False])
    r = rates(pred, success)
    # TSR 2/6, FFR 1/6, FSR 1/6, TFR 2/6; failure recall 2 / 3, flag precision 2 / 3
    assert r["tsr"] == pytest.approx(100 * 2 / 6) and r["fsr"] == pytest.approx(100 / 6)
    assert r["failure_recall"] == pytest.approx(2 / 3)
    assert r["flag_precision"] == pytest.approx(2 / 3)
    assert r["f1"] == pytest.approx((2 / 6) / (2 / 6 + (2 / 6) / 2))


def test_starts_with_joints_keep_the_paper_state_first():
    from salt_ros.envs.tabletop_spec import JOINT_MODES, TabletopTask
    from salt_ros.learning.trajectories import TrajectoryBatch
    from salt_ros.rollouts.pool import EpisodeResult

    r = EpisodeResult(1, 2, 0, 3)
    r.scenes = np.random.default_rng(0).uniform(-0.1, 0.1, (3, 30))
    r.scenes[:, 2] += 0.85  # the end effector above the table
    r.joints = np.arange(42, dtype=float).reshape(3, 14) / 100
    r.final_scene, r.final_joints = r.scenes[-1], r.joints[-1] + 1
    plain = TrajectoryBatch.from_episodes(TabletopTask(), [r], [r.final_scene])
    for mode, extra in JOINT_MODES.items():
        b = TrajectoryBatch.from_episodes(TabletopTask(joints=mode), [r], [r.final_scene])
        assert b.x.shape == (4, 20 + extra)
        assert torch.equal(b.x[:, :20], plain.x) and torch.equal(b.value, plain.value)
        if extra:
            assert torch.allclose(b.x[:3, 20:], torch.tensor(r.joints[:, :extra]).float())
            start = ValidationSet.from_starts(b)
            assert start.aug.shape == (1, 20 + extra)
    with pytest.raises(ValueError, match="without its joints"):
        r.joints = None
        TrajectoryBatch.from_episodes(TabletopTask(joints="angles"), [r], [r.final_scene])


@pytest.mark.sim
def test_null_space_postures_move_the_elbow_not_the_end_effector():
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask

    env = TabletopTask()
    sim = TabletopSim(SimConfig(position_noise=0.04, joint_noise=0.25))
    try:
        s0 = sim.reset(5_600_001)
        q0 = sim.joints()[:7].copy()
        found = [(a, q) for a, q in sim.null_space_postures([-0.3, 0.3]) if q is not None]
        assert found, "no other posture found"
        assert np.array_equal(sim.joints()[:7], q0)  # the current posture is kept
        g = torch.tensor([[0.0]])
        x0 = env.augment(torch.tensor(s0, dtype=torch.float32)[None], g)
        for _, q in found:
            assert np.abs(q - q0).max() > 0.1  # the elbow moved
            s = sim.set_arm(q)
            x = env.augment(torch.tensor(s, dtype=torch.float32)[None], g)
            assert float((x - x0).abs().max()) < 1e-4  # the 20D state did not
            assert np.allclose(sim.joints()[:7], q) and not sim.joints()[7:].any()
    finally:
        sim.close()


@pytest.mark.sim
def test_the_probe_resumes_from_its_cached_chunks(tmp_path, monkeypatch):
    """A probe of 3 starts in chunks of 2: a second run simulates only the chunk that is gone."""
    from salt_ros.core.config import deployment_config, load_config
    from salt_ros.evaluation import manip_study
    from salt_ros.rollouts import pool

    cfg = deployment_config(load_config("params/manip_offline.yaml"))
    cfg["paths"]["artifacts"] = str(tmp_path)
    cfg["sim"]["horizon"] = 8
    cfg["study"].update(probe_starts=3, probe_chunk=2, probe_workers=0, probe_amplitudes=[0.3])
    ran = []
    real = pool.run_episode

    def counted(sim, act, task, env=None):  # the real episode, counted
        ran.append(task.seed)
        return real(sim, act, task, env)

    monkeypatch.setattr(pool, "run_episode", counted)
    first = manip_study.probe(cfg, progress=False)
    assert first["starts"] == 3 and len(ran) == first["episodes"]
    (folder,) = (tmp_path / "study").glob("probe_*")
    assert sorted(p.name for p in folder.iterdir()) == ["chunk_000.json", "chunk_001.json"]
    (folder / "chunk_000.json").unlink()
    ran.clear()
    again = manip_study.probe(cfg, progress=False)
    seeds = {s["seed"] for s in first["per_start"][:2]}
    assert ran and set(ran) == seeds  # only the first chunk's starts ran again
    assert [s["outcomes"] for s in again["per_start"]] == [
        s["outcomes"] for s in first["per_start"]
    ]
    ran.clear()
    manip_study.probe(cfg, progress=False)
    assert ran == []  # everything cached


def test_the_shipped_run_is_chosen_on_validation_never_on_test():
    from salt_ros.evaluation.manip_study import chosen_run

    def result(kind, val_f1, test_f1, n=500):
        return {
            "run": {"kind": kind, "n": n},
            "validation_fixed": {"f1": val_f1},
            "test_fixed": {"f1": test_f1},
        }

    runs = [
        result("salt", 0.70, 0.90),  # best on test, not on validation
        result("salt", 0.80, 0.60),
        result("rewardsum", 0.95, 0.95),  # not a value of SALT's
        result("salt", 0.80, 0.70, n=250),  # a tie on validation: the one with less data
    ]
    assert chosen_run(runs) is runs[3]
    for r, state in zip(runs, ["20D", "joints", "20D", "20D"], strict=True):
        r["run"]["state"] = state
    runs[1]["validation_fixed"]["f1"] = 0.99  # best, but on a state the graph cannot feed
    assert chosen_run(runs) is runs[1]
    assert chosen_run(runs, ["20D"]) is runs[3]
    # a tie on validation F1 at the same n goes to the better validation ranking
    tied = [result("salt", 0.85, 0.83, n=2600), result("salt", 0.85, 0.83, n=2600)]
    tied[0]["validation_auc"], tied[1]["validation_auc"] = 0.70, 0.88
    assert chosen_run(tied) is tied[1]


def test_auc_counts_pairs_ranked_right_and_ties_as_half():
    from salt_ros.evaluation.manip_study import auc

    pos = torch.tensor([True, False, True, False])
    assert auc(torch.tensor([4.0, 1.0, 3.0, 2.0]), pos) == pytest.approx(1.0)
    assert auc(torch.tensor([1.0, 4.0, 2.0, 3.0]), pos) == pytest.approx(0.0)
    assert auc(torch.tensor([1.0, 1.0, 1.0, 1.0]), pos) == pytest.approx(0.5)
    # 4 pairs: (4 > 2) (4 > 2) (2 = 2, half) (2 > 1)... scores pos 4, 2; neg 2, 1
    assert auc(torch.tensor([4.0, 2.0, 2.0, 1.0]), pos) == pytest.approx(3.5 / 4)
    from sklearn.metrics import roc_auc_score

    g = torch.Generator().manual_seed(0)
    s = torch.randint(0, 5, (200,), generator=g).double()
    y = torch.rand(200, generator=g) < 0.4
    assert auc(s, y) == pytest.approx(roc_auc_score(y.numpy(), s.numpy()))


@pytest.mark.sim
def test_the_study_runs_end_to_end_resumes_and_ships_its_chosen_value(tmp_path, tiny_store):
    """Record 30 short episodes, run a tiny study twice (the second from its cache), export."""

    from salt_ros.core.config import load_config
    from salt_ros.core.model_store import load_model, read_manifest
    from salt_ros.evaluation import manip_study
    from salt_ros.rollouts import episode_store

    sets = tiny_store(
        "study.train_sizes=[6]",
        "study.calibration=4",
        "study.value.eval_every=10",
        "study.probe_starts=1",
        "study.probe_amplitudes=[0.3]",
        "study.probe_workers=0",
        "value.steps=20",
        "rewardsum.steps=20",
    )
    models = tiny_store.models
    episode_store.main(["--config", "params/manip_offline.yaml", "--set", *sets])
    argv = ["--config", "params/manip_offline.yaml", "--set", *sets, "--export", "v.pt"]
    manip_study.main([*argv[:-2], "--max-new-runs", "2"])  # a session that runs part of it
    part = json.loads((tmp_path / "report" / "value_study.json").read_text())
    assert len(part["runs"]) == 2 and "have not run yet" in part["status"]
    argv += ["--export-rewardsum", "rewardsum.pt"]
    manip_study.main(argv)
    study = tmp_path / "art" / "study"
    runs = sorted(p.name for p in study.glob("*.json") if p.name != "probe.json")
    cfg = load_config("params/manip_offline.yaml")
    cfg["study"]["train_sizes"] = [6]
    assert len(runs) == len(manip_study.plan(cfg, 8))  # every planned run, once
    first = json.loads((tmp_path / "report" / "value_study.json").read_text())
    assert first["split"] == {"test": 10, "validation": 8, "train": 8, "calibration": 4}
    assert first["probe"]["starts"] == 1
    stamps = {p: p.stat().st_mtime_ns for p in study.glob("*.pt")}
    manip_study.main(argv)  # everything from the cache: no run is trained again
    assert {p: p.stat().st_mtime_ns for p in study.glob("*.pt")} == stamps
    entry = read_manifest(models)["models"]["v.pt"]
    best = manip_study.chosen_run(first["runs"], manip_study.ship_states(cfg))
    assert best["run"]["state"] in cfg["study"]["ship_states"]  # what the graph can feed
    assert len(first["paired_gaps"]) >= 1
    assert entry["metrics"]["study_run"] == best["key"]
    same = json.dumps(entry["metrics"]["test"], sort_keys=True)
    assert same == json.dumps(best["test_fixed"], sort_keys=True)  # NaN (no success) too
    assert (
        entry["input_dim"]
        == 20
        + {"none": 0, "angles": 7, "angles_velocities": 14}[
            manip_study.STATES[best["run"]["state"]]
        ]
    )
    net, _ = load_model(models, "v.pt", kind="value")  # loads against its own environment
    assert net is not None
    # RewardSum ships on the same state and episodes as the chosen value (Table II's input)
    from salt_ros.envs import env_of_model
    from salt_ros.safety.monitor import RewardSumMonitor

    manifest = read_manifest(models)
    rs = manifest["models"]["rewardsum.pt"]
    assert rs["input_dim"] == entry["input_dim"]
    assert rs["config"]["run"]["n"] == best["run"]["n"]
    assert rs["config"]["run"]["state"] == best["run"]["state"]
    monitor = RewardSumMonitor.from_folder(env_of_model(rs, manifest["env"]), models)
    assert monitor.threshold == pytest.approx(rs["config"]["threshold"])


@pytest.mark.parametrize("extra", [7, 14])
def test_joint_features_script_to_the_same_function(extra):
    """A value with the joints must export as TorchScript (what the graph loads)."""
    from salt_ros.envs.tabletop_spec import TabletopJointFeatures

    f = TabletopJointFeatures(extra)
    x = torch.randn(5, 20 + extra)
    assert torch.equal(torch.jit.script(f)(x), f(x))


def test_shares_and_their_intervals():
    from salt_ros.evaluation.manip_study_report import _share

    assert _share(0, 0) == "0 of 0"  # a probe whose starts all succeed, or none do
    assert _share(1, 4).startswith("1 of 4 (25.0 %")
