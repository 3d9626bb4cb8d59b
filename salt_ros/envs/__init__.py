"""Environments behind one interface (:class:`salt_ros.envs.base.Environment`)."""

from __future__ import annotations

from salt_ros.envs.base import Box, Environment, check_batch
from salt_ros.envs.dubins import DubinsCorridor, DubinsParams

__all__ = ["Box", "Environment", "check_batch", "make_env", "env_of_model", "DubinsCorridor"]


def make_env(cfg: dict | str) -> Environment:
    """Build an environment from its config section (``{"name": "dubins", ...params}``).

    The tabletop takes ``joints`` (``none``, ``angles``, ``angles_velocities``): a state that
    adds the arm's joints (:class:`salt_ros.envs.tabletop_spec.TabletopTask`).
    """
    if isinstance(cfg, str):
        cfg = {"name": cfg}
    cfg = dict(cfg)
    name = cfg.pop("name", None)
    if name == "dubins":
        return DubinsCorridor(DubinsParams(**cfg))
    if name == "robosuite":
        from salt_ros.envs.tabletop_spec import TabletopTask

        joints = cfg.pop("joints", "none")
        if cfg:
            raise ValueError(f"the robosuite tabletop takes only 'joints', got {sorted(cfg)}")
        return TabletopTask(joints=joints)
    raise ValueError(f"unknown environment {name!r}; known: ['dubins', 'robosuite']")


def env_of_model(entry: dict, folder_env: dict) -> Environment:
    """The environment a model was trained on: its manifest entry's, else its folder's."""
    desc = entry.get("env") or folder_env
    cfg = {"name": desc["name"]}
    if desc.get("joints"):
        cfg["joints"] = desc["joints"]
    elif desc["name"] == "dubins":
        from salt_ros.envs.dubins import DubinsParams

        known = set(DubinsParams.__dataclass_fields__)
        cfg.update({k: v for k, v in desc.items() if k in known})
    return make_env(cfg)
