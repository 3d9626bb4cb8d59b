"""The simulated annotator panel of Fig. 6: which alternative goals each annotator accepts.

The paper's 20 annotators' answers are not public, so the panel is simulated from the object
catalog (``salt_ros/data/kitchen.yaml``). Annotator ``a`` (a = 0 .. count - 1) is drawn from
``numpy.random.default_rng([seed, a])`` and, per intent, from
``default_rng([seed, a, crc32(intent)])`` (so an intent's draws do not depend on which other
intents are listed):

- weights: the intent's simulated-human weights, each feature's multiplied by
  ``exp(weight_sigma * z)``, z ~ N(0, 1) (the annotator cares a bit more or less about each
  feature); the annotator's distance is the weighted Euclidean distance over the catalog
  features, d_a(x, y) = sqrt(sum_k w_k (x_k - y_k)^2), as for the catalog's simulated humans.
- tolerance rho_a = tolerance_median * exp(tolerance_sigma * z): an alternative g for the
  requested goal g_h must be at most rho_a times as far from g_h as a typical kitchen object,
  d_a(g, g_h) <= rho_a * median over the catalog's other objects o of d_a(o, g_h).
- selectivity kappa_a = 1 + selectivity_median * exp(selectivity_sigma * z): an alternative
  more than kappa_a times as far as the closest alternative on the table is rejected too (the
  annotator sees which other objects stand there).

An annotator accepts an alternative when both tests pass; a strict annotator (small rho_a)
accepts neither alternative when both are farther than the typical object. The answers (per
annotator, intent, requested goal and alternative: yes or no) are shipped as
``salt_ros/data/fig6_panel.yaml``, written by
``python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml --make-panel``.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from salt_ros.similarity.catalog import ObjectCatalog

DEFAULT_PANEL = Path(__file__).resolve().parent.parent / "data" / "fig6_panel.yaml"


class PanelError(ValueError):
    """The panel file is missing, malformed or does not cover the study."""


@dataclass(frozen=True)
class PanelConfig:
    """Settings of the panel generator (the ``fig6.annotators`` section of the config)."""

    count: int = 20
    seed: int = 0
    weight_sigma: float = 0.3
    tolerance_median: float = 1.2
    tolerance_sigma: float = 0.25
    selectivity_median: float = 0.5
    selectivity_sigma: float = 0.5

    def __post_init__(self):
        if self.count < 1:
            raise ValueError(f"a panel needs at least one annotator, got {self.count}")
        spreads = (self.weight_sigma, self.tolerance_sigma, self.selectivity_sigma)
        if not all(s >= 0 for s in spreads) or not self.tolerance_median > 0:
            raise ValueError("sigmas must be >= 0 and tolerance_median > 0")
        if not self.selectivity_median >= 0:
            raise ValueError("selectivity_median must be >= 0")


def accepts(d_alt: float, typical: float, closest_alt: float, rho: float, kappa: float) -> bool:
    """The acceptance rule: near enough for the intent, and not much worse than the best one.

    ``d_alt`` is the annotator's distance from the requested goal to the alternative,
    ``typical`` the median distance to the catalog's other objects, ``closest_alt`` the
    distance to the closest alternative on the table.
    """
    return d_alt <= rho * typical and d_alt <= kappa * closest_alt


@dataclass
class Annotator:
    """One simulated annotator: its draws and its answers."""

    name: str
    tolerance: float  # rho_a
    selectivity: float  # kappa_a
    # intent -> requested goal -> alternative -> accepted
    answers: dict[str, dict[str, dict[str, bool]]]


@dataclass
class Panel:
    """Every annotator's answers, for the intents and table objects of one study."""

    objects: list[str]
    intents: list[str]
    annotators: list[Annotator]
    generator: dict

    def accepts(self, annotator: int, intent: str, requested: str, alternative: str) -> bool:
        """Whether annotator ``annotator`` (an index) accepts ``alternative`` for the request."""
        return self.annotators[annotator].answers[intent][requested][alternative]

    def acceptance(self, intent: str, requested: str) -> dict[str, np.ndarray]:
        """Per alternative, a bool per annotator (True: accepted)."""
        alts = [o for o in self.objects if o != requested]
        return {
            g: np.array([a.answers[intent][requested][g] for a in self.annotators]) for g in alts
        }

    def accept_neither(self, intent: str, requested: str) -> list[str]:
        """Names of the annotators who accept no alternative to ``requested``."""
        return [
            a.name
            for a in self.annotators
            if not any(a.answers[intent][requested][g] for g in self.objects if g != requested)
        ]

    def check_covers(self, intents: list[str], objects: list[str]) -> None:
        """PanelError unless every annotator answers every request of the study."""
        missing = [i for i in intents if i not in self.intents] + [
            o for o in objects if o not in self.objects
        ]
        if missing:
            raise PanelError(f"the panel has no answers for {missing}")

    # ------------------------------------------------------------------ file
    def to_yaml(self) -> str:
        """The panel file's text: a header, the generator's settings, then the answer table."""
        lines = [
            "# Fig. 6: answers of the simulated annotator panel (salt_ros.evaluation.annotators).",
            "# Written by: python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml"
            " --make-panel",
            "# Do not edit by hand: test/test_fig6.py checks it against a fresh generation.",
            "# answers: annotator -> intent -> requested goal -> {alternative: accepted}.",
            yaml.safe_dump({"generator": self.generator}, sort_keys=False, width=99).strip(),
            yaml.safe_dump(
                {"objects": self.objects, "intents": self.intents},
                sort_keys=False,
                default_flow_style=None,
                width=99,
            ).strip(),
            "annotators:",
        ]
        for a in self.annotators:
            lines += [
                f"  - name: {a.name}",
                f"    tolerance: {a.tolerance:.6f}",
                f"    selectivity: {a.selectivity:.6f}",
                "    answers:",
            ]
            for intent in self.intents:
                lines.append(f"      {yaml.safe_dump(intent).splitlines()[0]}:")
                for req in self.objects:
                    ans = ", ".join(
                        f"{g}: {'true' if v else 'false'}"
                        for g, v in a.answers[intent][req].items()
                    )
                    lines.append(f"        {req}: {{{ans}}}")
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> Path:
        """Write the panel file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_yaml())
        return path

    @classmethod
    def load(cls, path: str | Path | None = None) -> Panel:
        """Read and check a panel file (default: the shipped one); PanelError if unusable."""
        path = Path(path) if path else DEFAULT_PANEL
        try:
            raw = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise PanelError(f"cannot read the panel file {path}: {exc}") from exc
        try:
            objects = [str(o) for o in raw["objects"]]
            intents = [str(i) for i in raw["intents"]]
            annotators = []
            for a in raw["annotators"]:
                answers = {}
                for intent in intents:
                    answers[intent] = {}
                    for req in objects:
                        row = a["answers"][intent][req]
                        want = {g for g in objects if g != req}
                        if set(row) != want or not all(isinstance(v, bool) for v in row.values()):
                            raise ValueError(
                                f"{a['name']}, {intent!r}, {req}: needs a yes/no (true/false) "
                                f"for exactly {sorted(want)}, got {row}"
                            )
                        answers[intent][req] = {g: bool(row[g]) for g in objects if g in want}
                annotators.append(
                    Annotator(
                        str(a["name"]), float(a["tolerance"]), float(a["selectivity"]), answers
                    )
                )
        except (KeyError, TypeError, ValueError) as exc:
            raise PanelError(f"panel file {path} is malformed: {exc}") from exc
        if not annotators:
            raise PanelError(f"panel file {path} has no annotators")
        return cls(objects, intents, annotators, dict(raw.get("generator") or {}))


def intent_seed(intent: str) -> int:
    """A stable number for an intent's text (the same in every process and Python version)."""
    return zlib.crc32(intent.encode("utf-8"))


