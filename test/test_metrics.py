"""Confusion rates and F1 on hand-built vectors.

Protects the numbers every table reports: TSR/TFR/FSR/FFR and F1 on hand-built vectors, exact
messages, and the calibrated threshold's budget of false successes counted exactly.
"""

from __future__ import annotations

import math

import pytest
import torch

from salt_ros.core.metrics import Confusion, confusion, flag_rates, value_confusion

T, F = True, False
PRED = torch.tensor([T, T, T, F, F, F, T, F, T, F])
TRUE = torch.tensor([T, F, T, F, T, F, T, F, F, F])
# pairs: TS at 0, 2, 6 (3); FS at 1, 8 (2); FF at 4 (1); TF at 3, 5, 7, 9 (4)


def test_confusion_hand_counts():
    c = confusion(PRED, TRUE)
    assert c.n == 10
    assert (c.tsr, c.tfr, c.fsr, c.ffr) == pytest.approx((30.0, 40.0, 20.0, 10.0))
    assert c.tsr + c.tfr + c.fsr + c.ffr == pytest.approx(100.0)
    # F1 = TSR / (TSR + (FSR + FFR) / 2) = 30 / 45, which is 2TP / (2TP + FP + FN) = 6 / 9
    assert c.f1 == pytest.approx(2.0 / 3.0)
    assert c.accuracy == pytest.approx(0.7)
    d = c.as_dict()
    assert d["f1"] == pytest.approx(2.0 / 3.0) and d["accuracy"] == pytest.approx(0.7)
    assert d["n"] == 10 and d["fsr"] == pytest.approx(20.0)


def test_confusion_accepts_int_and_float_flags():
    c = confusion(PRED.int(), TRUE.float())
    assert (c.tsr, c.tfr, c.fsr, c.ffr) == pytest.approx((30.0, 40.0, 20.0, 10.0))


def test_perfect_and_degenerate_f1():
    assert confusion(TRUE, TRUE).f1 == 1.0
    assert confusion(TRUE, TRUE).fsr == 0.0
    nothing = torch.zeros(4, dtype=torch.bool)
    c = confusion(nothing, nothing)
    assert c.tfr == 100.0 and c.f1 == 0.0 and c.accuracy == 1.0
    assert confusion(~TRUE, TRUE).f1 == 0.0
    assert Confusion(tsr=10.0, tfr=0.0, fsr=20.0, ffr=0.0, n=5).f1 == pytest.approx(0.5)


def test_value_confusion_uses_v_le_zero():
    values = torch.tensor([-1.0, 0.0, 1e-6, 2.0])
    actual = torch.tensor([T, F, T, F])
    c = value_confusion(values, actual)
    # predicted success: [T, T, F, F] -> TS 1, FS 1, FF 1, TF 1
    assert (c.tsr, c.tfr, c.fsr, c.ffr) == pytest.approx((25.0, 25.0, 25.0, 25.0))


def test_confusion_errors():
    with pytest.raises(ValueError, match="zero points"):
        confusion(torch.zeros(0, dtype=torch.bool), torch.zeros(0, dtype=torch.bool))
    with pytest.raises(ValueError, match="shape mismatch"):
        confusion(torch.zeros(3, dtype=torch.bool), torch.zeros(4, dtype=torch.bool))


def test_calibrated_threshold_meets_the_fsr_budget_and_is_the_largest_that_does():
    from salt_ros.core.metrics import calibrate_threshold

    v = torch.tensor([-0.5, -0.3, -0.2, -0.1, 0.1, 0.2])
    ok = torch.tensor([True, False, True, False, False, True])
    assert calibrate_threshold(v, ok, 50.0) == 0.0  # V <= 0 already gives FSR 2/6 < 50 %
    tau = calibrate_threshold(v, ok, 0.0)
    assert tau < -0.3 and tau > -0.5  # just below the most negative failure
    assert confusion(v <= tau, ok).fsr == 0.0
    tau = calibrate_threshold(v, ok, 20.0)  # one false success of six allowed
    assert -0.2 < tau < -0.1
    assert confusion(v <= tau, ok).fsr == pytest.approx(100 / 6)


