"""Tasks and environments as plugins: a distribution outside salt_ros registers its own.

Protects the plugin mechanism a user relies on to put SALT on their own robot: a task and its
environment registered under the ``salt_ros.tasks`` and ``salt_ros.envs`` entry-point groups
(here by a distribution written into a temporary folder on ``sys.path``, as pip would install
it) are found by name like the built-in ones, the core runs on them (the bridge's simulator,
the goal filter's search, a model's environment from its manifest record), and a name
registered twice, or an entry point that is not a task, is refused with the reason. The
built-in tasks are registered the same way by this package's own metadata.
"""

import textwrap
from importlib.metadata import entry_points

import pytest
import torch

from salt_ros import envs, tasks
from salt_ros.safety import monitor as monitors

PLUGIN = '''
"""A holonomic point robot among one round obstacle, goals anywhere in a square."""
import torch

from salt_ros.envs.base import Box, Environment
from salt_ros.envs.simulators import VectorSimulator
from salt_ros.rollouts.kinds import BATCHED
from salt_ros.safety.monitor import Monitor
from salt_ros.tasks import Task


class Margins(torch.nn.Module):
    def forward(self, aug):
        s, g = aug[:, :2], aug[:, 2:]
        l = (s - g).norm(dim=1) - 0.2
        h = torch.maximum(0.5 - s.norm(dim=1), s.abs().max(dim=1).values - 2.5)
        return l, h


class PointRobot(Environment):
    name = "point2d"
    state_space = Box((-2.5, -2.5), (2.5, 2.5), ("x", "y"))
    goal_space = Box((-2.0, -2.0), (2.0, 2.0), ("gx", "gy"))
    action_space = Box((-1.0, -1.0), (1.0, 1.0), ("vx", "vy"))
    dt, horizon = 0.1, 100

    def __init__(self, speed=1.0):
        self.speed = speed

    def step(self, states, actions):
        return states + self.dt * self.speed * actions.clamp(-1.0, 1.0)

    def target_margin(self, states, goals):
        return Margins()(self.augment(states, goals))[0]

    def failure_margin(self, states, goals):
        return Margins()(self.augment(states, goals))[1]

    def features(self):
        return torch.nn.Identity()

    def margin_module(self):
        return Margins()

    def goal_from_position(self, position):
        return self.check_goals(torch.tensor([position[:2]], dtype=torch.float32))[0]

    def position_of_goal(self, goal):
        return (float(goal[0]), float(goal[1]), 0.0)

    def describe(self):
        return {"name": self.name, "speed": self.speed}


def make(cfg, strict=True):
    extra = set(cfg) - {"speed"}
    if strict and extra:
        raise ValueError(f"point2d takes only 'speed', got {sorted(extra)}")
    return PointRobot(cfg.get("speed", 1.0))


TASK = Task(
    name="toy",
    env_name="point2d",
    goals="continuous",
    table1="dense_grid",
    rollouts=BATCHED,
    stages=(),
    simulator=lambda env, init, seed, distribution: VectorSimulator(env, init),
    session_rtf=1.0,
    ensemble_epsilon=1.0,
    models="MODELS",
    params="PARAMS",
)
NOT_A_TASK = 3


class Blocked(Monitor):
    """A monitor of the plugin's own: straight lines from (-2, 0) hit the obstacle."""

    name = "blocked"

    def _values(self, aug):
        return torch.where(aug[:, 3].abs() < 0.6, 1.0, -1.0)


def make_monitor(env, folder, options):
    return Blocked(env)
'''


