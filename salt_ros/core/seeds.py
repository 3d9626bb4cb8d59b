"""Every seed range a stage draws from, in one registry, so that no two stages share data.

Two kinds of seeds exist:

- **episode** seeds: the simulator's ``reset(seed)`` (the tabletop), one per episode; a stage
  that reads its base from its config section names the key (``config``), and
  :func:`check_config` refuses a config whose base leaves the stage's block.
- **generator** seeds: ``torch.Generator().manual_seed(seed)`` of an evaluation draw (uniform
  pairs, validation sets, calibration draws). Training runs seed their own generators with
  small seeds (``TRAINING``: 0 .. 9,999), which no evaluation block may use.

A block with a ``stride`` holds one sub-block per protocol seed ``k`` (Table I's candidates,
Table II's episodes): ``block.at(k, i)`` is episode ``i`` of seed ``k``. ``test/test_seeds.py``
checks that the blocks of each kind are disjoint and that the shipped configs stay inside them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SeedBlock:
    """Seeds ``start .. start + size - 1`` of one stage; ``stride``: per protocol seed."""

    name: str
    kind: str  # "episode" or "generator"
    start: int
    size: int
    what: str
    stride: int = 0
    config: str = ""  # the config key ("section.key") that holds this block's base, if any

    @property
    def stop(self) -> int:
        """One past the last seed."""
        return self.start + self.size

    def at(self, k: int = 0, i: int = 0) -> int:
        """Seed ``i`` of protocol seed ``k`` (``k`` only for a block with a stride)."""
        width = self.stride or self.size
        if not 0 <= i < width:
            raise ValueError(f"{self.name}: index {i} outside 0 .. {width - 1}")
        if k and not self.stride:
            raise ValueError(f"{self.name} has no per-seed sub-blocks (k = {k})")
        seed = self.start + k * self.stride + i
        if not self.start <= seed < self.stop or k < 0:
            raise ValueError(f"{self.name}: protocol seed {k} is outside its block")
        return seed


TRAINING = SeedBlock("training", "generator", 0, 10_000, "training runs' own seeds (cfg.seed)")

_BLOCKS = [
    # Episode seeds of the tabletop (sim.reset).
    SeedBlock(
        "demos", "episode", 1_000_000, 1_000_000, "expert demonstrations", config="demos.seed_base"
    ),
    SeedBlock(
        "bc_selection",
        "episode",
        2_000_000,
        1_000_000,
        "BC checkpoint rollouts",
        config="bc_eval.seed_base",
    ),
    SeedBlock(
        "bc_final",
        "episode",
        3_000_000,
        1_000_000,
        "BC final per-object rollouts",
        config="bc_eval.final_seed_base",
    ),
    SeedBlock(
        "value",
        "episode",
        4_000_000,
        500_000,
        "the value's training episodes",
        config="value.seed_base",
    ),
    SeedBlock(
        "value_deployment",
        "episode",
        4_500_000,
        500_000,
        "the deployment value's training episodes",
        config="deployment.value.seed_base",
    ),
    SeedBlock(
        "episodes",
        "episode",
        5_000_000,
        500_000,
        "the recorded deployment episodes (value study, Table II's store protocol)",
        config="episodes.seed_base",
    ),
    SeedBlock(
        "probe",
        "episode",
        5_600_000,
        100_000,
        "the value study's null-space probe",
        config="study.probe_seed_base",
    ),
    SeedBlock(
        "sensitivity",
        "episode",
        5_700_000,
        100_000,
        "the start-sensitivity probe",
        config="sensitivity.seed_base",
    ),
    SeedBlock(
        "fig6",
        "episode",
        9_000_000,
        300_000,
        "Fig. 6 states (initial goal k: 100,000 k)",
        stride=100_000,
        config="fig6.seed_base",
    ),
    SeedBlock(
        "table1",
        "episode",
        10_000_000,
        190_000_000,
        "Table I candidate starts (seed k: 10,000,000 (k + 1))",
        stride=10_000_000,
    ),
    SeedBlock(
        "table2",
        "episode",
        200_000_000,
        100_000_000,
        "Table II fresh episodes (seed k: 200,000,000 + 1,000,000 k)",
        stride=1_000_000,
    ),
    SeedBlock(
        "calibration_episodes",
        "episode",
        300_000_000,
        4_000_000,
        "calibration and its test (approve, suggest, test, test_suggest)",
        stride=1_000_000,
    ),
    # Generator seeds of evaluation draws.
    TRAINING,
    SeedBlock(
        "validation_sets",
        "generator",
        10_000,
        10_000,
        "held-out uniform validation sets (10,000 + training seed)",
    ),
    SeedBlock(
        "table2_draws",
        "generator",
        20_000,
        10_000,
        "Table II pairs (batched) and goals (tabletop), seed k: 20,000 + k",
    ),
    SeedBlock(
        "rewardsum_draws",
        "generator",
        30_000,
        1,
        "RewardSum's training draws (30,000 + its seed: seed 0 only, the next are calibration's)",
    ),
    SeedBlock(
        "calibration_draws",
        "generator",
        30_001,
        4,
        "navigation calibration: approve, suggest, test, test_suggest",
    ),
    SeedBlock(
        "value_check",
        "generator",
        40_000,
        10,
        "the value check's fresh uniform pairs (seed k: 40,000 + k), never trained or chosen on",
    ),
]

REGISTRY: dict[str, SeedBlock] = {b.name: b for b in _BLOCKS}

#: Calibration's four draws, in the order of both its blocks.
CALIBRATION_DRAWS = ("approve", "suggest", "test", "test_suggest")


def block(name: str) -> SeedBlock:
    """The registered block ``name``."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"no seed block {name!r}; registered: {sorted(REGISTRY)}") from None


def overlaps() -> list[tuple[str, str]]:
    """Pairs of blocks of the same kind whose ranges intersect (none, in a sound registry)."""
    out = []
    for i, a in enumerate(_BLOCKS):
        for b in _BLOCKS[i + 1 :]:
            if a.kind == b.kind and a.start < b.stop and b.start < a.stop:
                out.append((a.name, b.name))
    return out


def _get(cfg: dict, dotted: str):
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def check_config(cfg: dict) -> None:
    """Refuse a config whose seed bases leave their stages' blocks (ValueError, with why).

    ``cfg`` is the config as loaded (its ``deployment`` section's bases under their own keys),
    not the merged deployment config, where the deployment value's base replaces the value's.
    """
    errors = []
    for b in _BLOCKS:
        if not b.config:
            continue
        value = _get(cfg, b.config)
        if value is None:
            continue
        base = int(value)
        if not b.start <= base < b.stop:
            errors.append(
                f"{b.config} = {base:,} is outside the {b.name} block "
                f"{b.start:,} .. {b.stop - 1:,} ({b.what}; salt_ros/core/seeds.py)"
            )
    if errors:
        raise ValueError("; ".join(errors))
