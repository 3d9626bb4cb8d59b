"""Calibrated thresholds: the Clopper-Pearson bound and the choice of tau.

Protects the statement a safety engineer signs: the bound matches its closed forms and a
coverage check; the chosen threshold is, with Bonferroni, the largest grid point whose corrected
bound holds and, with the fixed sequence, the last one before the first that fails (never one
past it), none when nothing holds; and the operating point read from a manifest says what it
rests on, refuses a calibration of another file, and marks an override as uncalibrated.
Boundaries are pinned: delta and alpha exactly 0 or 1 are refused with their own message, n = 0
gives the trivial bound, a bound exactly at alpha certifies, a failure exactly at tau counts,
and the record written into a manifest carries every field.
"""

import math
import re

import numpy as np
import pytest
import torch
from scipy.stats import beta

from salt_ros.core import calibration
from salt_ros.core.calibration import (
    calibrate,
    choose,
    clopper_pearson_interval,
    clopper_pearson_upper,
    make_grid,
    min_approved,
    operating_point,
    sequence_stopped,
)


def exactly(message):
    """A pytest.raises pattern that matches this message and nothing longer or shorter."""
    return f"^{re.escape(message)}$"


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
        "calibrated: failure <= 1 % for approvals and for suggestions, each at 95 % "
        "confidence, both at 90 %, approve V <= -0.03 (n = 20000); "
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


def test_the_bound_refuses_levels_and_counts_outside_its_range_and_takes_n_zero():
    # Exactly 0 and exactly 1 are outside (0, 1): at 0 the bound would be 1, at 1 it would be 0.
    for delta in (0.0, 1.0):
        with pytest.raises(ValueError, match=exactly(f"delta must be in (0, 1), got {delta}")):
            clopper_pearson_upper(0, 10, delta)
    with pytest.raises(ValueError, match=exactly("need 0 <= failures <= n, got 3 of 2")):
        clopper_pearson_upper(3, 2, 0.05)
    with pytest.raises(ValueError, match=exactly("need 0 <= failures <= n, got -1 of 2")):
        clopper_pearson_upper(-1, 2, 0.05)
    # No goal at all says nothing: the bound is the trivial 1 (failures = n = 0), not an error.
    assert clopper_pearson_upper(0, 0, 0.05) == 1.0
    # One goal, no failure, delta 0.1: (1 - p)^1 = 0.1, p = 0.9.
    assert clopper_pearson_upper(0, 1, 0.1) == pytest.approx(0.9)
    # The general case is the beta quantile, straight from scipy.
    assert clopper_pearson_upper(3, 10, 0.05) == pytest.approx(beta.ppf(0.95, 4, 7))


def test_the_two_sided_interval_matches_its_closed_forms_at_both_ends():
    # 1 failure in 10: P(X >= 1) = 1 - (1 - p)^10 = delta / 2 gives the lower end.
    lo, hi = clopper_pearson_interval(1, 10, 0.05)
    assert lo == pytest.approx(1 - 0.975 ** (1 / 10))
    assert hi == pytest.approx(beta.ppf(0.975, 2, 9))
    # 9 of 10: P(X <= 9) = 1 - p^10 = delta / 2 gives the upper end.
    lo, hi = clopper_pearson_interval(9, 10, 0.05)
    assert lo == pytest.approx(beta.ppf(0.025, 9, 2))
    assert hi == pytest.approx(0.975 ** (1 / 10))
    # All 10 fail: P(X >= 10) = p^10 = delta / 2; the upper end is 1.
    lo, hi = clopper_pearson_interval(10, 10, 0.05)
    assert lo == pytest.approx(0.025 ** (1 / 10)) and hi == 1.0
    # A middle count against scipy's quantiles.
    lo, hi = clopper_pearson_interval(3, 10, 0.1)
    assert (lo, hi) == (pytest.approx(beta.ppf(0.05, 3, 8)), pytest.approx(beta.ppf(0.95, 4, 7)))


