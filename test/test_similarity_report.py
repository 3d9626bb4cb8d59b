"""The similarity experiment end to end, small: train SIRL, rank, score, write the report.

Protects the Fig. 5 experiment end to end on a small budget: training, ranking, scoring and
the written report.
"""

import json

import pytest
import yaml
from test_similarity_llm import server  # noqa: F401 - the local chat-completions server

from salt_ros.evaluation.similarity import build_report, experiment_queries
from salt_ros.learning.sirl import main as train_main
from salt_ros.similarity.catalog import ObjectCatalog


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A config with a short SIRL run, two seeds trained by the command-line script."""
    root = tmp_path_factory.mktemp("sim")
    cfg = yaml.safe_load(open("params/kitchen_similarity.yaml"))
    cfg["sirl"].update(epochs=150, seeds=[0, 1])
    cfg["report"] = {"out": str(root / "report"), "sweep": [30]}
    path = root / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    train_main(["--config", str(path), "--out", str(root / "models")])
    return cfg, root


def test_the_fifteen_queries_exclude_the_requested_object():
    queries = experiment_queries(ObjectCatalog.load())
    assert len(queries) == 15
    for q in queries:
        assert q.requested not in q.candidates and len(q.candidates) == 9
        assert sorted(q.human) == sorted(q.candidates)


def test_report_without_an_llm_says_it_was_not_run(small, monkeypatch):
    cfg, root = small
    monkeypatch.delenv("SALT_LLM_URL", raising=False)
    report = build_report(cfg, root / "models").read_text()
    data = json.loads((root / "report" / "results.json").read_text())
    assert data["summary"]["llm"] == {"ran": False, "error": data["summary"]["llm"]["error"]}
    assert "no LLM endpoint" in data["summary"]["llm"]["error"]
    assert "| llm | not run |" in report and "cannot be reproduced offline" in report
    s = data["summary"]["sirl"]
    assert s["runs"] == 2 and 0 <= s["top_min"] <= s["top_max"] <= 15
    assert 0.0 <= s["rel_mean"] <= 1.0
    assert (root / "report" / "fig5_similarity.png").stat().st_size > 10_000
    assert (root / "report" / "sirl_triplet_budget.png").is_file()
    assert [r["triplets_per_intent"] for r in data["sweep"]] == [30, 30]
    queries = (root / "report" / "queries.md").read_text()
    assert queries.count("\n## ") == 15 and "| rank | human | sirl/seed0 |" in queries


def test_report_scores_an_llm_endpoint_when_configured(small, server):  # noqa: F811
    cfg, root = small
    ids = ObjectCatalog.load().ids
    server.behaviour.answer = json.dumps(ids)  # one fixed order; the requested one is dropped
    cfg = {**cfg, "llm": {**cfg["llm"], "url": server.url, "timeout": 2.0}}
    cfg["report"] = {**cfg["report"], "sweep": []}
    report = build_report(cfg, root / "models").read_text()
    data = json.loads((root / "report" / "results.json").read_text())
    llm = data["summary"]["llm"]
    assert llm["ran"] and llm["runs"] == 1 and len(server.behaviour.requests) == 15
    assert "| llm | not run |" not in report
    first = next(m for m in data["methods"] if m["method"] == "llm")["rankings"][0]
    assert first == [i for i in ids if i != data["queries"][0]["requested"]]
