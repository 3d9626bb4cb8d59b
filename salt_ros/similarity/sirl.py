"""The SIRL measure: L2 distance between intent-conditioned embeddings of object features.

The encoder is trained offline by ``salt_train_sirl`` (:mod:`salt_ros.learning.sirl`) and
loaded here through the model store, which checks its sha256 and that it was trained for the
catalog's features and intents.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import ModelError, load_model, shipped_model_dir
from salt_ros.similarity.base import SimilarityConfigError, SimilarityMeasure
from salt_ros.similarity.catalog import ObjectCatalog

KIND = "sirl_encoder"


def catalog_description(catalog: ObjectCatalog) -> dict:
    """What an encoder was trained for: a loaded one must see the same features and intents."""
    return {
        "features": catalog.feature_names,
        "intents": catalog.intent_texts,
    }


def one_hot(catalog: ObjectCatalog, intent: str, rows: int = 1) -> torch.Tensor:
    """One-hot [rows, k] of an intent in the catalog's order (InvalidInputError if unknown)."""
    k = catalog.intent_texts.index(catalog.intent(intent).text)
    out = torch.zeros(rows, len(catalog.intents))
    out[:, k] = 1.0
    return out


def sirl_filename(seed: int) -> str:
    """File name of the encoder trained with ``seed`` (seed 0 is the one the filter uses)."""
    return "sirl.pt" if seed == 0 else f"sirl_seed{seed}.pt"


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
