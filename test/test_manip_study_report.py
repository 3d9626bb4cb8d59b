"""The value study's report is written from its JSON alone: the shipped one, word for word."""

import json
from pathlib import Path

from salt_ros.core.config import load_config
from salt_ros.evaluation import manip_study_report

DOCS = Path(__file__).resolve().parents[1] / "docs" / "manip"


def test_the_shipped_report_is_what_its_json_writes(tmp_path):
    """No episode, no network: every figure of value_study.md comes from value_study.json."""
    manip_study_report.main(["--json", str(DOCS / "value_study.json"), "--out", str(tmp_path)])
    assert (tmp_path / "value_study.md").read_text() == (DOCS / "value_study.md").read_text()
    for png in ("value_study.png", "value_study_probe.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    again = json.loads((tmp_path / "value_study.json").read_text())
    assert again == json.loads((DOCS / "value_study.json").read_text())


def test_the_report_says_what_was_chosen_not_chooses(tmp_path):
    """The shipped run named in the payload is the one the report names."""
    payload = json.loads((DOCS / "value_study.json").read_text())
    runs = {r["key"]: r for r in payload["runs"]}
    other = next(
        k
        for k, r in runs.items()
        if r["run"]["kind"] == "salt" and k != payload["chosen"]["shipped"]
    )
    payload["chosen"] = {"best": other, "shipped": other}
    manip_study_report.write_report(load_config("params/manip_offline.yaml"), payload, tmp_path)
    text = (tmp_path / "value_study.md").read_text()
    assert f"run `{other}`" in text
    assert f"run `{payload['chosen']['shipped']}`" in text


def test_a_probe_only_payload_writes_its_status(tmp_path):
    """Too few episodes recorded: the status and the probe, no runs' tables."""
    payload = json.loads((DOCS / "value_study.json").read_text())
    small = {"status": "partial: 12 episodes", "rows": [], "probe": payload["probe"], "runs": []}
    manip_study_report.write_report(load_config("params/manip_offline.yaml"), small, tmp_path)
    text = (tmp_path / "value_study.md").read_text()
    assert "**Status**: partial: 12 episodes" in text
    assert "## The joint hypothesis" in text and "## Data:" not in text
    assert not (tmp_path / "value_study.png").exists()