def test_the_fewest_approvals_at_the_edges_of_the_log_form(monkeypatch):
    # alpha 0.9 at delta 0.1: one goal without a failure has bound exactly 0.9, so one suffices.
    assert min_approved(0.9, 0.1) == 1
    # alpha set to the bound of 10 goals without a failure: 10 certify it (bound <= alpha).
    assert min_approved(clopper_pearson_upper(0, 10, 0.1), 0.1) == 10
    # alpha 0.95 at delta 1e-6: 1 - 1e-6^(1/5) = 0.937 <= 0.95 < 1 - 1e-6^(1/4) = 0.968.
    assert min_approved(0.95, 1e-6) == 5
    # The log form is the start, never more than one short: the bound is evaluated at most
    # twice, however many goals are needed. Just below 0.5 at delta 0.5 the log form says 1
    # goal, whose bound 0.5 is too high: the loop adds one, and 2 goals give
    # 1 - sqrt(0.5) = 0.293.
    calls = []

    def counted(failures, n, delta):
        calls.append(n)
        assert len(calls) <= 2, f"min_approved counted up from {calls[0]}"
        return clopper_pearson_upper(failures, n, delta)

    monkeypatch.setattr(calibration, "clopper_pearson_upper", counted)
    assert calibration.min_approved(0.01, 0.05) == 299 and len(calls) <= 2
    calls.clear()
    assert calibration.min_approved(float(np.nextafter(0.5, 0.0)), 0.5) == 2 and calls == [1, 2]


def test_the_grid_has_exact_steps_and_refuses_an_empty_or_flat_range():
    # A third of 0.1 prints at 9 decimals, not 10.
    assert make_grid(0.0, 0.1, 0.1 / 3) == [0.0, 0.033333333, 0.066666667, 0.1]
    # stop == start is a grid of one point.
    assert make_grid(0.5, 0.5, 0.1) == [0.5]
    for start, stop, step in ((0.0, 1.0, 0.0), (0.0, 1.0, -0.1), (0.0, -1.0, 0.1)):
        message = f"need step > 0 and stop >= start, got {start}, {stop}, {step}"
        with pytest.raises(ValueError, match=exactly(message)):
            make_grid(start, stop, step)


def test_calibrate_refuses_bad_input_with_its_own_message():
    v, failed = torch.zeros(3), torch.zeros(3, dtype=torch.bool)
    grid_message = exactly("the grid must be a non-empty increasing list of thresholds")
    for grid in ([], [0.1, 0.0]):
        with pytest.raises(ValueError, match=grid_message):
            calibrate(v, failed, grid, 0.01, 0.05)
    # Exactly 0 and exactly 1 are outside (0, 1), and so is 1.5; alpha is refused before the
    # data are looked at (here outcomes of the wrong length).
    for alpha in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=exactly(f"alpha must be in (0, 1), got {alpha}")):
            calibrate(v, failed, [0.0], alpha, 0.05)
        with pytest.raises(ValueError, match=exactly(f"alpha must be in (0, 1), got {alpha}")):
            calibrate(v, failed[:2], [0.0], alpha, 0.05)
    known = exactly("unknown method 'pick_the_best'; known: fixed_sequence, bonferroni")
    with pytest.raises(ValueError, match=known):
        calibrate(v, failed, [0.0], 0.01, 0.05, "pick_the_best")
    same = exactly("values and outcomes must be finite and of the same length")
    with pytest.raises(ValueError, match=same):
        calibrate(torch.tensor([math.nan]), torch.tensor([False]), [0.0], 0.01, 0.05)
    with pytest.raises(ValueError, match=same):
        calibrate(torch.zeros(3), torch.zeros(2, dtype=torch.bool), [0.0], 0.01, 0.05)


