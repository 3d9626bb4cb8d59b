"""Environments behind one interface (:class:`salt_ros.envs.base.Environment`)."""

from __future__ import annotations

from salt_ros.envs.base import Box, Environment, check_batch
from salt_ros.envs.dubins import DubinsCorridor, DubinsParams

__all__ = ["Box", "Environment", "check_batch", "make_env", "DubinsCorridor"]


def make_env(cfg: dict | str) -> Environment:
    """Build an environment from its config section (``{"name": "dubins", ...params}``)."""
    if isinstance(cfg, str):
        cfg = {"name": cfg}
    cfg = dict(cfg)
    name = cfg.pop("name", None)
    if name == "dubins":
        return DubinsCorridor(DubinsParams(**cfg))
    if name == "robosuite":
        from salt_ros.envs.tabletop_spec import TabletopTask

        if cfg:
            raise ValueError(f"the robosuite tabletop takes no parameters, got {sorted(cfg)}")
        return TabletopTask()
    raise ValueError(f"unknown environment {name!r}; known: ['dubins', 'robosuite']")
