"""The interface every similarity measure implements, and its errors.

A measure answers d(E(g), E(g_h); intent) for candidate goals g against the requested goal g_h:
a float tensor [M], lower meaning more similar. The goal filter minimises it over safe goals.

Errors keep their meaning all the way to the decision a person sees:

- ``InvalidInputError`` (unknown object, unknown intent): the request is INVALID.
- ``SimilarityUnavailableError`` (an LLM endpoint that does not answer): UNAVAILABLE.
- ``SimilarityConfigError`` (unknown measure name, missing model file, no endpoint
  configured): raised when the measure is built, so a node refuses to start.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch


class SimilarityConfigError(ValueError):
    """A measure cannot be built from its configuration."""


class SimilarityUnavailableError(RuntimeError):
    """A measure that is configured cannot answer right now (for example a remote service)."""


class SimilarityMeasure(ABC):
    """d(E(g), E(g_h); intent) over named goals."""

    #: Name by which params and the filter select the measure.
    name: str = ""
    #: Whether the measure reads the intent (a person's free text) at all.
    uses_intent: bool = False

    @abstractmethod
    def distances(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """Distances [M] (float32, finite; lower is more similar) to ``requested``."""

    def __call__(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """Same as :meth:`distances`, so a measure is the filter's ``similarity`` callable."""
        return self.distances(candidates, requested, intent)

    def ranking(self, candidates: Sequence[str], requested: str, intent: str) -> list[str]:
        """Candidates from most to least similar (ties keep the candidates' order)."""
        candidates = list(candidates)
        d = self.distances(candidates, requested, intent)
        return [candidates[i] for i in torch.argsort(d, stable=True).tolist()]