def install(folder, name, entry_points_txt, module=None):
    """A distribution as pip leaves it: its dist-info (metadata, entry points), its module."""
    info = folder / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(entry_points_txt))
    if module is not None:
        (folder / "toy_plugin.py").write_text(module)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    code = PLUGIN.replace("MODELS", str(tmp_path / "models")).replace(
        "PARAMS", str(tmp_path / "params")
    )
    install(
        tmp_path,
        "toy_salt_plugin",
        """
        [salt_ros.envs]
        point2d = toy_plugin:make
        [salt_ros.tasks]
        toy = toy_plugin:TASK
        [salt_ros.monitors]
        blocked = toy_plugin:make_monitor
        """,
        code,
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    tasks.refresh()
    monitors.refresh()
    yield tmp_path
    monkeypatch.undo()
    tasks.refresh()
    monitors.refresh()
    import sys

    sys.modules.pop("toy_plugin", None)


def test_a_plugin_task_and_its_environment_are_found_like_the_built_in_ones(plugin):
    from salt_ros.envs import env_of_model, make_env
    from salt_ros.safety.goal_filter import (
        CONTINUOUS,
        Evaluation,
        FilterConfig,
        GoalFilter,
        Request,
        Status,
    )

    assert sorted(tasks.TASKS) == ["manip", "nav", "toy"]
    task = tasks.get_task("toy")
    assert tasks.get_task("point2d") is task  # by its environment's name too
    assert task.model_dir == plugin / "models"
    assert task.graph_config == str((plugin / "params" / "toy_graph.yaml").resolve())
    env = task.make_env()
    assert env.name == "point2d" and make_env({"name": "point2d", "speed": 2.0}).speed == 2.0
    with pytest.raises(ValueError, match="takes only 'speed'"):
        make_env({"name": "point2d", "colour": "red"})
    again = env_of_model({"env": make_env({"name": "point2d", "speed": 0.5}).describe()}, {})
    assert again.speed == 0.5  # a model's environment from its manifest record
    sim = task.make_simulator(env, [-2.0, 0.0])
    assert sim.step(torch.tensor([[1.0, 0.0]]))[0].tolist() == pytest.approx([-1.9, 0.0])

    # the plugin's monitor is found by name, as the reach_avoid_monitor node finds one
    assert monitors.monitor_names() == ["salt", "ensemble", "rewardsum", "blocked"]
    blocked = monitors.load_monitor("blocked", env)
    assert blocked.name == "blocked" and blocked.operating_point().approve == 0.0
    start = torch.tensor([-2.0, 0.0])

    # the filter's continuous search runs on it: behind the obstacle is refused, and the
    # proposed goal is one the plugin's monitor calls safe
    def monitor(goals):
        return Evaluation(blocked.values_at(start, goals), 0.01, 0, "blocked", 0.0, 0.0, "toy")

    f = GoalFilter(env, FilterConfig())
    ok = f.decide(Request("a", CONTINUOUS, (2.0, 1.5, 0.0)), monitor)
    assert ok.status == Status.APPROVED and ok.proposed.position[:2] == (2.0, 1.5)
    alt = f.decide(Request("b", CONTINUOUS, (2.0, 0.0, 0.0)), monitor)
    assert alt.status == Status.ALTERNATIVE and abs(alt.proposed.position[1]) >= 0.6


def test_a_name_registered_twice_or_a_wrong_entry_point_is_refused(plugin, monkeypatch):
    other = plugin / "other"
    install(other, "clash", "[salt_ros.tasks]\nnav = toy_plugin:TASK\n")
    install(other / "more", "clash_env", "[salt_ros.envs]\ndubins = toy_plugin:make\n")
    monkeypatch.syspath_prepend(str(other))
    monkeypatch.syspath_prepend(str(other / "more"))
    tasks.refresh()
    with pytest.raises(ValueError, match=r"task 'nav' is registered twice \(toy_plugin:TASK"):
        tasks.get_task("nav")
    with pytest.raises(ValueError, match="'dubins' is registered twice"):
        envs.make_env("dubins")
    install(other / "mon", "clash_monitor", "[salt_ros.monitors]\nsalt = toy_plugin:TASK\n")
    monkeypatch.syspath_prepend(str(other / "mon"))
    monitors.refresh()
    with pytest.raises(ValueError, match="monitor 'salt' is registered twice"):
        monitors.monitor_names()
    monkeypatch.undo()
    bad = plugin / "bad"
    install(bad, "bad_task", "[salt_ros.tasks]\nthree = toy_plugin:NOT_A_TASK\n")
    monkeypatch.syspath_prepend(str(plugin))
    monkeypatch.syspath_prepend(str(bad))
    tasks.refresh()
    with pytest.raises(ValueError, match="is not a salt_ros Task"):
        sorted(tasks.TASKS)
    monkeypatch.undo()
    renamed = plugin / "renamed"
    install(renamed, "renamed_task", "[salt_ros.tasks]\nother = toy_plugin:TASK\n")
    monkeypatch.syspath_prepend(str(plugin))
    monkeypatch.syspath_prepend(str(renamed))
    tasks.refresh()
    with pytest.raises(ValueError, match="'other' names a task called 'toy'"):
        tasks.get_task("other")


def test_this_package_registers_its_built_in_tasks_and_environments_as_entry_points():
    registered = {ep.name: ep.value for ep in entry_points(group=tasks.ENTRY_POINTS)}
    assert registered["nav"] == "salt_ros.tasks:NAV"
    assert registered["manip"] == "salt_ros.tasks:MANIP"
    envs_ = {ep.name: ep.value for ep in entry_points(group=envs.ENTRY_POINTS)}
    assert envs_ == {"dubins": "salt_ros.envs:dubins", "robosuite": "salt_ros.envs:tabletop"}
    mons = {ep.name: ep.value for ep in entry_points(group=monitors.ENTRY_POINTS)}
    assert mons == {k: f"salt_ros.safety.monitor:{k}_monitor" for k in monitors.BUILT_IN}
    assert monitors.monitor_names() == ["salt", "ensemble", "rewardsum"]
    assert tasks.get_task("nav") is tasks.NAV and sorted(tasks.TASKS) == ["manip", "nav"]


def test_one_refresh_reads_every_registry_again(tmp_path, monkeypatch):
    # A distribution installed into a running interpreter brings a task, its environment and
    # a monitor: the documented tasks.refresh() must make all three visible, though each
    # registry was read (and cached) before.
    assert "blocked" not in monitors.monitor_names() and "toy" not in tasks.TASKS
    install(
        tmp_path,
        "late_plugin",
        "[salt_ros.envs]\npoint2d = toy_plugin:make\n[salt_ros.tasks]\ntoy = toy_plugin:TASK\n"
        "[salt_ros.monitors]\nblocked = toy_plugin:make_monitor\n",
        PLUGIN.replace("MODELS", str(tmp_path)).replace("PARAMS", str(tmp_path)),
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        tasks.refresh()
        assert "toy" in tasks.TASKS and "point2d" in envs.env_factories()
        assert "blocked" in monitors.monitor_names()
    finally:
        monkeypatch.undo()
        tasks.refresh()
        import sys

        sys.modules.pop("toy_plugin", None)
    assert "blocked" not in monitors.monitor_names()
