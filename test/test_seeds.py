"""One seed registry: its blocks are disjoint, the shipped configs stay inside them, and the
stages draw from it (no seed base is written anywhere else).
"""

import re
from pathlib import Path

import pytest

from salt_ros.core import seeds
from salt_ros.core.config import deployment_config, load_config

ROOT = Path(__file__).resolve().parents[1]


def test_no_two_blocks_of_a_kind_overlap():
    assert seeds.overlaps() == []
    # and the check can fail: a block placed inside another is reported
    extra = seeds.SeedBlock("x", "episode", 4_100_000, 10, "a test block")
    seeds._BLOCKS.append(extra)
    try:
        assert seeds.overlaps() == [("value", "x")]
    finally:
        seeds._BLOCKS.remove(extra)


@pytest.mark.parametrize("name", ["nav_offline.yaml", "manip_offline.yaml"])
def test_the_shipped_configs_stay_inside_their_blocks(name):
    cfg = load_config(ROOT / "params" / name)
    seeds.check_config(cfg)  # the deployment section's bases under their own keys
    if "deployment" in cfg:
        dep = deployment_config(cfg)
        assert dep["value"]["seed_base"] == seeds.block("value_deployment").start


def test_a_seed_base_in_another_stages_block_is_refused():
    cfg = load_config(ROOT / "params" / "manip_offline.yaml")
    cfg["episodes"]["seed_base"] = seeds.block("value").start  # the value's training seeds
    with pytest.raises(ValueError, match="episodes.seed_base = 4,000,000 is outside"):
        seeds.check_config(cfg)


def test_sub_blocks_and_bounds():
    t1, t2 = seeds.block("table1"), seeds.block("table2")
    assert t1.at(0, 0) == 10_000_000 and t1.at(3, 7) == 40_000_007  # 10,000,000 (k + 1) + i
    assert t2.at(2, 5) == 202_000_005
    with pytest.raises(ValueError):
        t2.at(0, 1_000_000)  # past its sub-block
    with pytest.raises(ValueError):
        t1.at(19, 0)  # past the block: Table II's
    with pytest.raises(ValueError):
        seeds.block("rewardsum_draws").at(0, 1)  # 30,001 is calibration's
    with pytest.raises(KeyError, match="no seed block"):
        seeds.block("nope")


def test_the_stages_use_the_registry():
    from salt_ros.evaluation import calibrate, fig6, table2

    assert table2.POOL_SEED_BASE == seeds.block("table2").start
    assert table2.SEED_OFFSET == seeds.block("table2_draws").start
    assert set(calibrate.BATCHED_SEEDS.values()) == set(
        range(seeds.block("calibration_draws").start, seeds.block("calibration_draws").stop)
    )
    assert calibrate.POOL_SEEDS["test"] == seeds.block("calibration_episodes").at(2, 0)
    assert fig6.GOAL_STRIDE == seeds.block("fig6").stride
    # No seed base written as a literal outside the registry (times in ns are not seeds).
    literal = re.compile(r"\b\d{1,3}_000_000\b|manual_seed\(\s*\d+_\d{3}\s*[+)]")
    found = []
    for path in (ROOT / "salt_ros").rglob("*.py"):
        if path.name == "seeds.py":
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if literal.search(code) and "1_000_000_000" not in code:
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert found == []
