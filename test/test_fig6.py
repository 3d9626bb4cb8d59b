"""Fig. 6 (alignment of suggestions): what the study's numbers rest on.

- The teacher panel: its generator is deterministic, follows the documented acceptance rule,
  has strict annotators who accept neither alternative, and the shipped answers file is exactly
  what the generator writes from the config (so the report's panel is reproducible); a file
  with a missing answer is refused.
- The independent panel: reproducible from its seed and config (the shipped file too), its
  rules and noise act as documented, and it is generated without the catalog: with the
  catalog's features, weights and simulated-human distance made to fail, and unchanged by a
  perturbed catalog (the teacher panel does change), so wiring it to SIRL's teacher fails here.
- The report (no simulator): both panels scored on the same decisions, the independent one as
  the headline per intent and object, and the words "simulated, not people".
- Counting: approved -> success for every annotator; an alternative -> success only for the
  annotators who accept it; NO_SAFE_GOAL -> failure; AltSuggest counts only unsafe requests,
  "offered" only those with an alternative, "choice" only those with several safe ones.
- Decisions go through the goal filter's rule (closest safe alternative, ties by lower V).
- The start seeds stay clear of every training and evaluation seed in the config.
- A tiny end-to-end run in the simulator (marked ``sim``): counts add up, the split between
  approved and unsafe is the monitor's and the same for every measure, the LLM measure without
  an endpoint is reported as not run, the same seeds give the same result, and the report
  files are written.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from salt_ros.core.config import load_config
from salt_ros.evaluation import annotators, fig6, fig6_report
from salt_ros.evaluation.annotators import (
    Annotator,
    IndependentConfig,
    Panel,
    PanelConfig,
    PanelError,
    accepts,
    independent_cost,
    make_independent_panel,
    make_panel,
)
from salt_ros.similarity.catalog import ObjectCatalog, SimulatedHuman

OBJECTS = ["red_mug", "brown_bowl", "red_bowl"]
CONFIG = "params/manip_offline.yaml"


@pytest.fixture(scope="module")
def catalog():
    return ObjectCatalog.load()


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


@pytest.fixture(scope="module")
def shipped_config(cfg):
    return PanelConfig(**cfg["fig6"]["annotators"])


def _panel(cfg, catalog, config):
    return make_panel(catalog, cfg["fig6"]["intents"], OBJECTS, config)


# ------------------------------------------------------------------ the panel


def test_panel_generator_is_deterministic_and_seeded(cfg, catalog, shipped_config):
    a = _panel(cfg, catalog, shipped_config)
    b = _panel(cfg, catalog, shipped_config)
    assert a.to_yaml() == b.to_yaml()
    other = _panel(cfg, catalog, dataclasses.replace(shipped_config, seed=1))
    assert [x.tolerance for x in other.annotators] != [x.tolerance for x in a.annotators]


def test_intent_draws_do_not_depend_on_the_listed_intents(catalog, shipped_config):
    both = make_panel(
        catalog, ["drinking soup", "sorting kitchen by the same color"], OBJECTS, shipped_config
    )
    one = make_panel(catalog, ["sorting kitchen by the same color"], OBJECTS, shipped_config)
    for x, y in zip(both.annotators, one.annotators, strict=True):
        key = "sorting kitchen by the same color"
        assert x.answers[key] == y.answers[key]


def test_panel_has_strict_annotators_who_accept_neither(cfg, catalog, shipped_config):
    panel = _panel(cfg, catalog, shipped_config)
    assert len(panel.annotators) == 20
    neither = [(i, r) for i in panel.intents for r in OBJECTS if panel.accept_neither(i, r)]
    assert neither, "no annotator ever accepts neither alternative"
    # ... and it is not degenerate: every request has an alternative some annotator accepts
    for i in panel.intents:
        for r in OBJECTS:
            assert len(panel.accept_neither(i, r)) < len(panel.annotators)


def test_acceptance_rule():
    # Near enough for the intent and not much worse than the closest alternative.
    assert accepts(0.5, typical=1.0, closest_alt=0.5, rho=1.0, kappa=1.5)
    assert not accepts(1.1, typical=1.0, closest_alt=1.1, rho=1.0, kappa=1.5)  # too far
    assert not accepts(0.8, typical=1.0, closest_alt=0.4, rho=1.0, kappa=1.5)  # 2x the best
    assert accepts(0.8, typical=1.0, closest_alt=0.4, rho=1.0, kappa=2.5)


def test_a_stricter_panel_accepts_less(cfg, catalog, shipped_config):
    def yes(p):
        return sum(
            int(v.sum()) for i in p.intents for r in OBJECTS for v in p.acceptance(i, r).values()
        )

    strict = dataclasses.replace(shipped_config, tolerance_median=0.5)
    lenient = dataclasses.replace(shipped_config, tolerance_median=3.0)
    assert yes(_panel(cfg, catalog, strict)) < yes(_panel(cfg, catalog, shipped_config))
    assert yes(_panel(cfg, catalog, shipped_config)) < yes(_panel(cfg, catalog, lenient))


def test_shipped_panel_file_is_what_the_generator_writes(cfg, catalog, shipped_config):
    shipped = fig6.fig6_section(cfg)["panel"]
    with open(shipped) as f:
        text = f.read()
    assert text == _panel(cfg, catalog, shipped_config).to_yaml(), (
        "the shipped panel differs from a fresh --make-panel: regenerate it"
    )
    loaded = Panel.load(shipped)
    assert loaded.intents == list(cfg["fig6"]["intents"])
    assert len(loaded.annotators) == shipped_config.count
    assert loaded.kind == "teacher" and "upper bound" in loaded.label


def test_make_panel_writes_both_shipped_files(cfg):
    f6 = fig6.fig6_section(cfg)
    files = {"independent": f6["independent_panel"], "teacher": f6["panel"]}
    made = fig6.generate_panels(cfg)
    assert list(made) == list(fig6.PANELS) == ["independent", "teacher"]
    for kind, panel in made.items():
        assert panel.kind == kind
        assert Path(files[kind]).read_text() == panel.to_yaml(), (
            f"the shipped {kind} panel differs from a fresh --make-panel: regenerate it"
        )
    loaded = fig6.load_panels(f6, list(cfg["fig6"]["intents"]), OBJECTS)
    assert {k: p.kind for k, p in loaded.items()} == {k: k for k in fig6.PANELS}


def test_panel_round_trip_and_refuses_a_missing_answer(tmp_path, cfg, catalog, shipped_config):
    panel = _panel(cfg, catalog, shipped_config)
    path = panel.save(tmp_path / "p.yaml")
    back = Panel.load(path)
    assert [a.answers for a in back.annotators] == [a.answers for a in panel.annotators]
    bad = path.read_text().replace("{brown_bowl: true, red_bowl: false}", "{brown_bowl: true}", 1)
    (tmp_path / "bad.yaml").write_text(bad)
    with pytest.raises(PanelError, match="yes/no"):
        Panel.load(tmp_path / "bad.yaml")


# ------------------------------------------------------------------ the independent panel

INTENTS = ["drinking soup", "sorting kitchen by the same color"]


@pytest.fixture(scope="module")
def independent_config(cfg):
    return IndependentConfig.from_dict(cfg["fig6"]["independent_annotators"])


def _independent(config):
    return make_independent_panel(INTENTS, OBJECTS, config)


def test_independent_panel_is_reproducible_from_its_seed(independent_config):
    a, b = _independent(independent_config), _independent(independent_config)
    assert a.to_yaml() == b.to_yaml()
    other = _independent(dataclasses.replace(independent_config, seed=1))
    assert [x.tolerance for x in other.annotators] != [x.tolerance for x in a.annotators]
    assert other.to_yaml() != a.to_yaml()


def test_independent_panel_file_round_trip(tmp_path, independent_config):
    panel = _independent(independent_config)
    back = Panel.load(panel.save(tmp_path / "i.yaml"))
    assert back.kind == "independent" and "never learned" in back.label
    assert back.to_yaml() == panel.to_yaml()


def test_independent_panel_does_not_read_the_catalog(monkeypatch, independent_config):
    """Generated with every catalog input made to fail: no features, weights or distance."""
    want = _independent(independent_config).to_yaml()

    def boom(*args, **kwargs):
        raise AssertionError("the independent panel read the catalog (SIRL's teacher)")

    monkeypatch.setattr(SimulatedHuman, "__init__", boom)
    monkeypatch.setattr(SimulatedHuman, "distances", boom)
    monkeypatch.setattr(SimulatedHuman, "most_similar_pair", boom)
    for name in ("load", "feature_matrix", "intent", "human"):
        monkeypatch.setattr(ObjectCatalog, name, boom)
    monkeypatch.setattr(annotators, "annotator_weights", boom)
    assert _independent(independent_config).to_yaml() == want


def test_independent_panel_ignores_a_perturbed_catalog(tmp_path, cfg):
    """Another catalog (features and weights changed) moves the teacher, not the independent."""
    raw = yaml.safe_load(Path(ObjectCatalog.load().path).read_text())
    for o in raw["objects"]:
        o["features"] = [round(1.0 - v, 3) for v in o["features"]]  # every feature flipped
    for i in raw["intents"]:
        i["weights"] = {k: 1.0 for k in ("holds_liquid", "plastic", "metal", "blue")}
    path = tmp_path / "kitchen.yaml"
    path.write_text(yaml.safe_dump(raw))
    other = json.loads(json.dumps(cfg))
    other["fig6"]["catalog"] = str(path)
    base, moved = fig6.generate_panels(cfg), fig6.generate_panels(other)
    assert moved["independent"].to_yaml() == base["independent"].to_yaml()
    teacher = [a.answers for a in base["teacher"].annotators]
    assert [a.answers for a in moved["teacher"].annotators] != teacher


def test_independent_panel_shares_no_generating_feature_or_weight(catalog, independent_config):
    """Its attributes are not catalog features, and its generator records no catalog."""
    panel = _independent(independent_config)
    attrs = {k for a in independent_config.objects.values() for k in a}
    assert not attrs & set(catalog.feature_names)
    assert "catalog" not in panel.generator
    # its answers are not the teacher panel's: the models disagree somewhere
    teacher = make_panel(catalog, INTENTS, OBJECTS, PanelConfig())
    agree = [
        x.answers == y.answers for x, y in zip(panel.annotators, teacher.annotators, strict=True)
    ]
    assert not all(agree)


def test_independent_rules_costs_and_noise(independent_config):
    cfg = dataclasses.replace(independent_config, noise=0.0)
    soup, colour = INTENTS
    # a held rule rejects whatever the tolerance: the plastic salad bowl cannot hold hot soup
    held = {"held": [True], "scale": _ones(cfg, soup)}
    assert math.isinf(independent_cost(cfg, soup, "red_mug", "red_bowl", held))
    assert independent_cost(cfg, soup, "red_bowl", "brown_bowl", held) == pytest.approx(0.3)
    waived = {"held": [False], "scale": _ones(cfg, soup)}
    # waived: 0.8 (not hot-safe) + mug/bowl 0.5 + handle 0.2 + 2 size steps x 0.3 + 0.4
    assert independent_cost(cfg, soup, "red_mug", "red_bowl", waived) == pytest.approx(2.5)
    # colour: red to brown is a similar colour (0.6 x 1.0) when the rule is waived
    w = {"held": [False], "scale": _ones(cfg, colour)}
    assert independent_cost(cfg, colour, "red_mug", "brown_bowl", w) == pytest.approx(
        0.6 + 0.2 + 0.1 + 0.05
    )
    held = {"held": [True], "scale": _ones(cfg, colour)}
    assert math.isinf(independent_cost(cfg, colour, "red_mug", "brown_bowl", held))
    # everyone holding the colour rule, no noise: nobody accepts a brown bowl for a red mug
    strict = dataclasses.replace(
        cfg,
        intents={
            **cfg.intents,
            colour: {
                **cfg.intents[colour],
                "rules": [{**cfg.intents[colour]["rules"][0], "share": 1.0}],
            },
        },
    )
    p = _independent(strict)
    assert int(p.acceptance(colour, "red_mug")["brown_bowl"].sum()) == 0
    # answer noise flips about `noise` of the answers, the other draws kept
    quiet = _independent(dataclasses.replace(cfg, count=300))
    noisy = _independent(dataclasses.replace(cfg, count=300, noise=0.2))
    flips = [
        x.answers[i][r][g] != y.answers[i][r][g]
        for x, y in zip(quiet.annotators, noisy.annotators, strict=True)
        for i in INTENTS
        for r in OBJECTS
        for g in OBJECTS
        if g != r
    ]
    assert 0.16 < np.mean(flips) < 0.24


def _ones(cfg, intent):
    spec = cfg.rules_for(intent)
    return {f"{k}:{t}": 1.0 for k in ("differs", "steps", "lacks") for t in spec.get(k) or {}}


def test_independent_config_is_checked(independent_config):
    with pytest.raises(ValueError, match="noise"):
        dataclasses.replace(independent_config, noise=0.6)
    bad = {"drinking soup": {"rules": [{"require": "gold_rim", "share": 0.5, "waived_cost": 1}]}}
    with pytest.raises(ValueError, match="gold_rim"):
        dataclasses.replace(independent_config, intents=bad)
    with pytest.raises(PanelError, match="no attributes"):
        make_independent_panel(INTENTS, [*OBJECTS, "wine_glass"], independent_config)
    with pytest.raises(PanelError, match="no rules"):
        make_independent_panel(["microwaving soup"], OBJECTS, independent_config)


# ------------------------------------------------------------------ counting


def hand_panel() -> Panel:
    """Two annotators, one intent: a01 accepts brown_bowl for the mug, a02 accepts nothing."""

    def ans(mug_brown: bool):
        return {
            "soup": {
                "red_mug": {"brown_bowl": mug_brown, "red_bowl": False},
                "brown_bowl": {"red_mug": False, "red_bowl": False},
                "red_bowl": {"red_mug": False, "brown_bowl": False},
            }
        }

    return Panel(
        OBJECTS,
        ["soup"],
        [Annotator("a01", 1.0, 1.5, ans(True)), Annotator("a02", 1.0, 1.5, ans(False))],
        {},
    )


def test_alignment_counts_approved_accepted_and_rejected():
    # V of (red_mug, brown_bowl, red_bowl) per state; the mug is requested.
    values = torch.tensor(
        [
            [-1.0, -1.0, -1.0],  # mug safe: APPROVED
            [0.5, -1.0, -1.0],  # mug unsafe: the closest safe one, brown_bowl
            [0.5, 0.5, -1.0],  # only red_bowl is safe: proposed, nobody accepts it
            [0.5, 0.5, 0.5],  # nothing safe: NO_SAFE_GOAL
        ]
    )
    d = torch.tensor([0.0, 1.0, 2.0])  # brown_bowl closer to the mug than red_bowl
    c = fig6.tally(values, 0, d, OBJECTS, 0.0)
    assert (c.n, c.approved, c.no_safe_goal) == (4, 1, 1)
    assert c.alternatives == {"brown_bowl": 1, "red_bowl": 1}
    assert c.unsafe == 3
    al = fig6.alignment(c, hand_panel(), "soup", "red_mug")
    # a01: approved + brown_bowl = 2 of 4; a02: approved only = 1 of 4
    assert al["all"]["per_annotator"] == [0.5, 0.25]
    assert al["all"]["mean"] == pytest.approx(0.375)
    assert al["all"]["std_annotators"] == pytest.approx(np.std([0.5, 0.25], ddof=1))
    assert al["all"]["std_pairs"] == pytest.approx(np.sqrt(0.375 * 0.625))
    # AltSuggest: the three unsafe states only; a01 1 of 3, a02 0 of 3
    assert al["altsuggest"]["n"] == 3
    assert al["altsuggest"]["per_annotator"] == pytest.approx([1 / 3, 0.0])
    # Offered: the two states with an alternative; a01 1 of 2, a02 0 of 2
    assert al["offered"]["n"] == 2
    assert al["offered"]["per_annotator"] == [0.5, 0.0]
    # Choice: only state 2 had both alternatives safe (the measure picked brown_bowl)
    assert c.choices == {"brown_bowl": 1, "red_bowl": 0}
    assert al["choice"]["n"] == 1 and al["choice"]["per_annotator"] == [1.0, 0.0]


def test_no_altsuggest_cases_give_no_number():
    c = fig6.tally(torch.full((3, 3), -1.0), 1, torch.zeros(3), OBJECTS, 0.0)
    al = fig6.alignment(c, hand_panel(), "soup", "brown_bowl")
    assert al["all"]["mean"] == 1.0
    for kind in ("altsuggest", "offered", "choice"):
        assert al[kind] == {"n": 0, "mean": None, "std_annotators": None, "std_pairs": None}


def test_decisions_use_the_filter_rule_with_ties_broken_by_value():
    # brown_bowl and red_bowl equally far (the Euclidean case from brown_bowl): lower V wins.
    d = torch.tensor([1.0, 0.0, 1.0])
    assert fig6.decide(torch.tensor([-0.1, 0.3, -0.5]), 1, d, 0.0) == ("alternative", 2)
    assert fig6.decide(torch.tensor([-0.5, 0.3, -0.1]), 1, d, 0.0) == ("alternative", 0)
    assert fig6.decide(torch.tensor([-0.5, 0.0, -0.1]), 1, d, 0.0) == ("requested", 1)
    assert fig6.decide(torch.tensor([0.5, 0.3, 0.1]), 1, d, 0.0) == ("no_safe_goal", None)


def test_pooled_alignment_weighs_states_not_goals():
    panel = hand_panel()
    a = fig6.Counts(4, 4, {"brown_bowl": 0, "red_bowl": 0}, 0)  # mug: 4 approved
    b = fig6.Counts(1, 0, {"red_mug": 1, "red_bowl": 0}, 0)  # brown_bowl: nobody accepts
    s = fig6.pooled([(a, "soup", "red_mug"), (b, "soup", "brown_bowl")], panel, "all")
    assert s["n"] == 5 and s["mean"] == pytest.approx(0.8)


# ------------------------------------------------------------------ seeds


def _seed_bases(node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("seed_base", "final_seed_base") and isinstance(v, int):
                out.append(v)
            _seed_bases(v, out)
    return out


def test_start_seeds_stay_clear_of_the_other_stages(cfg):
    f6 = fig6.fig6_section(cfg)
    lo = int(f6["seed_base"])
    hi = lo + fig6.GOAL_STRIDE * len(f6["initial_goals"])
    assert int(f6["max_states_per_goal"]) <= fig6.GOAL_STRIDE
    bases = [b for b in _seed_bases({k: v for k, v in cfg.items() if k != "fig6"}, []) if b > 100]
    assert bases, "no seed_base found in the config"
    for b in bases:  # every stage draws fewer than 500,000 seeds from its base
        assert hi <= b or b + 500_000 <= lo, f"fig6 seeds overlap seed_base {b}"
    assert hi <= 10_000_000  # Table I's candidates start there
    with pytest.raises(ValueError):
        fig6.goal_seeds(lo, 0, 0, fig6.GOAL_STRIDE + 1)


# ------------------------------------------------------------------ end to end


@pytest.mark.sim
def test_tiny_study_counts_add_up_and_repeat(tmp_path, cfg, monkeypatch):
    monkeypatch.delenv("SALT_LLM_URL", raising=False)
    small = json.loads(json.dumps(cfg))
    small["fig6"].update(
        states_per_goal=6,
        min_altsuggest=2,
        max_states_per_goal=10,
        chunk=4,
        measures=["euclidean", "sirl", "llm"],
        llm={"url": None},
    )
    deploy = small.setdefault("deployment", {})
    if not (Path(small["paths"]["models"]) / deploy.get("value_file", "value.pt")).is_file():
        deploy["value_file"] = "value.pt"  # before the deployment value is trained
    a = fig6.run_study(small, progress=False)
    b = fig6.run_study(small, progress=False)
    va, vb = a.pop("_values"), b.pop("_values")
    for k in va:
        assert torch.equal(va[k], vb[k])
    assert {k: v for k, v in a.items() if k != "seconds"} == {
        k: v for k, v in b.items() if k != "seconds"
    }
    assert a["measures"]["llm"] == {"ran": False, "reason": a["measures"]["llm"]["reason"]}
    assert "endpoint" in a["measures"]["llm"]["reason"]
    thr = a["threshold"]
    for req, st in a["states"].items():
        k = OBJECTS.index(req)
        v = va[req]
        assert st["states"] == v.shape[0]
        assert 6 <= st["states"] <= 10
        assert st["altsuggest"] == int((v[:, k] > thr).sum())
        assert st["seeds"][1] - st["seeds"][0] == st["states"] - 1
        for intent in a["intents"]:
            for m in ("euclidean", "sirl"):
                c = a["decisions"][intent][req][m]
                assert c["n"] == st["states"]
                assert (
                    c["approved"] + sum(c["alternatives"].values()) + c["no_safe_goal"] == c["n"]
                )
                assert c["n"] - c["approved"] == st["altsuggest"]  # the monitor's split
                assert c["no_safe_goal"] == st["no_safe_goal"]
                both = int(((v[:, k] > thr) & ((v <= thr).sum(dim=1) == 2)).sum())
                assert sum(c["choices"].values()) == both
                for pres in a["panels"].values():  # both panels score the same decisions
                    al = pres["per_goal"][intent][req][m]
                    assert al["altsuggest"]["n"] == st["altsuggest"]
                    assert al["offered"]["n"] == sum(c["alternatives"].values())
                    assert al["choice"]["n"] == both
    assert list(a["panels"]) == ["independent", "teacher"]
    total = sum(s["states"] for s in a["states"].values())
    for pres in a["panels"].values():
        # Re-scoring with the shipped generator settings reproduces the panel's own numbers.
        t = str(pres["generator"]["tolerance_median"])
        if t in pres["sensitivity"]:
            for intent, by_req in pres["sensitivity"][t].items():
                for req, by_m in by_req.items():
                    for m, means in by_m.items():
                        for kind, mean in means.items():
                            assert mean == pres["per_goal"][intent][req][m][kind]["mean"]
        for m in ("euclidean", "sirl"):
            assert pres["overall"][m]["all"]["n"] == total * len(a["intents"])
    paths = fig6.save({**a, "_values": va}, tmp_path / "out", "test", tmp_path / "art")
    for key in ("json", "png", "md", "values"):
        assert paths[key].is_file() and paths[key].stat().st_size > 0
    assert json.loads(paths["json"].read_text())["total_states"] == total


# ------------------------------------------------------------------ the report


def _fake_study(cfg, catalog):
    """A result as run_study returns it, from synthetic values (no simulator)."""
    f6 = fig6.fig6_section(cfg)
    intents = list(cfg["fig6"]["intents"])
    gen = torch.Generator().manual_seed(0)
    values = {r: torch.rand(40, 3, generator=gen) * 2 - 1.2 for r in OBJECTS}
    # three measures that disagree: each prefers a different alternative order
    order = {"euclidean": (0, 1, 2), "cosine": (0, 2, 1), "sirl": (1, 0, 2)}
    tables = {
        m: {
            i: {
                r: torch.tensor([0.0 if o == r else 1.0 + o_rank(o, r, perm) for o in OBJECTS])
                for r in OBJECTS
            }
            for i in intents
        }
        for m, perm in order.items()
    }
    counts = fig6.evaluate_decisions(values, tables, OBJECTS, intents, f6, progress=False)
    panels = fig6.load_panels(f6, intents, OBJECTS)
    files = {"independent": f6["independent_panel"], "teacher": f6["panel"]}
    ran = list(order)
    return {
        "figure": "fig6",
        "value_file": "value.pt",
        "value_sha256": "0" * 64,
        "sim": {},
        "threshold": 0.0,
        "fig6": {k: v for k, v in f6.items() if k != "llm"},
        "intents": intents,
        "objects": OBJECTS,
        "measures": {m: {"ran": True, "reason": ""} for m in ran},
        "sirl_training": {},
        "states": {
            r: {
                "states": 40,
                "seeds": [0, 39],
                "altsuggest": 0,
                "altsuggest_pct": 0.0,
                "no_safe_goal": 0,
            }
            for r in OBJECTS
        },
        "total_states": 120,
        "starts_with_a_rejected_object_pct": 0.0,
        "decisions": {
            i: {r: {m: dataclasses.asdict(c) for m, c in by_m.items()} for r, by_m in b.items()}
            for i, b in counts.items()
        },
        "panels": fig6.score_panels(counts, panels, files, catalog, ran),
        "seconds": {"states": 0.0, "total": 0.0},
    }


def o_rank(o, r, perm):
    """Rank of object ``o`` among the alternatives to ``r`` under a measure's order."""
    alts = [OBJECTS[k] for k in perm if OBJECTS[k] != r]
    return alts.index(o)