def test_a_failure_exactly_at_the_threshold_counts_and_the_record_is_complete():
    # V = 0, 1, ..., 9; the goal at V = 9 fails. tau = 9 approves all ten (V <= tau), and
    # the failure at V = tau is one of them: bound = beta.ppf(0.95, 2, 9) = 0.394 <= 0.5.
    # (min_approved(0.5, 0.05) = 5: 0.5^5 = 0.031 <= 0.05 < 0.5^4.)
    v = torch.arange(10).float()
    cal = calibrate(v, v == 9, [9.0], alpha=0.5, delta=0.05)
    chosen = {"tau": 9.0, "alpha": 0.5, "delta": 0.05, "n": 10, "approved": 10, "failures": 1}
    assert cal.as_dict() == {
        **chosen,
        "bound": pytest.approx(beta.ppf(0.95, 2, 9)),
        "grid": [9.0],
        "method": "fixed_sequence",
        "tested": 1,
    }
    # Bonferroni on a grid of two: both thresholds tested at 0.025; 4 approved with none
    # failed give 1 - 0.025^(1/4) = 0.602 > 0.5, the ten give beta.ppf(0.975, 2, 9).
    bon = calibrate(v, v == 9, [3.0, 9.0], alpha=0.5, delta=0.05, method="bonferroni")
    assert bon.as_dict() == {
        **chosen,
        "bound": pytest.approx(beta.ppf(0.975, 2, 9)),
        "grid": [3.0, 9.0],
        "method": "bonferroni",
        "tested": 2,
    }
    assert 1 - 0.025 ** (1 / 4) > 0.5


def test_choose_refuses_bad_input_and_records_nothing_when_nothing_is_certified():
    message = exactly("the grid must be a non-empty increasing list, one count per threshold")
    for counts, grid in (([], []), ([(10, 0), (20, 0)], [1.0, 0.0]), ([(10, 0)], [0.0, 1.0])):
        with pytest.raises(ValueError, match=message):
            choose(counts, grid, 0.01, 0.05)
    for alpha in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=exactly(f"alpha must be in (0, 1), got {alpha}")):
            choose([(10, 0)], [0.0], alpha, 0.05)
    known = exactly("unknown method 'pick_the_best'; known: fixed_sequence, bonferroni")
    with pytest.raises(ValueError, match=known):
        choose([(10, 0)], [0.0], 0.01, 0.05, "pick_the_best")
    # 400 approved, 4 failed: beta.ppf(0.95, 5, 397) > 0.01, the sequence stops there; no
    # total given counts no calibration draws.
    none = choose([(100, 0), (400, 4), (3000, 0)], [0.0, 1.0, 2.0], 0.01, 0.05)
    assert none.as_dict() == {
        "tau": None,
        "alpha": 0.01,
        "delta": 0.05,
        "n": 0,
        "approved": 0,
        "failures": 0,
        "bound": 1.0,
        "grid": [0.0, 1.0, 2.0],
        "method": "fixed_sequence",
        "tested": 1,
    }


def test_a_bound_exactly_at_alpha_certifies():
    # alpha is set to the bound itself (10 goals, none failed): bound <= alpha passes.
    alpha = clopper_pearson_upper(0, 10, 0.1)
    seq = choose([(10, 0)], [0.0], alpha, 0.1, total=10)
    assert (seq.tau, seq.bound, seq.tested) == (0.0, alpha, 1)
    # Bonferroni on one point tests at delta / 1 = delta: the same bound, the same pass.
    bon = choose([(10, 0)], [0.0], alpha, 0.1, "bonferroni", total=10)
    assert (bon.tau, bon.bound, bon.tested) == (0.0, alpha, 1)


