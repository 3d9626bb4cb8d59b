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


def rank_by(distances: torch.Tensor, items: Sequence[str]) -> list[str]:
    """Items from lowest to highest distance (ties keep the items' order)."""
    return [items[i] for i in torch.argsort(torch.as_tensor(distances), stable=True).tolist()]


class SimilarityMeasure(ABC):
    """d(E(g), E(g_h); intent) over named goals.

    ``notes`` holds what the last :meth:`distances` call had to guess or drop (for example
    items an LLM left out of its ranking); the goal filter puts them in its decision's reason.
    """

    #: Name by which params and the filter select the measure.
    name: str = ""
    #: Whether the measure reads the intent (a person's free text) at all.
    uses_intent: bool = False
    notes: tuple[str, ...] = ()  # set per call by measures that can guess

    def check(self, requested: str, intent: str) -> None:
        """Cheap validation of a request (InvalidInputError), done before any expensive work.

        The default accepts any intent text; measures that need a known intent override it.
        """
        return None

    @abstractmethod
    def distances(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """Distances [M] (float32, finite; lower is more similar) to ``requested``."""

    def __call__(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """Same as :meth:`distances`, so a measure is the filter's ``similarity`` callable."""
        return self.distances(candidates, requested, intent)

    def ranking(self, candidates: Sequence[str], requested: str, intent: str) -> list[str]:
        """Candidates from most to least similar (ties keep the candidates' order)."""
        candidates = list(candidates)
        return rank_by(self.distances(candidates, requested, intent), candidates)
