"""The pool kind of rollouts opens the pool a stage's config asks for, and closes it.

Its own module: the pool's workers each hold a CPU, so it must not run beside another
module's pool (test_sim_pool keeps one for its whole module).
"""

from dataclasses import asdict

import numpy as np
import pytest

from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
from salt_ros.rollouts.kinds import POOL
from salt_ros.rollouts.pool import EpisodeTask, PolicySpec, make_actor, run_episode

pytestmark = pytest.mark.sim


def test_the_pool_kind_opens_the_pool_a_config_asks_for_and_closes_it():
    import ray

    task = EpisodeTask(seed=11, goal=1, max_steps=40, record=True, noise_seed=1)
    cfg = {"workers": 2, "sim": asdict(SimConfig())}
    with POOL.open(cfg, workers=1) as pool:  # workers overrides the config's
        assert len(pool.actors) == 1 and ray.is_initialized()
        (a,) = pool.run([task], PolicySpec("expert"), progress=False)
    assert pool.actors == [] and not ray.is_initialized()  # its own Ray stopped with it
    sim = TabletopSim(SimConfig(**cfg["sim"]))
    try:
        b = run_episode(sim, make_actor(PolicySpec("expert"), {}, task.noise_seed), task)
    finally:
        sim.close()
    assert (a.outcome, a.steps) == (b.outcome, b.steps) and np.array_equal(a.scenes, b.scenes)
