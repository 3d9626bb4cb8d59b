"""The simulated annotator panels of Fig. 6: which alternative goals each annotator accepts.

The paper's 20 annotators' answers are not public, so both panels here are simulated: they
are models, not people. There are two kinds, each written to its own answers file by
``python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml --make-panel``.

**Teacher panel** (``salt_ros/data/fig6_panel.yaml``; an upper bound: SIRL was trained on
this model). It is drawn from the object catalog (``salt_ros/data/kitchen.yaml``), that is,
from the same simulated-human distance whose triplet answers SIRL learned from (same 22
features, same per-intent weights, both Fig. 6 intents). Annotator ``a`` (a = 0 .. count - 1)
is drawn from ``numpy.random.default_rng([seed, a])`` and, per intent, from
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
accepts neither alternative when both are farther than the typical object.

**Independent panel** (``salt_ros/data/fig6_panel_independent.yaml``; the headline). It reads
nothing from the catalog (no feature vector, no weight, no simulated-human distance):

- its own attribute table of the table objects (:data:`INDEPENDENT_OBJECTS`), a person's
  reading of their descriptions: colour name, mug or bowl, size class, handle, "holds hot
  soup", "made for soup";
- per intent, hard rules (:data:`INDEPENDENT_INTENTS`: for drinking soup the alternative must
  hold hot soup, for sorting by colour it must have the same colour name), each held by a
  share of the annotators (a per-annotator draw); one who waives a rule pays a cost instead
  (a similar colour, red and brown, costs less);
- additive costs for what else differs (mug or bowl, handle, size steps, not made for soup),
  each scaled per annotator and intent by ``exp(weight_sigma * z)``;
- tolerance tau_a = tolerance_median * exp(tolerance_sigma * z): an alternative is accepted
  when its cost is at most tau_a (an absolute judgement, not relative to other objects);
- answer noise: each answer is flipped with probability ``noise``.

Its draws come from streams tagged with :data:`INDEPENDENT_STREAM`, so it shares no random
number with the teacher panel even with the same seed.
"""

from __future__ import annotations

import copy
import math
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from salt_ros.similarity.catalog import ObjectCatalog, normalise_intent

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
    tolerance: float  # rho_a (teacher) or tau_a (independent)
    selectivity: float | None  # kappa_a (teacher only)
    # intent -> requested goal -> alternative -> accepted
    answers: dict[str, dict[str, dict[str, bool]]]
    extra: dict = field(default_factory=dict)  # other draws (independent: the rules held)


#: Panel kinds and how each relates to SIRL's training data.
PANEL_LABELS = {
    "independent": "independent panel (a model SIRL never learned from)",
    "teacher": "teacher panel (upper bound: SIRL was trained on this model)",
}


