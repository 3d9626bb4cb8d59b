"""One Table I for both tasks: the near-boundary protocol on a tiny real robosuite run.

The dense-grid protocol runs end to end in ``test_pipeline.py`` (the report stage).
"""

import json
import shutil

import pytest

from salt_ros.core.config import load_config
from salt_ros.core.model_store import read_manifest, shipped_model_dir
from salt_ros.evaluation.table1 import PROTOCOLS, evaluate, format_table, save

pytestmark = pytest.mark.sim


def test_each_task_names_a_protocol_that_exists():
    from salt_ros.tasks import TASKS

    assert {t.table1 for t in TASKS.values()} == set(PROTOCOLS)


def test_near_boundary_table_runs_writes_and_extends(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(shipped_model_dir("manip"), models)
    cfg = load_config(
        "params/manip_offline.yaml",
        [
            f"paths.models={models}",
            f"paths.artifacts={tmp_path / 'art'}",
            "workers=1",
            "table1.seeds=1",
            "table1.candidates=6",
            "table1.pairs=2",
            "sim.horizon=60",
        ],
    )
    result = evaluate(cfg, progress=False)
    assert result["protocol"] == "near_boundary" and not (tmp_path / "art").exists()
    (row,) = result["seeds"]
    assert row["pairs"] == 2 and row["candidates"] == 6 and row["seed"] == 0
    assert row["tsr"] + row["tfr"] + row["fsr"] + row["ffr"] == pytest.approx(100.0)
    save(result, cfg)
    # A second seed, extended: both kept, the aggregate over both, the manifest updated.
    cfg["table1"]["first_seed"] = 1
    second = evaluate(cfg, progress=False)
    save(second, cfg, extend=True)
    written = json.loads((tmp_path / "art" / "table1.json").read_text())
    assert [r["seed"] for r in written["seeds"]] == [0, 1]
    assert written["aggregate"]["seeds"] == 2
    metrics = read_manifest(models)["models"]["value.pt"]["metrics"]
    assert [r["seed"] for r in metrics["table1_seeds"]] == [0, 1]
    assert "mean +- std over 2 seed(s)" in format_table(written)
