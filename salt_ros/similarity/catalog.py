"""The object catalog: ids, descriptions, feature vectors, intents and simulated humans.

One YAML file (by default the shipped ``salt_ros/data/kitchen.yaml``) holds the objects that
discrete goals name, the documented feature dimensions, and per intent the ground-truth
feature weights of a simulated human. Every measure and the experiment read it through here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch
import yaml

from salt_ros.core.errors import InvalidInputError

DEFAULT_CATALOG = Path(__file__).resolve().parent.parent / "data" / "kitchen.yaml"


class CatalogError(ValueError):
    """The catalog file is missing or malformed."""


@dataclass(frozen=True)
class Feature:
    """One documented feature dimension."""

    name: str
    doc: str


@dataclass(frozen=True)
class KitchenObject:
    """An object a discrete goal can name."""

    id: str
    description: str
    features: tuple[float, ...]


@dataclass(frozen=True)
class Intent:
    """An intent and its simulated human's feature weights."""

    text: str
    weights: tuple[float, ...]  # one per feature, >= 0
    initial_goals: tuple[str, ...]


class SimulatedHuman:
    """Ranks objects by a weighted Euclidean distance over the catalog's features."""

    def __init__(self, catalog: ObjectCatalog, intent: str):
        self.catalog = catalog
        self.intent = catalog.intent(intent)
        self.weights = torch.tensor(self.intent.weights, dtype=torch.float64)

    def distances(self, candidates: list[str], requested: str) -> torch.Tensor:
        """Ground-truth d(candidate, requested) [M], float64."""
        x = self.catalog.feature_matrix(candidates).double()
        y = self.catalog.feature_matrix([requested]).double()
        return ((x - y) ** 2 * self.weights).sum(-1).sqrt()

    def ranking(self, candidates: list[str], requested: str) -> list[str]:
        """Candidates from most to least similar to ``requested``."""
        from salt_ros.similarity.base import rank_by

        return rank_by(self.distances(candidates, requested), candidates)

    def most_similar_pair(self, triplet: tuple[str, str, str]) -> tuple[str, str, str]:
        """The human's triplet answer: (g, g+, g-), g and g+ being the two most alike."""
        a, b, c = triplet
        pairs = [((a, b), c), ((a, c), b), ((b, c), a)]
        dist = [float(self.distances([p[0]], p[1])[0]) for p, _ in pairs]
        (g, g_pos), g_neg = pairs[min(range(3), key=dist.__getitem__)]
        return g, g_pos, g_neg


class ObjectCatalog:
    """Objects, features and intents loaded from one YAML file."""

    def __init__(self, features, objects, intents, experiment_intents, other_weight, path):
        self.features: tuple[Feature, ...] = tuple(features)
        self.objects: dict[str, KitchenObject] = {o.id: o for o in objects}
        self.intents: dict[str, Intent] = {i.text: i for i in intents}
        self.experiment_intents: tuple[str, ...] = tuple(experiment_intents)
        self.other_weight = other_weight
        self.path = path
        self._matrix = torch.tensor([o.features for o in objects], dtype=torch.float32)
        self._row = {o.id: k for k, o in enumerate(objects)}

    @classmethod
    def load(cls, path: str | Path | None = None) -> ObjectCatalog:
        """Read and validate a catalog; CatalogError says what is wrong."""
        path = Path(path) if path else DEFAULT_CATALOG
        try:
            raw = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise CatalogError(f"cannot read the object catalog {path}: {exc}") from exc
        try:
            return cls._parse(raw, path)
        except (KeyError, TypeError, ValueError) as exc:
            raise CatalogError(f"object catalog {path} is malformed: {exc}") from exc

    @classmethod
    def _parse(cls, raw: dict, path: Path) -> ObjectCatalog:
        features = [Feature(str(f["name"]), str(f["doc"])) for f in raw["features"]]
        names = [f.name for f in features]
        if len(set(names)) != len(names):
            raise ValueError("duplicate feature names")
        objects = []
        for o in raw["objects"]:
            vec = tuple(float(v) for v in o["features"])
            if len(vec) != len(features):
                raise ValueError(f"{o['id']}: {len(vec)} features, expected {len(features)}")
            if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in vec):
                raise ValueError(f"{o['id']}: features must be finite and in [0, 1]")
            objects.append(KitchenObject(str(o["id"]), str(o["description"]), vec))
        ids = [o.id for o in objects]
        if len(set(ids)) != len(ids):
            raise ValueError("duplicate object ids")
        other = float(raw.get("other_weight", 0.0))
        intents = []
        for i in raw["intents"]:
            unknown = set(i["weights"]) - set(names)
            if unknown:
                raise ValueError(f"intent {i['text']!r} weighs unknown features {sorted(unknown)}")
            w = tuple(float(i["weights"].get(n, other)) for n in names)
            if not all(math.isfinite(v) and v >= 0 for v in w):
                raise ValueError(f"intent {i['text']!r}: weights must be finite and >= 0")
            goals = tuple(str(g) for g in i.get("initial_goals") or [])
            missing = set(goals) - set(ids)
            if missing:
                raise ValueError(f"intent {i['text']!r}: unknown initial goals {sorted(missing)}")
            intents.append(Intent(str(i["text"]), w, goals))
        texts = [i.text for i in intents]
        exp = [str(t) for t in raw.get("experiment_intents", [])]
        if set(exp) - set(texts):
            raise ValueError(f"experiment intents not defined: {sorted(set(exp) - set(texts))}")
        return cls(features, objects, intents, exp, other, path)

    # ------------------------------------------------------------------ lookups
    @property
    def ids(self) -> list[str]:
        """Object ids in file order."""
        return list(self.objects)

    @property
    def feature_names(self) -> list[str]:
        """Feature names in vector order."""
        return [f.name for f in self.features]

    @property
    def intent_texts(self) -> list[str]:
        """Intent texts in file order (the order SIRL's one-hot input uses)."""
        return list(self.intents)

    def check_objects(self, ids) -> None:
        """InvalidInputError naming the first id that is not in the catalog."""
        for i in ids:
            if i not in self.objects:
                raise InvalidInputError(
                    f"unknown object {i!r}; the catalog has {', '.join(self.objects)}"
                )

    def description(self, object_id: str) -> str:
        """The natural-language description of an object."""
        self.check_objects([object_id])
        return self.objects[object_id].description

    def feature_matrix(self, ids) -> torch.Tensor:
        """Feature vectors [M, m] of the given objects, float32."""
        ids = list(ids)
        self.check_objects(ids)
        return self._matrix[[self._row[i] for i in ids]]

    def intent(self, text: str) -> Intent:
        """The intent with this text; InvalidInputError listing the known ones otherwise."""
        key = normalise_intent(text)
        for t, i in self.intents.items():
            if normalise_intent(t) == key:
                return i
        raise InvalidInputError(
            f"unknown intent {text!r}; known intents: {', '.join(repr(t) for t in self.intents)}"
        )

    def human(self, intent: str) -> SimulatedHuman:
        """The simulated human for an intent."""
        return SimulatedHuman(self, intent)


def normalise_intent(text: str) -> str:
    """Case and whitespace do not change an intent."""
    return " ".join(str(text).lower().split())
