"""Entry-point registries: built-in entries first, then every installed distribution's.

Tasks (``salt_ros.tasks``), environments (``salt_ros.envs``) and monitors
(``salt_ros.monitors``) are found the same way: this package registers its own entries as
entry points too (``setup.py``), and keeps them in a dict so that a source checkout that was
never installed still has them. A name registered twice is an error that names both places.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points

_CACHES: list = []


def cached(scanner: Callable) -> Callable:
    """``functools.cache`` for a registry's scan, forgotten by :func:`refresh` with the rest."""
    out = functools.cache(scanner)
    _CACHES.append(out)
    return out


def refresh() -> None:
    """Scan every registry's entry points again at its next lookup.

    All of them at once (tasks, environments, monitors): a distribution installed into a
    running interpreter may bring all three.
    """
    for cache in _CACHES:
        cache.cache_clear()


def scan(
    group: str,
    built_in: dict[str, object],
    own: Callable[[str], str],
    what: str,
) -> dict[str, object]:
    """The entries of ``group`` by name: the built-in objects, then the others' entry points.

    ``own(name)`` is the ``module:attribute`` under which this package registers its built-in
    ``name`` (skipped: the dict has it already). Entry points are returned unloaded.
    ValueError if two registrations share a name.
    """
    out: dict[str, object] = dict(built_in)
    for ep in entry_points(group=group):
        if ep.name in built_in and ep.value == own(ep.name):
            continue  # this package's own registration of a built-in
        if ep.name in out:
            where = out[ep.name].value if isinstance(out[ep.name], EntryPoint) else "built in"
            raise ValueError(
                f"{what} {ep.name!r} is registered twice ({ep.value} and {where}): rename one"
            )
        out[ep.name] = ep
    return out


def loaded(entry: object) -> object:
    """An entry as its object: an entry point loaded, a built-in one as it is."""
    return entry.load() if isinstance(entry, EntryPoint) else entry
