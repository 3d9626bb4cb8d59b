"""Loading of the offline YAML configs in ``params/``, with ``section.key=value`` overrides.

An override may only set a key that the file already has (every settable key is listed in the
config files, with its comment): a misspelt section or key is an error that names the nearest
valid key, so that a run never differs silently from what its command line says.
"""

from __future__ import annotations

import argparse
import copy
import difflib
import os
from pathlib import Path

import yaml


class ConfigError(ValueError):
    """A config file is missing, malformed, or an override does not parse."""


def load_config(path: str | Path, overrides: list[str] | None = None) -> dict:
    """Read a YAML mapping and apply ``a.b.c=value`` overrides (values parsed as YAML)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        cfg = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {p} is not valid YAML: {exc}") from exc
    if not isinstance(cfg, dict):
        raise ConfigError(f"config file {p} must hold a mapping at the top level")
    return apply_overrides(cfg, overrides or [])


def dotted_keys(cfg: dict, prefix: str = "") -> list[str]:
    """Every key of a nested mapping, sections included, as ``a.b.c``."""
    out = []
    for k, v in cfg.items():
        name = f"{prefix}{k}"
        out.append(name)
        if isinstance(v, dict):
            out += dotted_keys(v, name + ".")
    return out


def _unknown(item: str, key: str, cfg: dict) -> ConfigError:
    depth = key.count(".")
    same = [k for k in dotted_keys(cfg) if k.count(".") == depth] or dotted_keys(cfg)
    near = difflib.get_close_matches(key, same, n=1, cutoff=0.0)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return ConfigError(f"override {item!r}: unknown key {key!r}{hint}")


def apply_overrides(cfg: dict, overrides: list[str]) -> dict:
    """Return a copy of cfg with each ``dotted.key=value`` override set (keys must exist)."""
    out = copy.deepcopy(cfg)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like section.key=value")
        key, raw = item.split("=", 1)
        parts = key.split(".")
        node = out
        for i, part in enumerate(parts[:-1]):
            if part not in node:
                raise _unknown(item, ".".join(parts[: i + 1]), cfg)
            if not isinstance(node[part], dict):
                raise ConfigError(f"override {item!r}: {part!r} is not a section")
            node = node[part]
        if parts[-1] not in node:
            raise _unknown(item, key, cfg)
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"override {item!r}: value is not valid YAML: {exc}") from exc
    return out


DEFAULT_CONFIG = "params/nav_offline.yaml"


def stage_parser(doc: str | None) -> argparse.ArgumentParser:
    """Argument parser every offline stage shares: ``--config`` and ``--set`` overrides."""
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0])
    ap.add_argument("--config", default=DEFAULT_CONFIG, help="YAML config (params/)")
    ap.add_argument(
        "--set",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY=VALUE",
        help="overrides, section.key=value (repeatable; several after one --set)",
    )
    ap.add_argument(
        "--ray-address",
        metavar="HOST:PORT",
        help="run the simulator rollouts on this Ray cluster (sets RAY_ADDRESS; default: "
        "RAY_ADDRESS if set, else a local Ray)",
    )
    return ap


def load_stage_config(args: argparse.Namespace) -> dict:
    """Load the config named by parsed stage arguments and apply its ``threads`` setting.

    ``--ray-address`` goes to the environment, where the rollout pool reads it.
    """
    import torch

    if getattr(args, "ray_address", None):
        os.environ["RAY_ADDRESS"] = args.ray_address
    cfg = load_config(args.config, args.set)
    from salt_ros.core.seeds import check_config

    check_config(cfg)  # no stage may draw another stage's seeds
    if "threads" in cfg:
        torch.set_num_threads(int(cfg["threads"]))
    return cfg


def deployment_config(cfg: dict) -> dict:
    """The config with its ``deployment`` section's overrides merged in, section by section.

    The manipulation task deploys on starts wider than its demonstrations'; Table II, Fig. 6,
    calibration and the deployment value read the config through this, the demonstrations and
    behaviour cloning without it. A config without the section is returned unchanged (a copy).
    """
    out = copy.deepcopy(cfg)
    for section, values in cfg.get("deployment", {}).items():
        if isinstance(values, dict):
            if not isinstance(out.get(section, {}), dict):
                raise ConfigError(f"deployment.{section}: {section!r} is not a section")
            out[section] = {**out.get(section, {}), **values}
        else:
            out[section] = values
    return out
