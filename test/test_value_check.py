"""The value check: value files on the same fresh uniform pairs, with rollout truth.

Protects the table issue 24 reports: every file is scored on the same pairs, drawn from a seed
block no training or selection uses, with Table I's rates and the error near the zero level.
"""

import pytest
import torch

from salt_ros.core.config import load_config
from salt_ros.core.seeds import block
from salt_ros.evaluation import value_check


def test_every_value_file_is_scored_on_the_same_fresh_pairs():
    cfg = load_config("params/nav_offline.yaml")
    res = value_check.check(cfg, ["value.pt", "value_rarl.pt"], pairs=400, seeds=2, band=0.1)
    assert res["pairs"] == 800 and set(res["rows"]) == {"value.pt", "value_rarl.pt"}
    for r in res["rows"].values():
        assert r["n"] == 800
        assert r["tsr"] + r["tfr"] + r["fsr"] + r["ffr"] == pytest.approx(100.0)
        assert 0.9 < r["f1"] <= 1.0 and 0 <= r["near_sign_error"] <= 1
        assert 0 < r["near_pairs"] < 800
    # the same success share under both: one set of rollouts for every file
    ok = {round(r["tsr"] + r["ffr"], 6) for r in res["rows"].values()}
    assert len(ok) == 1 and abs(ok.pop() - res["succeed_pct"]) < 1e-4
    text = value_check.format_table(res)
    assert "`value.pt`" in text and "abs(V) < 0.1" in text


def test_the_check_draws_from_its_own_seed_block():
    b = block("value_check")
    assert b.kind == "generator" and b.at(0, 0) == 40_000
    s = torch.Generator().manual_seed(b.at(0, 0))
    v = torch.Generator().manual_seed(block("validation_sets").at(0, 0))
    assert not torch.equal(torch.rand(5, generator=s), torch.rand(5, generator=v))
