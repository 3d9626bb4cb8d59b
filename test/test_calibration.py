"""Calibrated thresholds: the Clopper-Pearson bound and the choice of tau.

Protects the statement a safety engineer signs: the bound matches its closed forms and a
coverage check; the chosen threshold is, with Bonferroni, the largest grid point whose corrected
bound holds and, with the fixed sequence, the last one before the first that fails (never one
past it), none when nothing holds; and the operating point read from a manifest says what it
rests on, refuses a calibration of another file, and marks an override as uncalibrated.
"""

import math

import pytest
import torch

from salt_ros.core.calibration import (
    calibrate,
    choose,
    clopper_pearson_interval,
    clopper_pearson_upper,
    make_grid,
    min_approved,
    operating_point,
)


def test_clopper_pearson_matches_its_closed_forms():
    # No failure in n: the bound solves (1 - p)^n = delta.
    for n in (1, 10, 299, 1000):
        assert clopper_pearson_upper(0, n, 0.05) == pytest.approx(1 - 0.05 ** (1 / n))
    # k = n - 1 of n: P(X <= n - 1) = 1 - p^n = delta, so p = (1 - delta)^(1 / n).
    assert clopper_pearson_upper(4, 5, 0.05) == pytest.approx(0.95 ** (1 / 5))
    assert clopper_pearson_upper(5, 5, 0.05) == 1.0
    # 299 goals without a failure certify 1 % at 95 %: the rule of three.
    assert clopper_pearson_upper(0, 299, 0.05) <= 0.01 < clopper_pearson_upper(0, 298, 0.05)
    lo, hi = clopper_pearson_interval(0, 10, 0.05)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 10))
    with pytest.raises(ValueError):
        clopper_pearson_upper(3, 2, 0.05)
    with pytest.raises(ValueError):
        clopper_pearson_upper(0, 2, 1.5)


def test_the_bound_covers_the_true_rate_at_least_as_often_as_promised():
    gen = torch.Generator().manual_seed(0)
    p, n, trials = 0.02, 200, 2000
    k = (torch.rand(trials, n, generator=gen) < p).sum(1)
    covered = sum(clopper_pearson_upper(int(x), n, 0.1) >= p for x in k)
    assert covered / trials >= 0.9


def test_tau_is_the_largest_grid_point_whose_bound_holds():
    # 1,000 goals: V = rank / 1000 - 0.5; the 100 highest values fail.
    v = torch.arange(1000).float() / 1000 - 0.5
    failed = v >= 0.4
    grid = [-0.4, -0.2, 0.0, 0.2, 0.39, 0.45]
    cal = calibrate(v, failed, grid, alpha=0.01, delta=0.05, method="bonferroni")
    assert cal.tau == 0.39 and cal.failures == 0 and cal.approved == int((v <= 0.39).sum())
    assert cal.bound == pytest.approx(clopper_pearson_upper(0, cal.approved, 0.05 / 6))
    # Past it, failures enter and the bound breaks.
    assert clopper_pearson_upper(50, 950, 0.05 / 6) > 0.01
    # Nothing certified: every approved goal fails.
    none = calibrate(v, torch.ones(1000, dtype=torch.bool), grid, 0.01, 0.05, "bonferroni")
    assert none.tau is None and none.bound == 1.0
    with pytest.raises(ValueError, match="increasing"):
        calibrate(v, failed, [0.1, 0.0], 0.01, 0.05)
    with pytest.raises(ValueError, match="finite"):
        calibrate(torch.tensor([math.nan]), torch.tensor([False]), [0.0], 0.01, 0.05)


def test_the_fewest_approvals_that_can_certify():
    assert min_approved(0.01, 0.05) == 299 and min_approved(0.05, 0.05) == 59
    assert make_grid(-0.1, 0.0, 0.025) == [-0.1, -0.075, -0.05, -0.025, 0.0]
    with pytest.raises(ValueError):
        make_grid(0.0, -1.0, 0.1)


def test_the_fixed_sequence_starts_where_it_can_certify_and_stops_at_the_first_failure():
    grid = [0.0, 1.0, 2.0, 3.0, 4.0]
    # 100 approved cannot certify 1 %: the sequence starts at 1.0 (299 approved, none failed).
    counts = [(100, 0), (299, 0), (600, 1), (700, 9), (3000, 0)]
    cal = choose(counts, grid, 0.01, 0.05, total=5000)
    assert cal.tau == 2.0 and (cal.approved, cal.failures, cal.tested) == (600, 1, 3)
    assert cal.bound == pytest.approx(clopper_pearson_upper(1, 600, 0.05))
    # 4.0 would pass on its own, but the sequence stopped at 3.0 (9 of 700 fail).
    assert clopper_pearson_upper(0, 3000, 0.05) <= 0.01
    # Bonferroni tests every point at delta / 5: it takes 4.0, and refuses 2.0's 1 of 600.
    bon = choose(counts, grid, 0.01, 0.05, "bonferroni")
    assert bon.tau == 4.0 and clopper_pearson_upper(1, 600, 0.01) > 0.01
    # A failure at the first testable point certifies nothing.
    none = choose([(100, 0), (400, 4), (3000, 0)], grid[:3], 0.01, 0.05)
    assert none.tau is None and not none.certified and none.bound == 1.0
    with pytest.raises(ValueError, match="one count per threshold"):
        choose(counts[:2], grid, 0.01, 0.05)
    with pytest.raises(ValueError, match="unknown method"):
        choose(counts, grid, 0.01, 0.05, "pick_the_best")


def record(**over):
    rec = {
        "approve_threshold": -0.03,
        "suggest_threshold": -0.1,
        "alpha": 0.01,
        "delta": 0.05,
        "approve_n": 20000,
        "suggest_made": 900,
        "value_sha256": "abc",
    }
    return rec | over


def test_the_operating_point_comes_from_the_manifest_and_says_what_it_rests_on():
    op = operating_point({"sha256": "abc", "calibration": record()})
    assert (op.approve, op.suggest, op.calibrated) == (-0.03, -0.1, True)
    assert op.text == (
        "calibrated: failure <= 1 % at 95 %, approve V <= -0.03 (n = 20000); "
        "suggest V <= -0.1 (n = 900)"
    )
    none = operating_point({"sha256": "abc", "calibration": record(suggest_threshold=None)})
    assert none.suggest == -math.inf and "nothing suggested" in none.text
    bare = operating_point({"sha256": "abc"})
    assert (bare.approve, bare.suggest, bare.calibrated) == (0.0, 0.0, False)
    assert bare.text.startswith("uncalibrated")
    forced = operating_point({"sha256": "abc", "calibration": record()}, override=-0.2)
    assert (forced.approve, forced.suggest, forced.calibrated) == (-0.2, -0.2, False)
    assert "does not hold" in forced.text
    with pytest.raises(ValueError, match="another value file"):
        operating_point({"sha256": "def", "calibration": record()})
    with pytest.raises(ValueError, match="finite"):
        operating_point({"sha256": "abc"}, override=math.inf)
