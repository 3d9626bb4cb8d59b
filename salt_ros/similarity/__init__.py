"""Similarity measures d(E(g), E(g_h); intent) behind one interface, and their data.

``make_measure(name, catalog, ...)`` builds one by the name that params and the goal filter use:

- ``euclidean``: L2 between object positions (when given) or catalog feature vectors.
- ``cosine``: sentence-embedding cosine of the descriptions with the intent (CosineSim).
- ``llm``: an OpenAI-compatible chat model ranks the candidates (LLM fuzzy matching).
- ``sirl``: L2 between embeddings of a learned intent-conditioned encoder (SIRL).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from salt_ros.similarity.base import (
    SimilarityConfigError,
    SimilarityMeasure,
    SimilarityUnavailableError,
)
from salt_ros.similarity.catalog import CatalogError, ObjectCatalog

MEASURES = ("euclidean", "cosine", "llm", "sirl")

__all__ = [
    "MEASURES",
    "CatalogError",
    "ObjectCatalog",
    "SimilarityConfigError",
    "SimilarityMeasure",
    "SimilarityUnavailableError",
    "make_measure",
]


def make_measure(
    name: str,
    catalog: ObjectCatalog,
    *,
    positions: Callable[[str], Sequence[float]] | None = None,
    cosine_model_path: str | Path | None = None,
    sirl_model: str | Path | None = None,
    llm: dict | None = None,
) -> SimilarityMeasure:
    """Build the named measure; SimilarityConfigError says why one cannot be built."""
    if name == "euclidean":
        from salt_ros.similarity.euclidean import EuclideanSimilarity

        if positions is not None:
            return EuclideanSimilarity.of_positions(positions)
        return EuclideanSimilarity.of_features(catalog)
    if name == "cosine":
        from salt_ros.similarity.cosine import CosineSimilarity

        return CosineSimilarity(catalog, cosine_model_path)
    if name == "sirl":
        from salt_ros.similarity.sirl import SirlSimilarity

        return SirlSimilarity.from_file(catalog, sirl_model)
    if name == "llm":
        from salt_ros.similarity.llm import LLMSimilarity

        try:
            return LLMSimilarity(catalog, **(llm or {}))
        except TypeError as exc:  # an unknown option name
            raise SimilarityConfigError(f"bad llm options {sorted(llm or {})}: {exc}") from exc
    raise SimilarityConfigError(
        f"unknown similarity measure {name!r}; choose one of {', '.join(MEASURES)}"
    )


def measure_for_env(
    env, name: str, catalog_path: str | Path | None = None, **options
) -> SimilarityMeasure | None:
    """The named measure over an environment's objects, checked against the catalog (or None).

    Continuous-goal environments (no objects) choose alternatives by Euclidean distance
    between goal positions inside the goal search, so only ``euclidean`` fits them. For
    object goals every object of the environment must be in the catalog, and ``euclidean``
    measures between the objects' positions.
    """
    if name not in MEASURES:
        raise SimilarityConfigError(
            f"unknown similarity measure {name!r}; choose one of {', '.join(MEASURES)}"
        )
    ids = list(env.object_ids())
    if not ids:
        if name != "euclidean":
            raise SimilarityConfigError(
                f"environment {env.name!r} has continuous goals only, compared by Euclidean "
                f"distance; {name!r} needs object goals (use euclidean)"
            )
        return None  # the continuous search measures Euclidean distance itself
    try:
        catalog = ObjectCatalog.load(catalog_path)
    except CatalogError as exc:
        raise SimilarityConfigError(str(exc)) from exc
    missing = [i for i in ids if i not in catalog.objects]
    if missing:
        raise SimilarityConfigError(
            f"objects {missing} of environment {env.name!r} are not in the catalog {catalog.path}"
        )

    def position(object_id: str) -> list[float]:
        return [float(v) for v in env.position_of_goal(env.goal_from_object(object_id))]

    return make_measure(name, catalog, positions=position, **options)
