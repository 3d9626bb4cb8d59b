"""Runtime monitors behind one interface: a score per (state, goal), and a flag.

A monitor answers "can the policy, asked for goal g from state s, reach it without failing?"
through a score with the SALT sign convention: ``score > flag_threshold`` raises a flag (predicted
unsafe). SALT's learned value is one implementation (the score is V); the Table II baselines
plug in beside it with the threshold folded into the score, so that theirs flag above 0:

- ``EnsembleMonitor``: score = variance of the members' actions - epsilon. It is open loop: at
  request time it can only judge the current state, and during an execution
  ``step_flags`` is the per-step check it needs.
- ``RewardSumMonitor``: score = threshold - R, with R the discounted sparse-reward return.

:func:`load_monitor` builds any of them by name (the ``monitor`` parameter of the
reach_avoid_monitor node). Monitors are plugins: a factory registered under the entry-point
group ``salt_ros.monitors`` (``name = module:factory``, called ``factory(env, folder,
options)`` with a :class:`MonitorOptions`, returning a :class:`Monitor`) is found like the
three built-in ones, which this package registers the same way (``setup.py``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from salt_ros.core import plugins
from salt_ros.core.batching import batched_forward
from salt_ros.core.calibration import OperatingPoint, operating_point
from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import load_model
from salt_ros.core.plugins import cached, loaded, scan
from salt_ros.envs.base import Environment
from salt_ros.tasks import get_task


def baseline_operating_point(name: str) -> OperatingPoint:
    """A Table II baseline's operating point: its score flags above 0, uncalibrated."""
    return OperatingPoint(
        0.0, 0.0, f"the {name} baseline monitor flags above 0 (uncalibrated)", False
    )


class MonitorError(RuntimeError):
    """The monitor could not produce a trustworthy value (the goal must be treated as unsafe)."""


