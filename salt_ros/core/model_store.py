"""Shipped models: TorchScript files with a manifest (config, seed, metrics, sha256) beside them.

A model folder holds ``manifest.json`` and the files it lists. Writing goes through
:func:`save_model`, which records the file's sha256; reading goes through :func:`load_model`,
which refuses a missing, altered or mismatched file with a :class:`ModelError` that says why.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import subprocess
from importlib import resources
from pathlib import Path

import torch

MANIFEST = "manifest.json"


class ModelError(RuntimeError):
    """A model file or its manifest is missing, corrupt, or does not match what is asked for."""


def shipped_model_dir(folder: str) -> Path:
    """A folder of models shipped inside the installed package (a task's name, or ``kitchen``).

    A task's folder is ``salt_ros.tasks.get_task(name).model_dir``.
    """
    return Path(str(resources.files("salt_ros") / "models" / folder))


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _git_revision() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def read_manifest(folder: Path) -> dict:
    """The folder's manifest, or an empty one if there is none yet."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return {"models": {}}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ModelError(f"manifest {path} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("models"), dict):
        raise ModelError(f"manifest {path} has no 'models' mapping")
    return data


def save_model(
    module: torch.nn.Module,
    folder: Path,
    filename: str,
    *,
    kind: str,
    env_description: dict,
    config: dict,
    seed: int,
    metrics: dict,
    input_dim: int,
) -> Path:
    """Script ``module`` to ``folder/filename`` and record it in the manifest."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scripted = torch.jit.script(module.eval())
    path = folder / filename
    scripted.save(str(path))
    manifest = read_manifest(folder)
    # The folder's environment is the task's; a model trained on a variant of it (a state
    # with more in it) records its own, which is what loading checks it against.
    manifest.setdefault("env", env_description)
    manifest["models"][filename] = {
        "kind": kind,
        "env": env_description,
        "input_dim": input_dim,
        "sha256": sha256_of(path),
        "bytes": path.stat().st_size,
        "seed": seed,
        "config": config,
        "metrics": metrics,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "git_revision": _git_revision(),
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return path


def record_data(folder: Path, filename: str, *, kind: str, config: dict, info: dict) -> None:
    """Record a shipped data file (not a model), with its sha256, in the folder's manifest."""
    folder = Path(folder)
    path = folder / filename
    manifest = read_manifest(folder)
    manifest.setdefault("data", {})[filename] = {
        "kind": kind,
        "sha256": sha256_of(path),
        "bytes": path.stat().st_size,
        "config": config,
        "info": info,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "git_revision": _git_revision(),
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def update_metrics(folder: Path, filename: str, metrics: dict) -> None:
    """Merge evaluation metrics into a model's manifest entry."""
    manifest = read_manifest(folder)
    if filename not in manifest["models"]:
        raise ModelError(f"{filename} is not listed in {Path(folder) / MANIFEST}")
    manifest["models"][filename].setdefault("metrics", {}).update(metrics)
    (Path(folder) / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def set_calibration(folder: Path, filename: str, record: dict) -> None:
    """Record a value model's calibrated operating point in its manifest entry."""
    manifest = read_manifest(folder)
    if filename not in manifest["models"]:
        raise ModelError(f"{filename} is not listed in {Path(folder) / MANIFEST}")
    manifest["models"][filename]["calibration"] = record
    (Path(folder) / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def load_model(
    folder: Path,
    filename: str,
    *,
    kind: str | None = None,
    env_description: dict | None = None,
) -> tuple[torch.jit.ScriptModule, dict]:
    """Load a TorchScript model after checking it against its manifest entry.

    Raises ModelError if the manifest or file is missing, the sha256 differs (a corrupt or
    replaced file), the kind differs, or the environment it was trained for differs from
    ``env_description``.
    """
    folder = Path(folder)
    path = folder / filename
    if not (folder / MANIFEST).is_file():
        raise ModelError(f"no {MANIFEST} in {folder}: cannot verify {filename}")
    entry = read_manifest(folder)["models"].get(filename)
    if entry is None:
        raise ModelError(f"{filename} is not listed in {folder / MANIFEST}")
    if not path.is_file():
        raise ModelError(f"model file missing: {path}")
    digest = sha256_of(path)
    if digest != entry.get("sha256"):
        raise ModelError(
            f"{path} does not match its manifest (sha256 {digest[:12]}..., expected "
            f"{str(entry.get('sha256'))[:12]}...): the file is corrupt or was replaced"
        )
    if kind is not None and entry.get("kind") != kind:
        raise ModelError(f"{path} is a {entry.get('kind')!r} model, expected {kind!r}")
    if env_description is not None:
        trained_for = entry.get("env", read_manifest(folder).get("env"))
        if trained_for != json.loads(json.dumps(env_description)):
            raise ModelError(
                f"{path} was trained for environment {trained_for}, not {env_description}"
            )
    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as exc:  # torch raises RuntimeError or others for corrupt archives
        raise ModelError(f"{path} is not a loadable TorchScript file: {exc}") from exc
    module.eval()
    return module, entry
