"""Environments behind one interface (:class:`salt_ros.envs.base.Environment`), by name.

Environments are plugins: a factory registered under the entry-point group ``salt_ros.envs``
(``name = module:factory``) is found by :func:`make_env` like the two built-in ones, which this
package registers the same way (``setup.py``). A factory is called as ``factory(cfg)`` with a
config section's keys (strict: an unknown key is an error) or as ``factory(cfg, strict=False)``
with a manifest's ``describe()`` record (it keeps the keys it knows).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import EntryPoint

from salt_ros.core import plugins
from salt_ros.core.plugins import cached, loaded, scan
from salt_ros.envs.base import Box, Environment, check_batch
from salt_ros.envs.dubins import DubinsCorridor, DubinsParams

__all__ = [
    "Box",
    "Environment",
    "check_batch",
    "make_env",
    "env_of_model",
    "env_factories",
    "DubinsCorridor",
]

#: The entry-point group environments register under.
ENTRY_POINTS = "salt_ros.envs"


def dubins(cfg: dict, strict: bool = True) -> Environment:
    """The Dubins corridor from its parameters (``DubinsParams``)."""
    if not strict:
        known = set(DubinsParams.__dataclass_fields__)
        cfg = {k: v for k, v in cfg.items() if k in known}
    return DubinsCorridor(DubinsParams(**cfg))


def tabletop(cfg: dict, strict: bool = True) -> Environment:
    """The robosuite tabletop; it takes ``joints`` (``none``, ``angles``, ``angles_velocities``).

    A state that adds the arm's joints (:class:`salt_ros.envs.tabletop_spec.TabletopTask`).
    """
    from salt_ros.envs.tabletop_spec import TabletopTask

    extra = sorted(set(cfg) - {"joints"})
    if strict and extra:
        raise ValueError(f"the robosuite tabletop takes only 'joints', got {extra}")
    return TabletopTask(joints=cfg.get("joints") or "none")


#: The built-in factories, also registered as entry points; kept here so that a source
#: checkout that was never installed (no entry points) still has them.
BUILT_IN: dict[str, Callable[..., Environment]] = {"dubins": dubins, "robosuite": tabletop}


@cached
def env_factories() -> dict[str, Callable[..., Environment] | EntryPoint]:
    """Every registered environment's factory by name (plugins load when first used).

    ValueError if two distributions register the same name. :func:`refresh` forgets the scan
    (after installing a plugin into a running interpreter).
    """
    return scan(
        ENTRY_POINTS, BUILT_IN, lambda n: f"{__name__}:{BUILT_IN[n].__name__}", "environment"
    )


def refresh() -> None:
    """Scan the entry points again at the next lookup (every registry's: core.plugins)."""
    plugins.refresh()


def _factory(name) -> Callable[..., Environment]:
    known = env_factories()
    if name not in known:
        raise ValueError(f"unknown environment {name!r}; known: {sorted(known)}")
    return loaded(known[name])


def make_env(cfg: dict | str) -> Environment:
    """Build an environment from its config section (``{"name": "dubins", ...params}``)."""
    if isinstance(cfg, str):
        cfg = {"name": cfg}
    cfg = dict(cfg)
    return _factory(cfg.pop("name", None))(cfg)


def env_of_model(entry: dict, folder_env: dict) -> Environment:
    """The environment a model was trained on: its manifest entry's, else its folder's."""
    desc = dict(entry.get("env") or folder_env)
    return _factory(desc.pop("name"))(desc, strict=False)
