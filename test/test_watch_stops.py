"""The stop probe replays recorded episodes exactly to the flag, then holds the zero command."""

from __future__ import annotations

import pytest

from salt_ros.core.config import deployment_config, load_config
from salt_ros.core.outcome import Outcome
from salt_ros.evaluation import watch_stops
from salt_ros.rollouts import episode_store


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("store")
    sets = [
        f"episodes.folder={folder / 'episodes'}",
        "episodes.chunk=3",
        "episodes.count=6",
        "sim.horizon=30",
        "workers=1",
    ]
    episode_store.main(["--config", "params/manip_offline.yaml", "--set", *sets])
    return deployment_config(load_config("params/manip_offline.yaml", sets))


def test_every_episode_flagged_at_its_start_is_stopped_there(tiny):
    res = watch_stops.run(tiny, threshold=-1e9, n_test=6, hold=5, progress=False)
    assert res["flagged"] == 6 and res["test_episodes"] == 6
    assert all(r["flag_at"] == 0 and r["replay_gap"] == 0.0 for r in res["rows"])
    # five steps of the zero command from a fresh start: the arm holds, nothing fails
    assert all(r["after_stop"] == Outcome.TIMED_OUT for r in res["rows"])
    assert (
        res["flagged_succeeding_stopped"] + res["flagged_failing"] + res["flagged_timed_out"] == 6
    )


def test_a_flag_mid_episode_is_reached_by_replaying_the_recorded_actions(tiny):
    store_eps, _, _ = watch_stops.flagged_episodes(tiny, -1e9, 6)
    r = store_eps[0][0]
    res = watch_stops.replay_with_stop(*_sim_and_actor(tiny), r, flag_at=10, hold=2)
    assert res["replay_gap"] < 1e-5  # the same seed and policy give the recorded scene


def _sim_and_actor(cfg):
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask
    from salt_ros.rollouts.pool import PolicySpec, make_actor

    policy, info = load_model(cfg["paths"]["models"], "policy.pt", kind="policy")
    act = make_actor(PolicySpec.of_module(policy, info["sha256"]), {})
    return TabletopSim(SimConfig(**cfg["sim"])), act, TabletopTask()
