"""The calibration stage on the real navigation models (a small run): what it writes is usable.

Protects the path from rollouts to the graph: the stage's approval threshold is the one the
fixed-sequence rule gives on the same draws (recomputed here from independent rollouts), the
record it writes into the manifest is read back by the monitor's ``operating_point`` with the
same thresholds, (b)'s trade-off rows agree with its count, the test's intervals contain
their rates, and a calibration recorded for another file is refused.
"""

import json
import shutil

import numpy as np
import pytest
import torch

from salt_ros.core.calibration import calibrate, make_grid, operating_point
from salt_ros.core.config import load_config
from salt_ros.core.model_store import read_manifest, set_calibration
from salt_ros.evaluation import calibrate as stage
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.tasks import get_task


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    models = tmp_path_factory.mktemp("models")
    for f in get_task("nav").model_dir.iterdir():
        shutil.copy(f, models / f.name)
    cfg = load_config(
        "params/nav_offline.yaml",
        [
            f"paths.models={models}",
            f"paths.report={models / 'report'}",
            "calibration.approve_requests=1500",
            "calibration.alpha=0.05",  # a small run: 1 % needs more draws
            "calibration.suggest_requests=40",
            "calibration.test_requests=800",
            "calibration.test_suggest_requests=20",
            "calibration.suggest_grid.start=-0.1",
            "calibration.suggest_grid.stop=0.0",
            "calibration.suggest_grid.step=0.05",
        ],
    )
    draws = stage.BatchedTask(cfg, progress=False)
    result = stage.calibrate_task(draws, cfg)
    return cfg, models, draws, result


def test_the_approval_threshold_is_the_fixed_sequence_choice_on_the_same_draws(small_run):
    cfg, models, draws, result = small_run
    c = cfg["calibration"]
    gen = torch.Generator().manual_seed(stage.BATCHED_SEEDS["approve"])
    s = draws.env.sample_free_states(int(c["approve_requests"]), gen)
    g = draws.env.sample_goals(s.shape[0], gen)
    failed = ~rollout_outcomes(draws.env, draws.policy, s, g).success
    grid = make_grid(**c["approve_grid"])
    again = calibrate(draws.monitor.values(s, g), failed, grid, c["alpha"], c["delta"])
    a = result["approve"]
    assert a["tau"] == again.tau and a["approved"] == again.approved
    assert a["failures"] == again.failures and a["n"] == 1500
    assert a["tau"] is not None and a["bound"] <= 0.05
    for row in (result["test"]["approve"], result["test"]["suggest"]):
        lo, hi = row["ci"]
        assert lo <= hi and (row["n"] == 0 or lo <= row["rate"] <= hi)


def test_the_manifest_record_is_what_the_monitor_runs_at(small_run):
    cfg, models, draws, result = small_run
    rec = stage.manifest_record(result, models)
    set_calibration(models, "value.pt", rec)
    entry = read_manifest(models)["models"]["value.pt"]
    op = operating_point(entry)
    assert op.calibrated and op.approve == result["approve"]["tau"]
    tb = result["suggest"]["tau"]
    assert op.suggest == (tb if tb is not None else float("-inf"))
    assert f"n = {result['approve']['n']}" in op.text
    # navigation splits its level: each point at 97.5 %, both together at 95 %
    assert "failure <= 5 % for approvals and for suggestions, each at 97.5 % confidence" in op.text
    assert "both at 95 %" in op.text
    json.dumps(result, default=str)  # the report is serialisable
    # (b)'s trade-off rows: the chosen threshold's row is the calibration's own count
    curve = {r["tau"]: r for r in result["suggest"]["curve"]}
    if tb is not None:
        row = curve[tb]
        assert (row["made"], row["failures"]) == (
            result["suggest"]["approved"],
            result["suggest"]["failures"],
        )
        assert row["bound"] == result["suggest"]["bound"]
    made = [r["made"] for r in result["suggest"]["curve"]]
    assert made == sorted(made)  # a looser threshold never suggests less
    entry["calibration"]["value_sha256"] = "0" * 64  # recorded for another file
    with pytest.raises(ValueError, match="another value file"):
        operating_point(entry)


@pytest.mark.parametrize("inset", [0.0, 0.2])
def test_alternatives_at_many_thresholds_are_what_the_filter_proposes_at_each(inset):
    from salt_ros.safety.goal_filter import (
        CONTINUOUS,
        Evaluation,
        FilterConfig,
        GoalFilter,
        Request,
        Status,
    )
    from salt_ros.safety.goal_search import ContinuousSearchConfig, alternatives_at_thresholds

    env = get_task("nav").make_env()
    mon = stage.LearnedValueMonitor.from_folder(env)
    gen = torch.Generator().manual_seed(7)
    starts = env.sample_free_states(12, gen)
    goals = env.sample_goals(12, gen)
    grid = [-0.3, -0.2, -0.1, 0.0]
    # inset > 0: the proposal moved into the safe set (what the calibration then certifies)
    search = ContinuousSearchConfig(threshold=float("nan"), one_call=True, inset=inset)
    compared = 0
    for i in range(12):
        found = alternatives_at_thresholds(
            env,
            lambda g, i=i: mon.values_at(starts[i], g),
            goals[i],
            grid,
            search,
            torch.Generator().manual_seed(100 + i),
        )
        for tb, alt in zip(grid, found, strict=True):
            filt = GoalFilter(env, FilterConfig(search=search, seed=100 + i))

            def ev(g, i=i, tb=tb):
                return Evaluation(mon.values_at(starts[i], g), 0.0, 0, "salt", 10.0, tb, "op")

            # tau_a = 10 would approve: ask with tau_a below the request's V instead.
            v_req = float(mon.values_at(starts[i], goals[i].reshape(1, -1))[0])

            def ev_rejecting(g, i=i, tb=tb, v_req=v_req):
                e = ev(g)
                e.approve_threshold = v_req - 1.0
                return e

            d = filt.decide(Request("r", CONTINUOUS, env.position_of_goal(goals[i])), ev_rejecting)
            if alt is None:
                assert d.status == Status.NO_SAFE_GOAL
            else:
                compared += 1
                assert d.status == Status.ALTERNATIVE
                assert torch.equal(d.proposed_goal.reshape(-1), alt[0].reshape(-1))
                assert d.distance == pytest.approx(alt[1])
                assert d.proposed_value == pytest.approx(alt[2], abs=1e-6)  # batch float32
    assert compared >= 10