def annotator_weights(catalog: ObjectCatalog, intent: str, config: PanelConfig, a: int):
    """Annotator ``a``'s feature weights for ``intent`` [m], float64."""
    base = np.array(catalog.intent(intent).weights, dtype=np.float64)
    rng = np.random.default_rng([config.seed, a, intent_seed(catalog.intent(intent).text)])
    return base * np.exp(config.weight_sigma * rng.standard_normal(base.shape[0]))


def make_panel(
    catalog: ObjectCatalog, intents: list[str], objects: list[str], config: PanelConfig
) -> Panel:
    """Draw the panel (deterministic in ``config``; see the module docstring for the model)."""
    catalog.check_objects(objects)
    intents = [catalog.intent(i).text for i in intents]  # the catalog's spelling
    feats = catalog.feature_matrix(catalog.ids).double().numpy()
    row = {o: k for k, o in enumerate(catalog.ids)}
    annotators = []
    for a in range(config.count):
        rng = np.random.default_rng([config.seed, a])
        z_tol, z_sel = rng.standard_normal(2)
        rho = config.tolerance_median * math.exp(config.tolerance_sigma * z_tol)
        kappa = 1.0 + config.selectivity_median * math.exp(config.selectivity_sigma * z_sel)
        answers: dict[str, dict[str, dict[str, bool]]] = {}
        for intent in intents:
            w = annotator_weights(catalog, intent, config, a)
            answers[intent] = {}
            for req in objects:
                d = np.sqrt((((feats - feats[row[req]]) ** 2) * w).sum(axis=1))
                typical = float(np.median(np.delete(d, row[req])))
                alts = [g for g in objects if g != req]
                closest = min(float(d[row[g]]) for g in alts)
                answers[intent][req] = {
                    g: bool(accepts(float(d[row[g]]), typical, closest, rho, kappa)) for g in alts
                }
        annotators.append(Annotator(f"a{a + 1:02d}", rho, kappa, answers))
    generator = {
        "module": "salt_ros.evaluation.annotators",
        "catalog": catalog.path.name,
        **asdict(config),
    }
    return Panel(list(objects), intents, annotators, generator)
