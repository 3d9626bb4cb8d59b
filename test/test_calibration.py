"""Calibrated thresholds: the Clopper-Pearson bound and the choice of tau.

Protects the statement a safety engineer signs: the bound matches its closed forms and a
coverage check, and the chosen threshold is the largest grid point whose Bonferroni-corrected
bound holds, never one past it, and none when nothing holds.
"""

import math

import pytest
import torch

from salt_ros.core.calibration import calibrate, clopper_pearson_interval, clopper_pearson_upper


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
    cal = calibrate(v, failed, grid, alpha=0.01, delta=0.05)
    assert cal.tau == 0.39 and cal.failures == 0 and cal.approved == int((v <= 0.39).sum())
    assert cal.bound == pytest.approx(clopper_pearson_upper(0, cal.approved, 0.05 / 6))
    # Past it, failures enter and the bound breaks.
    assert clopper_pearson_upper(50, 950, 0.05 / 6) > 0.01
    # Nothing certified: every approved goal fails.
    none = calibrate(v, torch.ones(1000, dtype=torch.bool), grid, 0.01, 0.05)
    assert none.tau is None and none.bound == 1.0
    with pytest.raises(ValueError, match="increasing"):
        calibrate(v, failed, [0.1, 0.0], 0.01, 0.05)
    with pytest.raises(ValueError, match="finite"):
        calibrate(torch.tensor([math.nan]), torch.tensor([False]), [0.0], 0.01, 0.05)