@pytest.mark.sim
def test_the_deployment_store_protocol_calibrates_on_recorded_episodes(tmp_path, tiny_store):
    """Approvals come from the store's calibration block, the test from its test block.

    A tiny store (30 short episodes): V and outcomes of the approval draws are the monitor's
    value at each recorded start and the recorded outcome; the report is written, and a
    calibration that certifies nothing leaves the manifest as it was.
    """
    from salt_ros.core.config import deployment_config
    from salt_ros.rollouts import episode_store
    from salt_ros.rollouts.pool import RolloutPool
    from salt_ros.safety.monitor import LearnedValueMonitor

    sets = tiny_store(
        "study.calibration=8",
        "calibration.deployment.approve_requests=8",
        "calibration.deployment.test_requests=10",
        "calibration.deployment.suggest_requests=3",
        "calibration.deployment.suggest_max_rejected=2",
        "calibration.deployment.test_suggest_requests=2",
        "calibration.deployment.test_suggest_max_rejected=1",
        "calibration.suggest_grid.start=-0.05",
        "calibration.suggest_grid.stop=0.05",
        "calibration.suggest_grid.step=0.05",
    )
    models = tiny_store.models
    episode_store.main(["--config", "params/manip_offline.yaml", "--set", *sets])
    cfg = load_config("params/manip_offline.yaml", sets)
    dcfg, episodes, split = stage.deployment_draws(cfg)
    assert split["calibration"] == list(range(22, 30)) and split["test"] == list(range(10))
    with RolloutPool.of_config(dcfg) as pool:
        draws = stage.StoreTask(dcfg, False, pool, episodes, split)
        s, g, v, failed = draws.requests(8, "approve")
    monitor = LearnedValueMonitor.from_folder(draws.env, models, "value_deploy.pt")
    cal = [episodes[i] for i in range(22, 30)]
    assert failed.tolist() == [not e.success for e in cal]
    assert g[:, 0].tolist() == [e.goal for e in cal]
    starts = torch.tensor(np.stack([e.scenes[0] for e in cal]), dtype=torch.float32)
    assert torch.equal(v, monitor.values(starts, g))
    assert dcfg["sim"] == deployment_config(cfg)["sim"]  # the deployment distribution
    before = (models / "manifest.json").read_text()
    stage.main(["--config", "params/manip_offline.yaml", "--deployment", "--set", *sets])
    report = json.loads((tmp_path / "report" / "calibration_deploy.json").read_text())
    assert report["value_file"] == "value_deploy.pt"
    assert report["approve"]["n"] == 8 and report["test"]["approve"]["requests"] == 10
    assert report["approve"]["tau"] is None  # 8 draws certify nothing at 1 %
    assert (models / "manifest.json").read_text() == before


class _Draws:
    """Calibration draws of a made-up task: every request V = -1 and never failing."""

    SEEDS = {"approve": 1, "suggest": 2, "test": 3, "test_suggest": 4}
    progress = False
    rollouts = 0
    value_file = "value.pt"

    def __init__(self):
        self.env = type("Env", (), {"name": "made_up"})()

    def requests(self, n, which):
        z = torch.zeros(n, 1)
        return z, z, torch.full((n,), -1.0), torch.zeros(n, dtype=torch.bool)

    def rejected(self, n, which, ta):
        return torch.zeros(0, 1), torch.zeros(0, 1), []

    def suggestions(self, s, g, ids, ta, thresholds, seed):
        for _ in thresholds:
            e = torch.zeros(0, dtype=torch.bool)
            yield stage.Suggestions(e, e, torch.zeros(0))

    def feasible_somewhere(self, s, ids):
        return torch.zeros(0, dtype=torch.bool)


@pytest.mark.parametrize("split, certified", [(False, True), (True, False)])
def test_a_split_level_certifies_each_point_at_half_the_risk(split, certified):
    # 320 approvals without a failure: enough for 1 % at 95 % (299), not at 97.5 % (366).
    cfg = {
        "calibration": {
            "alpha": 0.01,
            "delta": 0.05,
            "split": split,
            "approve_grid": {"start": -0.5, "stop": -0.5, "step": 0.1},
            "suggest_grid": {"start": -0.5, "stop": -0.5, "step": 0.1},
            "approve_requests": 320,
            "suggest_requests": 10,
            "test_requests": 10,
            "test_suggest_requests": 10,
        }
    }
    result = stage.calibrate_task(_Draws(), cfg)
    assert (result["approve"]["tau"] is not None) is certified
    assert result["approve"]["delta"] == (0.025 if split else 0.05)
    assert result["joint_delta"] == pytest.approx(0.05 if split else 0.1)
