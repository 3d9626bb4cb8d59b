"""The models shipped in the package: verified, consistent with their manifest, and accurate.

Protects the README's claims about the shipped navigation models: the accuracy bounds are the
README's own requirements, measured on fresh rollouts, not looser ones.
"""

import subprocess
import sys

import numpy as np
import pytest
import torch

from salt_ros.core.config import load_config
from salt_ros.core.metrics import value_confusion
from salt_ros.core.model_store import load_model, read_manifest, sha256_of
from salt_ros.envs import make_env
from salt_ros.evaluation.suggestions import unsafe_requests
from salt_ros.rollouts.batched import rollout_outcomes
from salt_ros.safety.goal_search import continuous_goal_search, search_config
from salt_ros.safety.monitor import LearnedValueMonitor
from salt_ros.tasks import get_task

FOLDER = get_task("nav").model_dir


@pytest.fixture(scope="module")
def env():
    return make_env("dubins")


@pytest.fixture(scope="module")
def policy(env):
    return load_model(FOLDER, "policy.pt", kind="policy", env_description=env.describe())[0]


@pytest.fixture(scope="module")
def monitor(env):
    return LearnedValueMonitor.from_folder(env)


def test_every_shipped_file_matches_its_manifest():
    manifest = read_manifest(FOLDER)
    listed = {**manifest["models"], **manifest.get("data", {})}
    assert {"policy.pt", "value.pt", "value_rarl.pt", "demos.npz"} <= set(listed)
    for name, entry in listed.items():
        assert sha256_of(FOLDER / name) == entry["sha256"], name
    total = sum((FOLDER / n).stat().st_size for n in listed)
    assert total < 8 * 2**20  # "a few MB"


def test_manifest_holds_config_seed_and_table1(env):
    manifest = read_manifest(FOLDER)
    assert manifest["env"] == env.describe()
    for name in ("value.pt", "value_rarl.pt"):
        entry = manifest["models"][name]
        assert entry["config"]["network"]["hidden"] == 512
        assert entry["metrics"]["table1_dense_grid"]["n"] == 1_000_000
    assert manifest["models"]["value.pt"]["config"]["solver"] == "rollout"
    assert manifest["models"]["value_rarl.pt"]["config"]["solver"] == "rarl"


def test_demonstrations_are_50_successful_trajectories_per_training_goal(env):
    with np.load(FOLDER / "demos.npz") as d:
        goals, traj, states = d["goals"][:, 0], d["traj"], d["states"]
    for gy in (-3.0, 0.0, 3.0):
        assert len(np.unique(traj[goals == gy])) == 50
    h = env.failure_margin(torch.as_tensor(states))
    assert bool((h <= 0).all())  # no demonstrated state is in a wall


def test_value_sign_is_right_where_it_is_obvious(env, monitor):
    s = torch.tensor([[0.0, 2.5, 0.0], [4.8, 0.0, 1.0], [3.0, 1.0, 0.3], [3.0, -2.0, 2.0]])
    g = torch.tensor([[0.0], [1.0], [1.0], [-2.0]])
    v = monitor.values(s, g)
    assert v[0] > 0 and v[1] > 0  # inside walls
    assert v[2] <= 0 and v[3] <= 0  # at the goal centre


def test_value_meets_the_readme_requirements_on_fresh_random_points(env, policy, monitor):
    # README: required F1 >= 0.96 and FSR <= 1.28 % (the paper's). Here F1 0.983, FSR 0.815 %
    # on these 20,000 points; the standard error of FSR at n = 20,000 is about 0.06 %.
    gen = torch.Generator().manual_seed(12345)
    s, g = env.sample_states(20000, gen), env.sample_goals(20000, gen)
    truth = rollout_outcomes(env, policy, s, g).success
    conf = value_confusion(monitor.values(s, g), truth)
    assert conf.f1 >= 0.96, conf
    assert conf.fsr <= 1.28, conf


def test_search_suggests_goals_that_really_work_at_the_shipped_threshold(env, policy, monitor):
    search = search_config(load_config("params/nav_offline.yaml"))
    assert search.threshold < 0  # the shipped search keeps a margin below V = 0
    starts, goals = unsafe_requests(env, policy, monitor, 200, seed=99)
    assert starts.shape[0] == 200
    gen = torch.Generator().manual_seed(7)
    found_s, found_g = [], []
    for s0, g0 in zip(starts, goals, strict=True):
        res = continuous_goal_search(monitor, s0, g0, search, gen)
        if res.goal is not None:
            assert res.value <= search.threshold < res.requested_value
            found_s.append(s0)
            found_g.append(res.goal)
    # report.md: at -0.1 every suggestion (100 %) truly succeeds, 47.5 % of requests get one. Here
    # (the value before: 97.6 %, 42 %); 0.95 allows a few failures on these 200 requests.
    assert len(found_s) >= 0.4 * 200
    out = rollout_outcomes(env, policy, torch.stack(found_s), torch.stack(found_g))
    assert out.success.float().mean() >= 0.95


def test_demo_command_runs_on_the_shipped_models(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "salt_ros.demo", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "execute g_h" in out.stdout and "suggest g_y" in out.stdout
    assert (tmp_path / "fig3_navigation.png").stat().st_size > 20_000


def test_manipulation_table1_rows_belong_to_the_shipped_value_and_meet_the_requirement():
    # README: required F1 >= 0.82 (the paper's) on every seed, FSR below the paper's 12.64 %;
    # each row records the sha256 of the network it measured.
    folder = get_task("manip").model_dir
    manifest = read_manifest(folder)
    entry = manifest["models"]["value.pt"]
    assert sha256_of(folder / "value.pt") == entry["sha256"]
    rows = entry["metrics"]["table1_seeds"]
    assert len(rows) == entry["metrics"]["table1"]["seeds"] >= 2
    for row in rows:
        assert row["value_sha256"] == entry["sha256"], row["seed"]
        assert row["pairs"] == 1000 and row["f1"] >= 0.82 and row["fsr"] < 12.64, row
    f1 = [r["f1"] for r in rows]
    assert entry["metrics"]["table1"]["f1"]["mean"] == pytest.approx(sum(f1) / len(f1))


def test_the_fig3_showcase_is_a_failing_request_whose_suggestion_is_reached():
    # The panel's own claim: from its start the request fails and the suggestion succeeds
    # (the check once compared the Outcome with 1, which is FAILED, and showed the opposite).
    from salt_ros.core.outcome import Outcome
    from salt_ros.evaluation.figures import find_showcase_start, trajectory
    from salt_ros.safety.goal_search import search_config

    task = get_task("nav")
    env = task.make_env()
    policy, _ = load_model(task.model_dir, "policy.pt", kind="policy")
    monitor = LearnedValueMonitor.from_folder(env)
    cfg = load_config(task.offline_config)
    found = find_showcase_start(env, policy, monitor, 2.0, search_config(cfg))
    assert found is not None
    s0, res = found
    assert trajectory(env, policy, s0, 2.0)[1] == Outcome.FAILED
    assert trajectory(env, policy, s0, float(res.goal[0]))[1] == Outcome.REACHED
