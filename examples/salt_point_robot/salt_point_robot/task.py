"""The task, as salt_ros finds it (entry point ``salt_ros.tasks``: ``point``)."""

from __future__ import annotations

from pathlib import Path

from salt_ros.envs.simulators import VectorSimulator
from salt_ros.rollouts.kinds import BATCHED
from salt_ros.tasks import Task

PARAMS = Path(__file__).resolve().parent / "params"

TASK = Task(
    name="point",
    env_name="point2d",
    goals="continuous",
    table1="dense_grid",  # salt_ros's protocol, on this environment's evaluation_grid
    rollouts=BATCHED,
    stages=(
        ("expert", "salt_point_robot.expert"),
        ("bc", "salt_ros.learning.bc"),
        ("value_rollout", "salt_ros.learning.value"),
    ),
    simulator=lambda env, init, seed, distribution: VectorSimulator(env, init),
    session_rtf=4.0,
    ensemble_epsilon=0.1,
    # Where a trained model lives is the user's choice: the offline config's paths.models
    # (the graph config names the same folder); nothing is shipped with the example.
    models=Path("artifacts/point/models"),
    params=PARAMS,
)
