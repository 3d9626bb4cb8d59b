"""The tabletop task: state layout, margins at constructed states, and the real simulation.

Protects the 20D manipulation task: state layout, margins at constructed states, and the real
robosuite scene.
"""

import math

import numpy as np
import pytest
import torch

from salt_ros.envs.tabletop_spec import (
    FAILURE_DISTANCE,
    LIFT_HEIGHT,
    OBJECT_IDS,
    OBJECTS,
    SCENE_DIM,
    STATE_DIM,
    TabletopMargins,
    goal_state,
)


def scene(ee=(0.0, 0.0, 1.0), flags=(0.0, 0.0), lift=(0.0, 0.0, 0.0)):
    """A scene state with the objects at home, each raised by ``lift`` (m)."""
    s = torch.zeros(1, SCENE_DIM)
    s[0, 0:3] = torch.tensor(ee)
    s[0, 6] = 1.0  # identity quaternion (x, y, z, w)
    s[0, 7:9] = torch.tensor(flags)
    for k, o in enumerate(OBJECTS):
        s[0, 9 + 7 * k : 12 + 7 * k] = torch.tensor([*o.home, o.rest_z + lift[k]])
        s[0, 15 + 7 * k] = 1.0
    return s


def test_goal_state_layout_picks_the_goal_object():
    s = scene(ee=(0.1, 0.2, 1.0))
    for k in range(3):
        x = goal_state(s, torch.tensor([[float(k)]]))
        assert x.shape == (1, STATE_DIM)
        assert torch.allclose(x[0, 9:12], s[0, 9 + 7 * k : 12 + 7 * k])
        assert torch.allclose(x[0, 16:19], s[0, 0:3] - s[0, 9 + 7 * k : 12 + 7 * k])
        assert x[0, 19] == k and torch.equal(x[0, 0:9], s[0, 0:9])


def test_target_margin_is_the_lift_height():
    m = TabletopMargins()
    for k in range(3):
        g = torch.tensor([[float(k)]])
        l0, _ = m(goal_state(scene(), g))
        assert float(l0) == pytest.approx(LIFT_HEIGHT, abs=1e-6)
        lifted = [0.0, 0.0, 0.0]
        lifted[k] = 0.08
        l1, _ = m(goal_state(scene(lift=lifted), g))
        assert float(l1) == pytest.approx(LIFT_HEIGHT - 0.08, abs=1e-6) and float(l1) < 0
        other = [0.08 if j != k else 0.0 for j in range(3)]  # lifting the wrong ones
        l2, _ = m(goal_state(scene(lift=other), g))
        assert float(l2) == pytest.approx(LIFT_HEIGHT, abs=1e-6)


def test_failure_margin_is_a_closed_gripper_away_from_the_object():
    m = TabletopMargins()
    g = torch.tensor([[0.0]])
    mug = OBJECTS[0]
    far = (mug.home[0], mug.home[1], mug.rest_z + 0.3)  # 0.3 m above the mug
    _, h_open = m(goal_state(scene(ee=far), g))
    assert float(h_open) == pytest.approx(-FAILURE_DISTANCE)
    _, h_closed = m(goal_state(scene(ee=far, flags=(1.0, 1.0)), g))
    assert (
        float(h_closed) == pytest.approx(0.3 - FAILURE_DISTANCE, abs=1e-6) and float(h_closed) > 0
    )
    _, h_one = m(goal_state(scene(ee=far, flags=(1.0, 0.0)), g))
    assert float(h_one) < 0  # one finger closed is not "closed"
    near = (mug.home[0], mug.home[1], mug.rest_z + 0.05)
    _, h_holding = m(goal_state(scene(ee=near, flags=(1.0, 1.0)), g))
    assert (
        float(h_holding) == pytest.approx(0.05 - FAILURE_DISTANCE, abs=1e-6)
        and float(h_holding) < 0
    )


def test_margins_script_and_objects_are_documented():
    scripted = torch.jit.script(TabletopMargins())
    x = goal_state(scene(), torch.tensor([[2.0]]))
    assert torch.allclose(scripted(x)[0], TabletopMargins()(x)[0])
    assert OBJECT_IDS == ("red_mug", "brown_bowl", "red_bowl")
    assert OBJECTS[0].handle and not OBJECTS[1].handle
    assert OBJECTS[2].wall < OBJECTS[1].wall and OBJECTS[2].friction < OBJECTS[1].friction


