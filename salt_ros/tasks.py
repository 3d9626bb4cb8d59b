"""The task registry: what differs between the tasks, declared once and taken by name.

A task has one name everywhere (``nav``, ``manip``): its shipped model folder
(``salt_ros/models/<name>``), its parameter files (``params/<name>_offline.yaml``,
``params/<name>_graph.yaml``), its session bag and the ``--task`` of the commands. Its
environment keeps its own name (``dubins``, ``robosuite``), which the manifests record;
:func:`get_task` accepts either.

Tasks are plugins: a :class:`Task` registered under the entry-point group ``salt_ros.tasks``
(``name = module:TASK``) is found like the two built-in ones, which this package registers the
same way (``setup.py``); its environment registers under ``salt_ros.envs``
(:mod:`salt_ros.envs`). A plugin task names its own model and parameter folders.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from salt_ros.core import plugins
from salt_ros.core.model_store import shipped_model_dir
from salt_ros.core.plugins import cached, loaded, scan
from salt_ros.envs import Environment, make_env
from salt_ros.envs.simulators import RobosuiteSimulator, VectorSimulator
from salt_ros.rollouts.kinds import BATCHED, POOL, Rollouts


@dataclass(frozen=True)
class Task:
    """One task: its environment, simulator, goals, Table I protocol and offline stages."""

    name: str
    env_name: str  # the environment's own name (envs.make_env, manifests, ROS ``env`` param)
    goals: str  # "continuous" (positions, Gaussian search) or "discrete" (objects, enumerated)
    table1: str  # Table I protocol: "dense_grid" or "near_boundary"
    #: how the offline stages run its policy: ``BATCHED`` (tensor dynamics, many at once) or
    #: ``POOL`` (simulator processes), from :mod:`salt_ros.rollouts.kinds`
    rollouts: Rollouts
    stages: tuple[tuple[str, str], ...]  # (stage, module with a main(argv)), in pipeline order
    #: (env, initial_state, seed, distribution) -> the sim_bridge's simulator
    simulator: Callable[[Environment, list[float], int, str], object]
    session_rtf: float  # real-time factor of the scripted session
    ensemble_epsilon: float  # the Ensemble baseline's variance threshold (the paper's value)
    #: A start from which a request is refused and an alternative proposed (for a newcomer at
    #: the terminal: ``reset``), with the hint that shows it; () for seeded episodes.
    try_start: tuple[float, ...] = ()
    try_hint: str = ""
    #: The scripted session's requests, "module:function" (client, ok) -> ok: run by
    #: ``salt_ros.ros.session`` on the running graph (imported only then: it needs rclpy).
    session: str = ""
    #: Named start distributions the bridge can draw episodes from (its ``distribution``
    #: parameter; the first is the default), () for a task started from a given state.
    distributions: tuple[str, ...] = ()
    #: A plugin's own folders: its models (manifest beside them) and its parameter files
    #: (``<name>_offline.yaml``, ``<name>_graph.yaml``); None: this package's.
    models: Path | None = None
    params: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.rollouts, Rollouts):
            raise TypeError(
                f"task {self.name!r}: rollouts is {self.rollouts!r}; expected a Rollouts "
                "(salt_ros.rollouts.kinds.BATCHED or POOL)"
            )

    @property
    def model_dir(self) -> Path:
        """The folder of the models shipped for this task."""
        return Path(self.models) if self.models is not None else shipped_model_dir(self.name)

    @property
    def offline_config(self) -> str:
        """The offline pipeline's config."""
        if self.params is not None:
            return str(Path(self.params) / f"{self.name}_offline.yaml")
        return f"params/{self.name}_offline.yaml"

    @property
    def graph_config(self) -> str:
        """The node graph's parameters (an absolute path: see :func:`shipped_params`)."""
        if self.params is not None:
            return str((Path(self.params) / f"{self.name}_graph.yaml").resolve())
        return str(shipped_params(f"{self.name}_graph.yaml"))

    @property
    def session_bag(self) -> str:
        """Where the scripted session records."""
        return f"bags/{self.name}_session.mcap"

    def make_env(self) -> Environment:
        """The task's environment."""
        return make_env(self.env_name)

    def make_simulator(
        self, env: Environment, initial_state: list[float], seed: int = 0, distribution: str = ""
    ):
        """The simulator the sim_bridge steps for this task ('' : the default distribution)."""
        if distribution and distribution not in self.distributions:
            known = ", ".join(self.distributions) or "none: it starts from initial_state"
            raise ValueError(f"task {self.name!r} has no distribution {distribution!r} ({known})")
        return self.simulator(env, initial_state, seed, distribution or self.default_distribution)

    @property
    def default_distribution(self) -> str:
        """The start distribution used unless another is asked for ('' if none)."""
        return self.distributions[0] if self.distributions else ""

    def session_script(self) -> Callable:
        """The scripted session's function (see ``session``); ValueError if it has none."""
        module, _, name = self.session.partition(":")
        if not module or not name:
            raise ValueError(f"task {self.name!r} has no scripted session")
        return getattr(importlib.import_module(module), name)


