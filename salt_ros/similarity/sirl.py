"""The SIRL measure: L2 distance between intent-conditioned embeddings of object features.

The encoder is trained offline by ``salt_train_sirl`` (:mod:`salt_ros.learning.sirl`) and
loaded here through the model store, which checks its sha256 and that it was trained for the
catalog's features and intents.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from salt_ros.envs.base import InvalidInputError
from salt_ros.learning.sirl import KIND, catalog_description, one_hot, sirl_filename
from salt_ros.model_store import ModelError, load_model, shipped_model_dir
from salt_ros.similarity.base import SimilarityConfigError, SimilarityMeasure
from salt_ros.similarity.catalog import ObjectCatalog


class SirlSimilarity(SimilarityMeasure):
    """d = |E(Phi(g); intent) - E(Phi(g_h); intent)|_2 with a trained encoder E."""

    name = "sirl"
    uses_intent = True

    def __init__(
        self, catalog: ObjectCatalog, encoder: torch.nn.Module, entry: dict | None = None
    ):
        self.catalog = catalog
        self.encoder = encoder
        self.entry = entry or {}

    @classmethod
    def from_file(cls, catalog: ObjectCatalog, model_file: str | Path | None = None):
        """Load an encoder (default: shipped ``sirl.pt``); SimilarityConfigError if unusable."""
        path = Path(model_file) if model_file else shipped_model_dir("kitchen") / sirl_filename(0)
        try:
            enc, entry = load_model(
                path.parent, path.name, kind=KIND, env_description=catalog_description(catalog)
            )
        except ModelError as exc:
            raise SimilarityConfigError(f"cannot load the SIRL encoder: {exc}") from exc
        return cls(catalog, enc, entry)

    def check(self, requested: str, intent: str) -> None:
        """SIRL is conditioned on one of the intents it was trained for: InvalidInputError else."""
        self.catalog.check_objects([requested])
        if not str(intent).strip():
            raise InvalidInputError(
                "the sirl measure needs an intent; known intents: "
                + ", ".join(repr(t) for t in self.catalog.intent_texts)
            )
        self.catalog.intent(intent)

    def distances(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """Embedding distances [M]; InvalidInputError for an unknown object or intent."""
        ids = [*candidates, requested]
        x = self.catalog.feature_matrix(ids)  # checks the ids
        self.check(requested, intent)
        it = one_hot(self.catalog, intent, len(ids))
        with torch.no_grad():
            e = self.encoder(x, it)
        return (e[:-1] - e[-1:]).norm(dim=-1).float()