def test_the_sequence_reports_whether_it_has_stopped():
    # 1 % at 95 %: 100 approved is before the start, 299 and 600 (1 failure) pass, 700 with 9
    # failures fails (beta.ppf(0.95, 10, 691) > 0.01): stopped, later thresholds are moot.
    counts = [(100, 0), (299, 0), (600, 1), (700, 9), (3000, 0)]
    assert beta.ppf(0.95, 10, 691) > 0.01 >= beta.ppf(0.95, 2, 599)
    assert sequence_stopped(counts, 0.01, 0.05) is True
    # Up to 600 every tested threshold passes: the sequence may go on.
    assert sequence_stopped(counts[:3], 0.01, 0.05) is False
    # Nothing testable yet (100 < 299): not stopped either.
    assert sequence_stopped(counts[:1], 0.01, 0.05) is False


def test_the_joint_level_is_the_calibrations_own_or_the_union_bound():
    # the calibration's own joint level (joint_delta), not the union bound (95 % here)
    op = operating_point({"sha256": "abc", "calibration": record(delta=0.025, joint_delta=0.04)})
    assert "each at 97.5 % confidence, both at 96 %" in op.text
    assert calibration.guarantee_text(0.01, 0.025, 0.04).endswith("both at 96 %")
    # without one, the union bound 1 - 2 delta, and never below 0 %
    assert calibration.guarantee_text(0.01, 0.05).endswith("both at 90 %")
    assert calibration.guarantee_text(0.01, 0.6).endswith("each at 40 % confidence, both at 0 %")


def test_the_operating_point_texts_are_exact():
    forced = operating_point({"sha256": "abc"}, override=-0.2)
    assert forced.text == (
        "uncalibrated: threshold -0.2 set by parameter, the calibrated failure bound does not hold"
    )
    bare = operating_point({"sha256": "abc", "calibration": {}})
    assert bare == calibration.OperatingPoint(
        0.0, 0.0, "uncalibrated: no calibration in the model's manifest (V <= 0)", False
    )
    # Neither threshold certified: nothing approved (-inf), nothing suggested.
    none = operating_point(
        {"sha256": "abc", "calibration": record(approve_threshold=None, suggest_threshold=None)}
    )
    assert (none.approve, none.suggest, none.calibrated) == (-math.inf, -math.inf, True)
    assert none.text == (
        "calibrated: failure <= 1 % for approvals and for suggestions, each at 95 % "
        "confidence, both at 90 %, "
        "no approval threshold certified (n = 20000): nothing approved; "
        "no suggestion threshold certified (n = 900): nothing suggested"
    )
    only = operating_point({"sha256": "abc", "calibration": record(approve_threshold=None)})
    assert (only.approve, only.suggest) == (-math.inf, -0.1)
    assert only.text == (
        "calibrated: failure <= 1 % for approvals and for suggestions, each at 95 % "
        "confidence, both at 90 %, "
        "no approval threshold certified (n = 20000): nothing approved; "
        "suggest V <= -0.1 (n = 900)"
    )


def test_a_calibration_of_another_file_names_both_hashes_to_12_characters():
    rec = record(value_sha256="0123456789abcdef")
    message = (
        "the calibration in the manifest was made for another value file (sha256 0123456789ab,"
        " the file has fedcba987654): calibrate again (python -m salt_ros.evaluation.calibrate)"
    )
    with pytest.raises(ValueError, match=exactly(message)):
        operating_point({"sha256": "fedcba9876543210", "calibration": rec})


def test_each_monitor_states_its_own_operating_point():
    """SALT's value from its manifest's calibration; a baseline at 0, whatever the override."""
    from salt_ros.safety.monitor import load_monitor
    from salt_ros.tasks import get_task

    env = get_task("nav").make_env()
    salt = load_monitor("salt", env)
    assert salt.operating_point() == calibration.operating_point(salt.info)
    assert salt.operating_point(-0.3).approve == -0.3  # a parameter's, said to be uncalibrated
    assert "uncalibrated" in salt.operating_point(-0.3).text
    for kind in ("ensemble", "rewardsum"):
        op = load_monitor(kind, env).operating_point(-0.3)
        assert (op.approve, op.suggest, op.calibrated) == (0.0, 0.0, False)
        assert op.text == f"the {kind} baseline monitor flags above 0 (uncalibrated)"
