"""The whole offline pipeline on a tiny config, into a temporary folder, as a user runs it.

Protects the offline pipeline as a user runs it: every stage on a tiny config writes its
models and manifest into a fresh folder.
"""

import json

import numpy as np
import pytest
import yaml

from salt_ros import pipeline
from salt_ros.core.model_store import load_model, read_manifest


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    cfg = yaml.safe_load(open("params/nav_offline.yaml"))
    cfg["paths"] = {
        "demos": str(root / "models" / "demos.npz"),
        "models": str(root / "models"),
        "artifacts": str(root / "artifacts"),
        "report": str(root / "report"),
    }
    cfg["expert"].update(grid=[41, 41, 24], train_goals=[-3.0, 3.0], demos_per_goal=4)
    cfg["bc"].update(epochs=15, patience=5)
    cfg["value"].update(warmup_steps=50, validation=300, eval_every=20)
    cfg["value"]["network"].update(hidden=32)
    cfg["value"]["rollout"].update(
        trajectories=300, steps=40, focus_pool=3000, focus_trajectories=100, focus_band=0.5
    )
    cfg["value"]["uniform"].update(steps=40)
    cfg["value"]["rarl"].update(trajectories=60, steps=40, gamma_period=10)
    cfg["eval"] = {"grid": [6, 6, 4, 3]}
    cfg["threads"] = 1
    path = root / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    pipeline.main(["--config", str(path)])
    return root, cfg


def test_every_stage_writes_its_output(tiny_run):
    root, cfg = tiny_run
    models = root / "models"
    for name in ("policy.pt", "value.pt", "value_rarl.pt", "demos.npz", "manifest.json"):
        assert (models / name).is_file(), name
    # value.pt drew extra starts from value_uniform.pt, trained first on uniform data only
    entries = read_manifest(models)["models"]
    assert entries["value_uniform.pt"]["config"]["variant"] == "uniform"
    assert entries["value_uniform.pt"]["metrics"]["trajectories"] == 300
    assert 300 < entries["value.pt"]["metrics"]["trajectories"] <= 400
    with np.load(models / "demos.npz") as d:
        assert len(np.unique(d["traj"])) == 8  # 4 per goal, 2 goals
        assert set(np.unique(d["goals"])) == {-3.0, 3.0}
    report = (root / "report" / "report.md").read_text()
    assert "| `value.pt` | rollout |" in report and "| `value_rarl.pt` | rarl |" in report
    assert (root / "report" / "fig3_navigation.png").stat().st_size > 10_000
    assert (root / "report" / "learning_curves.png").stat().st_size > 10_000


def test_manifest_records_config_seed_metrics_and_hashes(tiny_run):
    root, cfg = tiny_run
    manifest = read_manifest(root / "models")
    assert manifest["env"]["name"] == "dubins"
    entry = manifest["models"]["value.pt"]
    assert entry["config"]["solver"] == "rollout"
    assert entry["seed"] == cfg["value"]["seed"]
    table = entry["metrics"]["table1_dense_grid"]
    assert table["n"] == 6 * 6 * 4 * 3
    total = table["tsr"] + table["tfr"] + table["fsr"] + table["ffr"]
    assert total == pytest.approx(100.0)
    assert manifest["models"]["value_rarl.pt"]["metrics"]["final_gamma"] < 1.0
    for name in ("policy.pt", "value.pt", "value_rarl.pt"):
        load_model(root / "models", name)  # sha256 verified
    table1 = json.loads((root / "artifacts" / "table1.json").read_text())
    calibrated = [k for k in table1["rows"] if k.startswith("value.pt (V <= ")]
    assert len(calibrated) == 1
    assert set(table1["rows"]) - set(calibrated) == {
        "value.pt",
        "value_rarl.pt",
        "value.pt (projection off)",
        "value_rarl.pt (projection on)",
        "value_uniform.pt",  # the value the focus drew from, scored beside it
        "value_uniform.pt (projection off)",
    }
    assert table1["rows"][calibrated[0]]["threshold"] <= 0.0
    assert table1["rows"]["value.pt"]["projection"] is True  # rollout ships projected
    assert table1["rows"]["value_rarl.pt"]["projection"] is False  # rarl as in the paper