def test_confusion_of_nothing_is_refused_by_name():
    with pytest.raises(ValueError) as err:
        confusion(torch.zeros(0, dtype=torch.bool), torch.zeros(0, dtype=torch.bool))
    assert str(err.value) == "confusion of zero points is undefined"


def test_calibrated_threshold_counts_the_allowed_false_successes_exactly():
    from salt_ros.core.metrics import calibrate_threshold

    # 100 points, 1 % allowed: exactly one false success may stay.
    v = torch.linspace(-1.0, 0.98, 100)
    ok = torch.ones(100, dtype=torch.bool)
    ok[[10, 20]] = False  # failures at V = -0.8 and -0.6
    tau = calibrate_threshold(v, ok, 1.0)
    assert float(v[10]) < tau < float(v[20])
    # Failures only above 0: the threshold stays at 0, never above it.
    v = torch.tensor([-0.5, 0.6, 0.7])
    ok = torch.tensor([True, False, False])
    assert calibrate_threshold(v, ok, 0.0) == 0.0


def test_flag_rates_reproduce_the_papers_f1_column():
    # The paper's Ensemble row (navigation): TNR 65.97, FPR 12.31, FNR 19.80 -> F1 0.80.
    # 10,000 pairs in those proportions (TPR is the rest: 1.92 %).
    counts = {"tnr": 6597, "fpr": 1231, "fnr": 1980, "tpr": 192}
    flags = torch.cat(
        [torch.zeros(6597), torch.ones(1231), torch.zeros(1980), torch.ones(192)]
    ).bool()
    success = torch.cat(
        [torch.ones(6597), torch.ones(1231), torch.zeros(1980), torch.zeros(192)]
    ).bool()
    r = flag_rates(flags, success)
    for k, c in counts.items():
        assert r[k] == pytest.approx(c / 100.0)
    assert r["f1"] == pytest.approx(65.97 / (65.97 + (12.31 + 19.80) / 2))
    assert round(r["f1"], 2) == 0.80
    assert r["recall"] == pytest.approx(192 / (192 + 1980))
    assert r["precision"] == pytest.approx(192 / (192 + 1231))
    assert r["n"] == 10_000


def test_trivial_monitors_have_the_base_rate_f1_and_undefined_ratios():
    success = torch.tensor([True] * 9 + [False])
    never = flag_rates(torch.zeros(10, dtype=torch.bool), success)
    assert never["tnr"] == 90.0 and never["fnr"] == 10.0 and never["tpr"] == 0.0
    assert never["f1"] == pytest.approx(90 / 95)  # looks good on the base rate alone ...
    assert never["recall"] == 0.0  # ... and the recall says why
    assert math.isnan(never["precision"])  # it never flags
    always = flag_rates(torch.ones(10, dtype=torch.bool), success)
    assert always["f1"] == 0.0 and always["recall"] == 1.0 and always["precision"] == 0.1
    assert math.isnan(flag_rates(torch.zeros(3, dtype=torch.bool), torch.ones(3).bool())["recall"])


def test_flag_rates_ratios_are_defined_for_rates_below_one_percent():
    # 1 failure in 1,000 pairs, flagged: TPR 0.1 % and FNR 0; recall is 1, not undefined.
    success = torch.ones(1000, dtype=torch.bool)
    success[0] = False
    r = flag_rates(~success, success)
    assert r["tpr"] == pytest.approx(0.1) and r["recall"] == 1.0 and r["precision"] == 1.0


def test_wilson_interval_against_a_closed_form_and_its_edges():
    from salt_ros.core.metrics import wilson

    lo, hi = wilson(14, 232)  # 14 / 232: 0.0362 .. 0.0988 (Wilson 1927, z = 1.96)
    assert lo == pytest.approx(0.0362, abs=5e-4) and hi == pytest.approx(0.0988, abs=5e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0  # clipped, never past the unit
    assert wilson(5, 5)[1] == 1.0  # unclipped, rounding gives 1.0000000000000002
    assert wilson(0, 10)[1] == pytest.approx(0.2775, abs=5e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))
