"""model_store: every way load_model must refuse a model, and the manifest contents.

Protects what may be loaded: every way a model file must be refused (missing, altered,
mismatched environment or kind) and the manifest that travels with it.
"""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest
import torch

from salt_ros.core.model_store import (
    MANIFEST,
    ModelError,
    load_model,
    read_manifest,
    save_model,
    sha256_of,
    update_metrics,
)
from salt_ros.envs.dubins import DubinsCorridor, DubinsParams
from salt_ros.learning.networks import build_policy


@pytest.fixture
def saved(env, tmp_path):
    torch.manual_seed(0)
    policy = build_policy(env, {"hidden": 8, "layers": 1})
    path = save_model(
        policy,
        tmp_path,
        "policy.pt",
        kind="policy",
        env_description=env.describe(),
        config={"hidden": 8, "layers": 1},
        seed=7,
        metrics={"best_val_mse": 0.5},
        input_dim=env.aug_dim,
    )
    return tmp_path, path


def test_manifest_entry(saved, env):
    folder, path = saved
    assert path == folder / "policy.pt" and path.is_file()
    manifest = json.loads((folder / MANIFEST).read_text())
    entry = manifest["models"]["policy.pt"]
    assert entry["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest() == sha256_of(path)
    assert entry["bytes"] == path.stat().st_size
    assert entry["kind"] == "policy" and entry["seed"] == 7 and entry["input_dim"] == 4
    assert entry["config"] == {"hidden": 8, "layers": 1}
    assert manifest["env"] == env.describe()
    module, loaded_entry = load_model(
        folder, "policy.pt", kind="policy", env_description=env.describe()
    )
    assert loaded_entry == entry
    assert isinstance(module, torch.jit.ScriptModule)


def test_update_metrics_merges(saved):
    folder, _ = saved
    update_metrics(folder, "policy.pt", {"f1": 0.9})
    m = read_manifest(folder)["models"]["policy.pt"]["metrics"]
    assert m == {"best_val_mse": 0.5, "f1": 0.9}
    with pytest.raises(ModelError, match="not listed"):
        update_metrics(folder, "nope.pt", {})
    load_model(folder, "policy.pt")  # the model file itself is untouched


def test_missing_manifest(saved, tmp_path):
    folder, path = saved
    other = tmp_path / "no_manifest"
    other.mkdir()
    shutil.copy(path, other / "policy.pt")
    with pytest.raises(ModelError, match="no manifest.json"):
        load_model(other, "policy.pt")


def test_unlisted_file(saved):
    folder, path = saved
    shutil.copy(path, folder / "copy.pt")
    with pytest.raises(ModelError, match="not listed"):
        load_model(folder, "copy.pt")


def test_missing_file(saved):
    folder, path = saved
    path.unlink()
    with pytest.raises(ModelError, match="missing"):
        load_model(folder, "policy.pt")


def test_corrupted_file(saved):
    folder, path = saved
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 8] = bytes(b ^ 0xFF for b in data[mid : mid + 8])
    path.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="sha256"):
        load_model(folder, "policy.pt")


def test_replaced_file(saved, env):
    folder, path = saved
    torch.manual_seed(1)
    other = torch.jit.script(build_policy(env, {"hidden": 8, "layers": 1}).eval())
    other.save(str(path))
    with pytest.raises(ModelError, match="corrupt or was replaced"):
        load_model(folder, "policy.pt")


def test_wrong_kind(saved):
    folder, _ = saved
    with pytest.raises(ModelError, match="expected 'value'"):
        load_model(folder, "policy.pt", kind="value")


def test_env_description_mismatch(saved):
    folder, _ = saved
    faster = DubinsCorridor(DubinsParams(speed=2.0)).describe()
    with pytest.raises(ModelError, match="trained for environment"):
        load_model(folder, "policy.pt", env_description=faster)


def test_malformed_manifest(saved):
    folder, _ = saved
    (folder / MANIFEST).write_text("{not json")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_model(folder, "policy.pt")
    (folder / MANIFEST).write_text(json.dumps({"models": []}))
    with pytest.raises(ModelError, match="'models' mapping"):
        load_model(folder, "policy.pt")


def test_listed_file_that_is_not_torchscript(saved):
    folder, path = saved
    path.write_bytes(b"definitely not a zip archive")
    manifest = read_manifest(folder)
    manifest["models"]["policy.pt"]["sha256"] = sha256_of(path)
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ModelError, match="not a loadable TorchScript"):
        load_model(folder, "policy.pt")


def test_a_model_of_a_variant_environment_keeps_its_own_and_the_folder_keeps_the_task(saved, env):
    """A value on a richer state beside the task's policy: each is checked against its own."""
    folder, path = saved
    variant = {**env.describe(), "joints": "angles"}
    save_model(
        torch.nn.Linear(4, 1),
        folder,
        "value_variant.pt",
        kind="value",
        env_description=variant,
        config={},
        seed=0,
        metrics={},
        input_dim=5,
    )
    manifest = read_manifest(folder)
    assert manifest["env"] == env.describe()  # the folder's stays the task's
    assert manifest["models"]["value_variant.pt"]["env"] == variant
    load_model(folder, "policy.pt", env_description=env.describe())
    load_model(folder, "value_variant.pt", env_description=variant)
    with pytest.raises(ModelError, match="was trained for environment"):
        load_model(folder, "value_variant.pt", env_description=env.describe())
    with pytest.raises(ModelError, match="was trained for environment"):
        load_model(folder, "policy.pt", env_description=variant)
