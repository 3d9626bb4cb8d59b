"""Euclidean distance between goal vectors: positions for the robot, features for objects.

``euclidean`` is the one definition; the continuous goal search uses it on goal tensors.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from salt_ros.similarity.base import SimilarityMeasure
from salt_ros.similarity.catalog import ObjectCatalog


def euclidean(candidates: torch.Tensor, requested: torch.Tensor) -> torch.Tensor:
    """L2 distance of each candidate vector [M, d] to the requested one [d] (or [1, d])."""
    return (candidates - requested.reshape(1, -1)).norm(dim=1)


class EuclideanSimilarity(SimilarityMeasure):
    """d = |v(g) - v(g_h)|_2 for a vector v of each named goal; the intent is not used."""

    name = "euclidean"

    def __init__(self, vectors: Callable[[Sequence[str]], torch.Tensor], space: str):
        self.vectors = vectors
        self.space = space  # what the vectors are, for reports and errors

    @classmethod
    def of_features(cls, catalog: ObjectCatalog) -> EuclideanSimilarity:
        """Over the catalog's raw feature vectors, every dimension weighted the same."""
        return cls(catalog.feature_matrix, "catalog features")

    @classmethod
    def of_positions(cls, positions: Callable[[str], Sequence[float]]) -> EuclideanSimilarity:
        """Over object positions (metres), for example where the objects stand on a table."""

        def vectors(ids: Sequence[str]) -> torch.Tensor:
            return torch.tensor([list(positions(i)) for i in ids], dtype=torch.float32)

        return cls(vectors, "object positions")

    def distances(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """L2 distances [M] of the candidates' vectors to the requested goal's vector."""
        return euclidean(self.vectors(list(candidates)), self.vectors([requested])).float()