def shipped_params(filename: str) -> Path:
    """A parameter file the package ships: the source tree's ``params/``, else the install's.

    In the repository (or an editable install) that is ``<repo>/params``; in a colcon install
    the files are in the package's share folder (``share/salt_ros/params``), found through the
    ament index. Either way the path is absolute, so commands work from any folder.
    """
    source = Path(__file__).resolve().parents[1] / "params" / filename
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("salt_ros")) / "params" / filename
    except Exception:  # no ament index (pip-only machine) or package not in it
        return source
    return installed if installed.is_file() else source


def tabletop_sim_config(distribution: str = "sim"):
    """The tabletop's simulation settings for a start distribution of manip_offline.yaml.

    ``sim``: the demonstrations' (objects +-3 cm, joints 0.02 rad); ``deployment``: where the
    robot is evaluated and the deployment value was trained (+-4 cm, 0.25 rad).
    """
    from salt_ros.core.config import deployment_config, load_config
    from salt_ros.envs.robosuite_tabletop import SimConfig

    cfg = load_config(shipped_params("manip_offline.yaml"))
    if distribution == "deployment":
        cfg = deployment_config(cfg)
    elif distribution != "sim":
        raise ValueError(f"no tabletop distribution {distribution!r} (sim, deployment)")
    return SimConfig(**cfg["sim"])


NAV = Task(
    name="nav",
    env_name="dubins",
    goals="continuous",
    table1="dense_grid",
    rollouts=BATCHED,
    stages=(
        ("expert", "salt_ros.experts.grid_reach_avoid"),
        ("bc", "salt_ros.learning.bc"),
        # value_uniform.pt first: value.pt adds rollouts where it is unsure (value.focus_*)
        ("value_uniform", "salt_ros.learning.value"),
        ("value_rollout", "salt_ros.learning.value"),
        ("value_rarl", "salt_ros.learning.value"),
        ("report", "salt_ros.evaluation.report"),
    ),
    simulator=lambda env, init, seed, distribution: VectorSimulator(env, init),
    session_rtf=4.0,
    ensemble_epsilon=2.5,
    # the session's out-of-distribution start: (3, 2) is refused, (3, 1.27) proposed
    try_start=(1.391, 2.514, 0.506),
    try_hint="`goal 2` is refused here and (3, 1.27) proposed; `goal 0` from `reset initial`",
    session="salt_ros.ros.session:run_nav",
)
MANIP = Task(
    name="manip",
    env_name="robosuite",
    goals="discrete",
    table1="near_boundary",
    rollouts=POOL,
    stages=(
        ("demos", "salt_ros.learning.tabletop_demos"),
        ("bc", "salt_ros.learning.tabletop_bc"),
        ("value", "salt_ros.learning.value"),
        ("table1", "salt_ros.evaluation.table1"),
    ),
    simulator=lambda env, init, seed, distribution: RobosuiteSimulator(
        env, seed, tabletop_sim_config(distribution)
    ),
    distributions=("sim", "deployment"),
    session_rtf=1.0,  # robosuite in real time
    ensemble_epsilon=0.0175,
    try_hint="`object red_mug drinking soup`; `reset SEED` starts another episode",
    session="salt_ros.ros.session:run_manip",
)

#: The entry-point group tasks register under.
ENTRY_POINTS = "salt_ros.tasks"
#: The built-in tasks, also registered as entry points; kept here so that a source checkout
#: that was never installed (no entry points) still has them.
BUILT_IN = {"nav": NAV, "manip": MANIP}


@cached
def _registered() -> dict[str, Task]:
    out = {}
    for name, entry in scan(
        ENTRY_POINTS, BUILT_IN, lambda n: f"{__name__}:{n.upper()}", "task"
    ).items():
        task = loaded(entry)
        if not isinstance(task, Task):
            raise ValueError(f"entry point {name} = {entry.value} is not a salt_ros Task")
        if task.name != name:
            raise ValueError(f"entry point {name!r} names a task called {task.name!r}")
        out[name] = task
    return out


class _Registry(Mapping):
    """The registered tasks by name, read from the entry points when first asked."""

    def __getitem__(self, name: str) -> Task:
        return _registered()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(_registered())

    def __len__(self) -> int:
        return len(_registered())


TASKS: Mapping[str, Task] = _Registry()


def refresh() -> None:
    """Read the entry points again at the next lookup (tasks, environments and monitors)."""
    plugins.refresh()


def get_task(name: str) -> Task:
    """The task called ``name`` (or whose environment is called so); ValueError if none."""
    if name in TASKS:
        return TASKS[name]
    for task in TASKS.values():
        if task.env_name == name:
            return task
    known = sorted(TASKS) + sorted(t.env_name for t in TASKS.values())
    raise ValueError(f"unknown task {name!r}; known: {known}")