@pytest.fixture(scope="module")
def sim():
    from salt_ros.envs.robosuite_tabletop import TabletopSim

    s = TabletopSim()
    yield s
    s.close()


@pytest.mark.sim
def test_seeded_resets_repeat_and_objects_rest_on_the_table(sim):
    a = sim.reset(7)
    b = sim.reset(7)
    c = sim.reset(8)
    assert np.allclose(a, b) and not np.allclose(a, c)
    for _ in range(5):
        s = sim.step(np.zeros(7))
    for k, o in enumerate(OBJECTS):
        assert abs(s[11 + 7 * k] - o.rest_z) < 2e-3  # standing, not sinking or flying
        assert np.linalg.norm(s[9 + 7 * k : 11 + 7 * k] - np.array(o.home)) < 0.05
        assert math.isclose(np.linalg.norm(s[12 + 7 * k : 16 + 7 * k]), 1.0, rel_tol=1e-5)
    assert s[7:9].tolist() == [0.0, 0.0]  # fingers start open


@pytest.mark.sim
def test_the_fast_control_path_simulates_exactly_what_robosuite_does():
    """FastControl against robosuite's own step: the same episodes, bit for bit.

    Deployment starts (the arm up to 0.25 rad from its home pose), the shipped policy until it
    lifts, fails or 60 steps pass, then random actions with the gripper opening and closing; the
    scene state after every step must be equal, not close. A fast path that drops one substep,
    rounds anything differently or passes an array of another layout to robosuite's numba
    kernels (which compile per layout, with their own roundings) fails here.
    """
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import FastControl, SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask
    from salt_ros.rollouts.pool import EpisodeTask, run_episode
    from salt_ros.tasks import get_task

    env = TabletopTask()
    policy, _ = load_model(get_task("manip").model_dir, "policy.pt", kind="policy")

    def act(x):
        with torch.inference_mode():
            return policy(x.unsqueeze(0))[0].numpy()

    cfg = {"position_noise": 0.04, "joint_noise": 0.25}
    plain = TabletopSim(SimConfig(**cfg, fast_control=False))
    fast = TabletopSim(SimConfig(**cfg, fast_control=True))
    rng = np.random.default_rng(0)
    try:
        assert FastControl.supports(fast.env) and fast.env.fast_control
        for k in range(3):
            task = EpisodeTask(seed=7_100_000 + k, goal=k, max_steps=60, record=True)
            a, b = (run_episode(s, act, task, env) for s in (plain, fast))
            assert (a.outcome, a.steps) == (b.outcome, b.steps)
            assert np.array_equal(a.scenes, b.scenes) and np.array_equal(a.actions, b.actions)
            for _ in range(20):  # then off the policy's path, gripper included
                u = rng.uniform(-1, 1, 7)
                assert np.array_equal(plain.step(u), fast.step(u))
        assert fast.env._fast is not None  # the fast path ran, not a fallback
    finally:
        plain.close()
        fast.close()