def test_report_has_both_panels_with_the_independent_one_as_headline(tmp_path, cfg, catalog):
    result = _fake_study(cfg, catalog)
    paths = fig6.save(result, tmp_path, "test")
    md = paths["md"].read_text()
    data = json.loads(paths["json"].read_text())
    assert list(data["panels"]) == ["independent", "teacher"]
    assert "simulated, not people" in md.lower()
    assert "teacher panel (upper bound: SIRL was trained on this model)" in md
    assert "Independent panel (a model SIRL never learned from)" in md
    assert md.index("## Headline: the independent panel") < md.index("## Setup")
    for pk in ("independent", "teacher"):
        assert Path(data["panels"][pk]["file"]).name in md
        assert f"{'Independent panel' if pk == 'independent' else 'Teacher panel'}" in md
    # each intent and requested object has a headline row with the independent panel's
    # offered and choice shares, and the teacher's choice share as the upper bound
    head = md[md.index("## Headline") : md.index("## Setup")]
    ind, tea = data["panels"]["independent"], data["panels"]["teacher"]
    differ = 0
    for intent in data["intents"]:
        for req in OBJECTS:
            i_m, t_m = ind["per_goal"][intent][req], tea["per_goal"][intent][req]
            cells = [
                " / ".join(
                    f"{m[:3]} {fig6_report._pct(by[m][k]['mean'])}"
                    for m in ("euclidean", "cosine", "sirl")
                )
                for by, k in ((i_m, "offered"), (i_m, "choice"), (t_m, "choice"))
            ]
            rows = [ln for ln in head.splitlines() if ln.startswith(f"| {intent} | {req} |")]
            assert len(rows) == 1
            assert all(c in rows[0] for c in cells), (rows[0], cells)
            differ += i_m["sirl"]["choice"]["mean"] != t_m["sirl"]["choice"]["mean"]
    assert differ, "the two panels scored the same everywhere: the test shows nothing"


def test_a_teacher_file_in_the_independent_slot_is_refused(cfg):
    f6 = dict(fig6.fig6_section(cfg))
    f6["independent_panel"] = f6["panel"]
    with pytest.raises(PanelError, match="teacher panel, expected independent"):
        fig6.load_panels(f6, list(cfg["fig6"]["intents"]), OBJECTS)