@dataclass
class Panel:
    """Every annotator's answers, for the intents and table objects of one study."""

    objects: list[str]
    intents: list[str]
    annotators: list[Annotator]
    generator: dict
    kind: str = "teacher"

    @property
    def label(self) -> str:
        """What the panel is, in words (its relation to SIRL's training data)."""
        return PANEL_LABELS.get(self.kind, self.kind)

    def _intent(self, intent: str) -> str:
        """The panel's spelling of ``intent`` (case and spaces ignored)."""
        for i in self.intents:
            if normalise_intent(i) == normalise_intent(intent):
                return i
        raise PanelError(f"the panel has no answers for the intent {intent!r}")

    def accepts(self, annotator: int, intent: str, requested: str, alternative: str) -> bool:
        """Whether annotator ``annotator`` (an index) accepts ``alternative`` for the request."""
        return self.annotators[annotator].answers[self._intent(intent)][requested][alternative]

    def acceptance(self, intent: str, requested: str) -> dict[str, np.ndarray]:
        """Per alternative, a bool per annotator (True: accepted)."""
        intent = self._intent(intent)
        alts = [o for o in self.objects if o != requested]
        return {
            g: np.array([a.answers[intent][requested][g] for a in self.annotators]) for g in alts
        }

    def accept_neither(self, intent: str, requested: str) -> list[str]:
        """Names of the annotators who accept no alternative to ``requested``."""
        intent = self._intent(intent)
        return [
            a.name
            for a in self.annotators
            if not any(a.answers[intent][requested][g] for g in self.objects if g != requested)
        ]

    def check_covers(self, intents: list[str], objects: list[str]) -> None:
        """PanelError unless every annotator answers every request of the study."""
        known = {normalise_intent(i) for i in self.intents}
        missing = [i for i in intents if normalise_intent(i) not in known] + [
            o for o in objects if o not in self.objects
        ]
        if missing:
            raise PanelError(f"the {self.kind} panel has no answers for {missing}")

    # ------------------------------------------------------------------ file
    def to_yaml(self) -> str:
        """The panel file's text: a header, the generator's settings, then the answer table."""
        lines = [
            "# Fig. 6: answers of a simulated annotator panel (salt_ros.evaluation.annotators):",
            f"# the {self.label}.",
            "# Simulated annotators, not people.",
            "# Written by: python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml"
            " --make-panel",
            "# Do not edit by hand: test/test_fig6.py checks it against a fresh generation.",
            "# answers: annotator -> intent -> requested goal -> {alternative: accepted}.",
            yaml.safe_dump({"kind": self.kind}).strip(),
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
            lines += [f"  - name: {a.name}", f"    tolerance: {a.tolerance:.6f}"]
            if a.selectivity is not None:
                lines.append(f"    selectivity: {a.selectivity:.6f}")
            for key, value in a.extra.items():
                dumped = yaml.safe_dump(
                    {key: value}, sort_keys=False, default_flow_style=None, width=95
                )
                lines += ["    " + line for line in dumped.strip().splitlines()]
            lines.append("    answers:")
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
                sel = a.get("selectivity")
                extra = {k: v for k, v in a.items() if k not in ANNOTATOR_KEYS}
                annotators.append(
                    Annotator(
                        str(a["name"]),
                        float(a["tolerance"]),
                        None if sel is None else float(sel),
                        answers,
                        extra,
                    )
                )
            kind = str(raw.get("kind", "teacher"))
            if kind not in PANEL_LABELS:
                raise ValueError(f"unknown panel kind {kind!r}; one of {sorted(PANEL_LABELS)}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise PanelError(f"panel file {path} is malformed: {exc}") from exc
        if not annotators:
            raise PanelError(f"panel file {path} has no annotators")
        return cls(objects, intents, annotators, dict(raw.get("generator") or {}), kind)


#: Keys of an annotator's entry in a panel file that are not ``Annotator.extra``.
ANNOTATOR_KEYS = ("name", "tolerance", "selectivity", "answers")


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
    return Panel(list(objects), intents, annotators, generator, kind="teacher")


# ------------------------------------------------------------------ the independent panel

#: The independent panel's random stream is tagged, so that it draws nothing the teacher
#: panel draws even with the same seed.
INDEPENDENT_STREAM = zlib.crc32(b"fig6 independent panel")
DEFAULT_INDEPENDENT_PANEL = DEFAULT_PANEL.with_name("fig6_panel_independent.yaml")

#: A person's reading of the three table objects' descriptions ("a glossy red ceramic coffee
#: mug with a handle", "a brown stoneware soup bowl", "a wide red plastic salad bowl"), written
#: for this panel and not taken from the catalog's feature vectors. size: 1 cup (about 0.3 l),
#: 2 a one-person bowl (about 0.6 l), 3 a serving or salad bowl (about 2 l); hot_soup: holds
#: hot soup without softening or burning a hand (ceramic and stoneware yes, thin plastic no);
#: soup_vessel: made to have soup from.
INDEPENDENT_OBJECTS = {
    "red_mug": {
        "colour": "red",
        "kind": "mug",
        "size": 1,
        "handle": True,
        "hot_soup": True,
        "soup_vessel": False,
    },
    "brown_bowl": {
        "colour": "brown",
        "kind": "bowl",
        "size": 2,
        "handle": False,
        "hot_soup": True,
        "soup_vessel": True,
    },
    "red_bowl": {
        "colour": "red",
        "kind": "bowl",
        "size": 3,
        "handle": False,
        "hot_soup": False,
        "soup_vessel": False,
    },
}

#: Per intent: hard rules (each held by a share of the annotators; one who waives it pays
#: ``waived_cost`` instead) and costs. ``differs``: the alternative's value is not the
#: request's; ``steps``: per step of difference; ``lacks``: the alternative lacks the property.
INDEPENDENT_INTENTS = {
    "drinking soup": {
        "rules": [{"require": "hot_soup", "share": 0.7, "waived_cost": 0.8}],
        "differs": {"kind": 0.5, "handle": 0.2},
        "steps": {"size": 0.3},
        "lacks": {"soup_vessel": 0.4},
    },
    "sorting kitchen by the same color": {
        "rules": [
            {
                "same": "colour",
                "share": 0.75,
                "waived_cost": 1.0,
                "similar": [["red", "brown"]],
                "similar_factor": 0.6,
            }
        ],
        "differs": {"kind": 0.2, "handle": 0.05},
        "steps": {"size": 0.1},
        "lacks": {},
    },
}


@dataclass(frozen=True)
class IndependentConfig:
    """Settings of the independent panel (the ``fig6.independent_annotators`` section).

    ``objects`` and ``intents`` default to :data:`INDEPENDENT_OBJECTS` and
    :data:`INDEPENDENT_INTENTS`; nothing here is read from the object catalog.
    """

    count: int = 20
    seed: int = 0
    noise: float = 0.05  # each answer flipped with this probability
    tolerance_median: float = 1.2  # accept when the cost is at most tau, tau lognormal
    tolerance_sigma: float = 0.4
    weight_sigma: float = 0.3  # each cost times exp(0.3 z), per annotator and intent
    objects: dict = field(default_factory=lambda: copy.deepcopy(INDEPENDENT_OBJECTS))
    intents: dict = field(default_factory=lambda: copy.deepcopy(INDEPENDENT_INTENTS))

    def __post_init__(self):
        if self.count < 1:
            raise ValueError(f"a panel needs at least one annotator, got {self.count}")
        if not 0.0 <= self.noise < 0.5:
            raise ValueError(f"noise must be in [0, 0.5), got {self.noise}")
        if not (self.tolerance_median > 0 and self.tolerance_sigma >= 0):
            raise ValueError("tolerance_median must be > 0 and tolerance_sigma >= 0")
        if not self.weight_sigma >= 0:
            raise ValueError("weight_sigma must be >= 0")
        names = {k for attrs in self.objects.values() for k in attrs}
        for text, spec in self.intents.items():
            used = []
            for r in spec.get("rules", []):
                if not ("require" in r) ^ ("same" in r):
                    raise ValueError(f"{text!r}: a rule names one of 'require' or 'same'")
                if not 0.0 <= float(r["share"]) <= 1.0:
                    raise ValueError(f"{text!r}: a rule's share must be in [0, 1]")
                used.append(r.get("require") or r.get("same"))
            for kind in ("differs", "steps", "lacks"):
                used += list(spec.get(kind) or {})
            unknown = sorted({u for u in used if u not in names})
            if unknown:
                raise ValueError(f"{text!r} uses attributes no object has: {unknown}")

    @classmethod
    def from_dict(cls, d: dict | None) -> IndependentConfig:
        """Build from the config section; absent or null ``objects``/``intents``: defaults."""
        d = {k: v for k, v in (d or {}).items() if v is not None}
        return cls(**d)

    def rules_for(self, intent: str) -> dict:
        """The rules and costs of ``intent`` (case and spaces ignored); PanelError if none."""
        for text, spec in self.intents.items():
            if normalise_intent(text) == normalise_intent(intent):
                return spec
        raise PanelError(
            f"the independent panel has no rules for the intent {intent!r}; it has "
            f"{', '.join(repr(t) for t in self.intents)}"
        )


def _attributes(config: IndependentConfig, obj: str) -> dict:
    if obj not in config.objects:
        raise PanelError(
            f"the independent panel has no attributes for {obj!r}; it has {sorted(config.objects)}"
        )
    return config.objects[obj]


def independent_cost(
    config: IndependentConfig, intent: str, requested: str, alternative: str, draws: dict
) -> float:
    """One annotator's cost of ``alternative`` for ``requested`` (inf: a rule it holds fails).

    ``draws`` holds the annotator's ``held`` rules (a bool per rule, in order) and its
    ``scale`` per cost term (``"differs:kind"`` -> factor).
    """
    spec = config.rules_for(intent)
    r, g = _attributes(config, requested), _attributes(config, alternative)
    cost = 0.0
    for k, rule in enumerate(spec.get("rules", [])):
        if "require" in rule:
            broken = not g[rule["require"]]
            part = 1.0
        else:
            a, b = r[rule["same"]], g[rule["same"]]
            broken = a != b
            similar = any({a, b} == set(p) for p in rule.get("similar", []))
            part = float(rule.get("similar_factor", 1.0)) if similar else 1.0
        if broken:
            if draws["held"][k]:
                return math.inf
            cost += float(rule["waived_cost"]) * part
    for term, w in (spec.get("differs") or {}).items():
        cost += draws["scale"][f"differs:{term}"] * w * float(r[term] != g[term])
    for term, w in (spec.get("steps") or {}).items():
        cost += draws["scale"][f"steps:{term}"] * w * abs(float(r[term]) - float(g[term]))
    for term, w in (spec.get("lacks") or {}).items():
        cost += draws["scale"][f"lacks:{term}"] * w * float(not g[term])
    return cost


def _intent_draws(config: IndependentConfig, a: int, intent: str) -> dict:
    """Annotator ``a``'s rules held and cost scales for ``intent`` (its own stream)."""
    spec = config.rules_for(intent)
    rng = np.random.default_rng([config.seed, INDEPENDENT_STREAM, a, intent_seed(intent)])
    held = [bool(rng.random() < float(rule["share"])) for rule in spec.get("rules", [])]
    scale = {}
    for kind in ("differs", "steps", "lacks"):
        for term in spec.get(kind) or {}:
            scale[f"{kind}:{term}"] = math.exp(config.weight_sigma * rng.standard_normal())
    return {"held": held, "scale": scale}


def make_independent_panel(
    intents: list[str], objects: list[str], config: IndependentConfig
) -> Panel:
    """Draw the independent panel (deterministic in ``config``; no catalog involved).

    Annotator ``a``: a tolerance tau_a = tolerance_median exp(tolerance_sigma z); per intent,
    which hard rules it holds and a lognormal scale per cost term; it accepts an alternative
    when its cost is at most tau_a, and each answer is then flipped with probability
    ``noise`` (one draw per annotator, intent, request and alternative).
    """
    for o in objects:
        _attributes(config, o)
    texts = []
    for i in intents:
        config.rules_for(i)
        texts.append(" ".join(str(i).split()))
    annotators = []
    for a in range(config.count):
        rng = np.random.default_rng([config.seed, INDEPENDENT_STREAM, a])
        tau = config.tolerance_median * math.exp(config.tolerance_sigma * rng.standard_normal())
        answers: dict[str, dict[str, dict[str, bool]]] = {}
        held = {}
        for intent in texts:
            draws = _intent_draws(config, a, intent)
            held[intent] = draws["held"]
            answers[intent] = {}
            for req in objects:
                answers[intent][req] = {}
                for g in objects:
                    if g == req:
                        continue
                    ok = independent_cost(config, intent, req, g, draws) <= tau
                    flip = (
                        np.random.default_rng(
                            [
                                config.seed,
                                INDEPENDENT_STREAM,
                                a,
                                intent_seed(intent),
                                intent_seed(req),
                                intent_seed(g),
                            ]
                        ).random()
                        < config.noise
                    )
                    answers[intent][req][g] = bool(ok != flip)
        annotators.append(Annotator(f"i{a + 1:02d}", tau, None, answers, {"rules_held": held}))
    generator = {
        "module": "salt_ros.evaluation.annotators",
        "kind": "independent",
        **asdict(config),
    }
    return Panel(list(objects), texts, annotators, generator, kind="independent")