@pytest.mark.sim
def test_closing_on_nothing_sets_both_flags(sim):
    sim.reset(3)
    for _ in range(15):
        s = sim.step(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    assert s[7:9].tolist() == [1.0, 1.0]


@pytest.mark.sim
@pytest.mark.parametrize("goal", [0, 1, 2])
def test_the_expert_lifts_each_object(sim, goal):
    from salt_ros.experts.tabletop_expert import TabletopExpert

    expert = TabletopExpert()
    margins = TabletopMargins()
    sc = sim.reset(100 + goal)
    expert.reset(100 + goal)
    for _ in range(120):
        x = goal_state(torch.tensor(sc, dtype=torch.float32)[None], torch.tensor([[float(goal)]]))
        target, h = margins(x)
        assert float(h) <= 0, "the expert closed on nothing"
        if float(target) <= 0:
            return
        sc = sim.step(expert(x[0].double().numpy()))
    pytest.fail(f"the expert did not lift {OBJECT_IDS[goal]} within 120 steps")


@pytest.mark.sim
def test_the_bridge_simulators():
    from salt_ros.core.errors import InvalidInputError
    from salt_ros.envs import make_env
    from salt_ros.envs.simulators import RobosuiteSimulator, VectorSimulator
    from salt_ros.tasks import get_task

    nav = get_task("nav").make_simulator(make_env("dubins"), [-3.0, 0.0, 1.57])
    assert isinstance(nav, VectorSimulator) and nav.settable
    assert nav.reset([-2.0, 0.0, 0.0]).tolist() == [[-2.0, 0.0, 0.0]]
    with pytest.raises(InvalidInputError):
        nav.reset([float("nan"), 0.0, 0.0])
    table = get_task("manip").make_simulator(make_env("robosuite"), [], seed=4)
    try:
        assert isinstance(table, RobosuiteSimulator) and not table.settable
        first = table.state.clone()
        assert table.seed == 4 and first.shape == (1, 30)
        table.reset(seed=-1)
        assert table.seed == 5 and not torch.equal(table.state, first)
        assert torch.equal(table.reset(seed=4), first)  # an episode is its seed
        with pytest.raises(InvalidInputError, match="seed"):
            table.reset([0.0] * 30)
        assert table.step(torch.zeros(1, 7)).shape == (1, 30)
        assert not table.ended(10) and table.ended(500)
    finally:
        table.close()
    # the deployment distribution: the same seed, wider starts (manip_offline.yaml's section)
    from salt_ros.tasks import tabletop_sim_config

    assert (tabletop_sim_config("sim").position_noise, tabletop_sim_config().joint_noise) == (
        0.03,
        0.02,
    )
    wide = tabletop_sim_config("deployment")
    assert (wide.position_noise, wide.joint_noise) == (0.04, 0.25)
    deploy = get_task("manip").make_simulator(make_env("robosuite"), [], 4, "deployment")
    try:
        assert deploy.sim.config == wide and not torch.equal(deploy.state, first)
    finally:
        deploy.close()
    with pytest.raises(ValueError, match="no distribution 'moon'"):
        get_task("manip").make_simulator(make_env("robosuite"), [], 4, "moon")
    with pytest.raises(ValueError, match="has no distribution 'deployment'"):
        get_task("nav").make_simulator(make_env("dubins"), [-3.0, 0.0, 1.57], 0, "deployment")


def test_the_filter_proposes_the_nearest_safe_object_on_the_table():
    """Euclidean between the objects' home spots; the requested one is unsafe."""
    from salt_ros.envs import make_env
    from salt_ros.safety.goal_filter import (
        DISCRETE,
        Evaluation,
        FilterConfig,
        GoalFilter,
        Request,
        Status,
    )
    from salt_ros.similarity import measure_for_env

    env = make_env("robosuite")
    filt = GoalFilter(env, FilterConfig(), similarity=measure_for_env(env, "euclidean"))

    def only(*safe):
        def evaluate(goals):
            v = torch.tensor([-0.2 if int(g) in safe else 0.2 for g in goals[:, 0]])
            return Evaluation(v, 0.01)

        return evaluate

    # The brown bowl (home (0, 0.02)) is nearer the red mug (-0.02, -0.2) than the red bowl.
    d = filt.decide(Request("a", DISCRETE, (0, 0, 0), "red_mug", ""), only(1, 2))
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "brown_bowl"
    d = filt.decide(Request("b", DISCRETE, (0, 0, 0), "red_mug", ""), only(2))
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "red_bowl"
    d = filt.decide(Request("c", DISCRETE, (0, 0, 0), "red_bowl", ""), only(2))
    assert d.status == Status.APPROVED
    d = filt.decide(Request("d", DISCRETE, (0, 0, 0), "teapot", ""), only(0, 1, 2))
    assert d.status == Status.INVALID and "unknown object" in d.reason


def test_table1_seeds_merge_only_with_the_same_network_and_sampling():
    from salt_ros.evaluation.table1 import aggregate, merge

    def row(seed, f1, sha="a", pairs=1000):
        return {
            "seed": seed,
            "value_sha256": sha,
            "pairs": pairs,
            "candidates": 10,
            "tsr": 80.0,
            "tfr": 5.0,
            "fsr": 5.0,
            "ffr": 10.0,
            "f1": f1,
        }

    old = [row(0, 0.9), row(1, 0.7, sha="b"), row(2, 0.8, pairs=10)]
    rows = merge(old, [row(3, 0.94), row(0, 0.92)])
    assert [r["seed"] for r in rows] == [0, 3] and rows[0]["f1"] == 0.92
    agg = aggregate(rows)
    assert agg["seeds"] == 2 and agg["f1"]["mean"] == pytest.approx(0.93)
    assert agg["f1"]["std"] == pytest.approx(0.0141421, rel=1e-4)  # sample std