class Monitor(ABC):
    """Scores (state, goal) pairs; lower is safer, ``<= flag_threshold`` predicted safe."""

    name: str = ""
    #: True when the monitor cannot look ahead and must check every step of an execution.
    open_loop: bool = False
    flag_threshold: float = 0.0
    #: The model files it runs on, for messages and diagnostics ("" if none).
    source: str = ""
    #: A baseline's scores fold its threshold in and flag above 0 (its operating point says
    #: so); False for a reach-avoid value, judged against the thresholds it states.
    baseline: bool = True

    def __init__(self, env: Environment):
        self.env = env

    def describe(self) -> str:
        """The monitor and its settings, for messages and diagnostics."""
        return self.name

    def operating_point(self, override: float = math.nan) -> OperatingPoint:
        """The thresholds this monitor's scores are judged at, and what they rest on.

        A Table II baseline folds its own threshold (epsilon, the return's) into its score,
        which flags above 0; nothing calibrates it, and ``override`` does not apply.
        """
        return baseline_operating_point(self.name)

    def flags(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """True where the monitor flags (state, goal) as unsafe."""
        return self.values(states, goals) > self.flag_threshold

    def step_flags(self, aug: torch.Tensor) -> torch.Tensor:
        """The per-step check at augmented states [N, aug_dim] (closed-loop monitors: none)."""
        return torch.zeros(aug.shape[0], dtype=torch.bool)

    @abstractmethod
    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        """Values for validated augmented states [N, aug_dim] -> [N]."""

    def values(self, states: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """V for N states and N goals, after validating both (InvalidInputError if bad)."""
        states = self.env.check_states(states).to(torch.float32)
        goals = self.env.check_goals(goals).to(torch.float32)
        if states.shape[0] != goals.shape[0]:
            raise InvalidInputError(
                f"{states.shape[0]} states but {goals.shape[0]} goals: pass one goal per state"
            )
        return self._values(self.env.augment(states, goals))

    def values_at(self, state: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """V of M candidate goals at one state ([state_dim] or [1, state_dim]) -> [M]."""
        state = state.reshape(1, -1)
        return self.values(state.expand(goals.shape[0], -1), goals)


class LearnedValueMonitor(Monitor):
    """SALT's monitor: a TorchScript reach-avoid value network verified against its manifest."""

    name = "salt"
    baseline = False

    def __init__(
        self,
        env: Environment,
        module: torch.nn.Module,
        info: dict | None = None,
        threshold: float = 0.0,
    ):
        super().__init__(env)
        self.module = module
        self.info = info or {}
        self.flag_threshold = float(threshold)
        expected = self.info.get("input_dim", env.aug_dim)
        if expected != env.aug_dim:
            raise InvalidInputError(
                f"value model takes {expected}-D inputs but environment {env.name!r} has "
                f"{env.aug_dim}-D augmented states"
            )

    @classmethod
    def from_folder(
        cls, env: Environment, folder: Path | None = None, filename: str = "value.pt"
    ) -> LearnedValueMonitor:
        """Load ``filename`` from ``folder`` (default: the models shipped for ``env``)."""
        folder = Path(folder) if folder is not None else get_task(env.name).model_dir
        module, entry = load_model(folder, filename, kind="value", env_description=env.describe())
        mon = cls(env, module, entry)
        mon.source = filename
        return mon

    def operating_point(self, override: float = math.nan) -> OperatingPoint:
        """V's operating point: the calibration in the value's manifest entry, or ``override``.

        ValueError if the calibration was made for another file (see
        :func:`salt_ros.core.calibration.operating_point`).
        """
        return operating_point(self.info, override)

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        out = batched_forward(self.module, aug)
        if not bool(torch.isfinite(out).all()):
            # Never let a NaN value read as "not > 0": the caller must treat it as unknown.
            raise MonitorError("value model returned non-finite values for finite input")
        return out


class EnsembleMonitor(Monitor):
    """The Ensemble baseline: an open-loop check of M policies' disagreement, step by step.

    It cannot look ahead: it flags a (state, goal) once, at any step of the execution, the
    variance of the members' actions (population variance over members, summed over action
    dimensions: the trace of their covariance) exceeds ``epsilon``. Its score is
    variance - epsilon, so that it flags above 0 like the others.
    """

    name = "ensemble"
    open_loop = True

    def __init__(
        self, env: Environment, members: list[torch.nn.Module], epsilon: float, info=None
    ):
        if len(members) < 2:
            raise InvalidInputError(f"an ensemble needs at least 2 members, got {len(members)}")
        if not epsilon >= 0:
            raise InvalidInputError(f"epsilon must be >= 0, got {epsilon}")
        super().__init__(env)
        self.members = members
        self.epsilon = float(epsilon)
        self.info = info or {}

    @classmethod
    def from_folder(
        cls, env: Environment, epsilon: float, folder: Path | None = None, members: int = 5
    ) -> EnsembleMonitor:
        """Load ``ensemble_1.pt`` ... ``ensemble_<members>.pt``, each checked by its manifest."""
        folder = Path(folder) if folder is not None else get_task(env.name).model_dir
        loaded = [
            load_model(
                folder, f"ensemble_{k}.pt", kind="ensemble_member", env_description=env.describe()
            )
            for k in range(1, members + 1)
        ]
        info = {"sha256": loaded[0][1].get("sha256", "?")}
        mon = cls(env, [m for m, _ in loaded], epsilon, info)
        mon.source = f"ensemble_1..{members}.pt"
        return mon

    def describe(self) -> str:
        """Name, member count and epsilon."""
        return f"ensemble of {len(self.members)}, epsilon {self.epsilon:g}"

    def variance(self, aug: torch.Tensor) -> torch.Tensor:
        """Disagreement of the members at augmented states [N, aug_dim] -> [N]."""
        actions = torch.stack([batched_forward(m, aug) for m in self.members])
        out = actions.reshape(len(self.members), aug.shape[0], -1).var(dim=0, unbiased=False)
        return out.sum(dim=1)

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        out = self.variance(aug) - self.epsilon
        if not bool(torch.isfinite(out).all()):
            raise MonitorError("ensemble members returned non-finite actions for finite input")
        return out

    def step_flags(self, aug: torch.Tensor) -> torch.Tensor:
        """The per-step check: True where the members disagree by more than epsilon."""
        return self.variance(aug) > self.epsilon


class RewardSumMonitor(Monitor):
    """The RewardSum baseline: flags when the discounted sparse-reward return R < threshold.

    Its score is threshold - R (flags above 0). The threshold is the one the network was
    trained and documented with (its manifest entry), unless given.
    """

    name = "rewardsum"

    def __init__(self, env: Environment, module: torch.nn.Module, threshold: float, info=None):
        super().__init__(env)
        if not math.isfinite(threshold):
            raise InvalidInputError(f"the RewardSum threshold must be finite, got {threshold}")
        self.module = module
        self.threshold = float(threshold)
        self.info = info or {}

    @classmethod
    def from_folder(
        cls, env: Environment, folder: Path | None = None, threshold: float | None = None
    ) -> RewardSumMonitor:
        """Load ``rewardsum.pt``, checked by its manifest; its threshold from there."""
        folder = Path(folder) if folder is not None else get_task(env.name).model_dir
        module, entry = load_model(
            folder, "rewardsum.pt", kind="rewardsum", env_description=env.describe()
        )
        tau = float(entry["config"]["threshold"]) if threshold is None else float(threshold)
        mon = cls(env, module, tau, entry)
        mon.source = "rewardsum.pt"
        return mon

    def describe(self) -> str:
        """Name and threshold."""
        return f"rewardsum, threshold {self.threshold:g}"

    def returns(self, aug: torch.Tensor) -> torch.Tensor:
        """The predicted discounted return R at augmented states [N, aug_dim] -> [N]."""
        return batched_forward(self.module, aug).reshape(-1)

    def _values(self, aug: torch.Tensor) -> torch.Tensor:
        out = self.threshold - self.returns(aug)
        if not bool(torch.isfinite(out).all()):
            raise MonitorError("RewardSum model returned non-finite values for finite input")
        return out


@dataclass(frozen=True)
class MonitorOptions:
    """What the reach_avoid_monitor node's parameters say to a monitor's factory.

    A factory takes what it needs and ignores the rest.
    """

    value_file: str = "value.pt"  # the value network's file in the model folder
    threshold: float = 0.0  # the score above which it flags (SALT's; baselines fold theirs in)
    epsilon: float | None = None  # the Ensemble's; None: the task's (the paper's value)
    members: int = 5  # the Ensemble's members
    rewardsum_threshold: float | None = None  # RewardSum's; None: its manifest's


#: ``factory(env, folder, options) -> Monitor``: what a monitor registers.
MonitorFactory = Callable[[Environment, "Path | None", MonitorOptions], Monitor]


def salt_monitor(env: Environment, folder: Path | None, o: MonitorOptions) -> Monitor:
    """SALT's learned reach-avoid value (``o.value_file``)."""
    mon = LearnedValueMonitor.from_folder(env, folder, o.value_file)
    mon.flag_threshold = float(o.threshold)
    return mon


def ensemble_monitor(env: Environment, folder: Path | None, o: MonitorOptions) -> Monitor:
    """The Ensemble baseline (``ensemble_<k>.pt``; the task's epsilon unless given)."""
    eps = get_task(env.name).ensemble_epsilon if o.epsilon is None else o.epsilon
    return EnsembleMonitor.from_folder(env, eps, folder, o.members)


def rewardsum_monitor(env: Environment, folder: Path | None, o: MonitorOptions) -> Monitor:
    """The RewardSum baseline (``rewardsum.pt``)."""
    return RewardSumMonitor.from_folder(env, folder, o.rewardsum_threshold)


#: The entry-point group monitors register under.
ENTRY_POINTS = "salt_ros.monitors"
#: The built-in monitors, also registered as entry points; kept here so that a source
#: checkout that was never installed still has them.
BUILT_IN: dict[str, MonitorFactory] = {
    "salt": salt_monitor,
    "ensemble": ensemble_monitor,
    "rewardsum": rewardsum_monitor,
}


@cached
def _registered() -> dict[str, MonitorFactory]:
    own = lambda n: f"{__name__}:{BUILT_IN[n].__name__}"  # noqa: E731
    out = {}
    for name, entry in scan(ENTRY_POINTS, BUILT_IN, own, "monitor").items():
        factory = loaded(entry)
        if not callable(factory):
            raise ValueError(f"entry point {name} = {entry.value} is not a monitor factory")
        out[name] = factory
    return out


def monitor_names() -> list[str]:
    """The registered monitors' names, built-in ones first."""
    return list(_registered())


def refresh() -> None:
    """Read the entry points again at the next lookup (every registry's: core.plugins)."""
    plugins.refresh()


def load_monitor(
    kind: str,
    env: Environment,
    folder: Path | None = None,
    *,
    value_file: str = "value.pt",
    threshold: float = 0.0,
    epsilon: float | None = None,
    members: int = 5,
    rewardsum_threshold: float | None = None,
) -> Monitor:
    """The monitor called ``kind``, loaded from ``folder`` (default: the shipped models).

    ``epsilon`` None takes the task's (2.5 navigation, 0.0175 manipulation, as in the paper);
    ``rewardsum_threshold`` None takes the one in the RewardSum manifest entry.
    """
    factories = _registered()
    if kind not in factories:
        raise InvalidInputError(f"unknown monitor {kind!r}; known: {', '.join(factories)}")
    options = MonitorOptions(value_file, threshold, epsilon, members, rewardsum_threshold)
    mon = factories[kind](env, folder, options)
    if not isinstance(mon, Monitor):
        raise InvalidInputError(f"monitor {kind!r}'s factory returned {type(mon).__name__}")
    return mon
