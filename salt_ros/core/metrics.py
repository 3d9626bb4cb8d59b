"""Confusion rates of a value function used as a success predictor, and F1 (success positive).

Naming follows the paper's Table I: TSR (predicted success, and it succeeds), TFR (predicted
failure, and it fails), FSR (predicted success, but it fails: the dangerous error) and FFR
(predicted failure, but it would have succeeded), each as a percentage of all points.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch


@dataclass(frozen=True)
class Confusion:
    """Percentages of all points in each cell, and F1 with success as the positive class."""

    tsr: float
    tfr: float
    fsr: float
    ffr: float
    n: int

    @property
    def f1(self) -> float:
        """TSR / (TSR + (FSR + FFR) / 2); 0 when nothing is predicted or actually a success."""
        denom = self.tsr + 0.5 * (self.fsr + self.ffr)
        return self.tsr / denom if denom > 0 else 0.0

    @property
    def accuracy(self) -> float:
        """Fraction of points classified correctly."""
        return (self.tsr + self.tfr) / 100.0

    def as_dict(self) -> dict:
        """Plain mapping with F1 and accuracy included, for reports and manifests."""
        return {**asdict(self), "f1": self.f1, "accuracy": self.accuracy}


def confusion(predicted_success: torch.Tensor, actual_success: torch.Tensor) -> Confusion:
    """Confusion rates from two boolean tensors of the same shape."""
    if predicted_success.shape != actual_success.shape:
        raise ValueError(
            f"shape mismatch: {tuple(predicted_success.shape)} predictions, "
            f"{tuple(actual_success.shape)} truths"
        )
    p = predicted_success.reshape(-1).bool()
    a = actual_success.reshape(-1).bool()
    n = p.numel()
    if n == 0:
        raise ValueError("confusion of zero points is undefined")

    def pct(mask: torch.Tensor) -> float:
        return 100.0 * float(mask.sum()) / n

    return Confusion(tsr=pct(p & a), tfr=pct(~p & ~a), fsr=pct(p & ~a), ffr=pct(~p & a), n=n)


def flag_rates(flags: torch.Tensor, actual_success: torch.Tensor) -> dict:
    """A runtime monitor's rates, the paper's Table II (a raised flag is the positive class).

    TNR: no flag, success; TPR: flag, failure; FPR: flag, success; FNR: no flag, failure; each
    in percent of all pairs. F1 = TNR / (TNR + (FPR + FNR) / 2), the formula behind the paper's
    column (it is Table I's F1 with "no flag" as predicted success). Failure recall
    TPR / (TPR + FNR) and flag precision TPR / (TPR + FPR) are NaN when undefined (no failures,
    no flags), so that no row can look good on the base rate alone.
    """
    c = confusion(~flags.reshape(-1).bool(), actual_success)
    caught, missed, false = c.tfr, c.fsr, c.ffr

    def ratio(a: float, b: float) -> float:
        return a / (a + b) if a + b > 0 else float("nan")

    return {
        "tnr": c.tsr,
        "tpr": caught,
        "fpr": false,
        "fnr": missed,
        "f1": c.f1,
        "recall": ratio(caught, missed),
        "precision": ratio(caught, false),
        "n": c.n,
    }


def value_confusion(values: torch.Tensor, actual_success: torch.Tensor) -> Confusion:
    """Confusion of the rule "V <= 0 predicts success" against rollout ground truth."""
    return confusion(values <= 0, actual_success)


def calibrate_threshold(
    values: torch.Tensor, actual_success: torch.Tensor, max_fsr_pct: float
) -> float:
    """Largest threshold tau <= 0 for which "V <= tau" keeps FSR at or below ``max_fsr_pct``.

    Meant for held-out data: the returned tau is then used, unchanged, on other points. A
    lower tau makes the monitor more conservative (fewer false successes, more false failures).
    """
    v = values.reshape(-1).double()
    fail_v = torch.sort(v[~actual_success.reshape(-1).bool()]).values
    allowed = int(max_fsr_pct / 100.0 * v.numel())  # false successes we may keep
    if fail_v.numel() <= allowed:
        return 0.0
    # Predicted safe means V <= tau: tau must lie below the (allowed + 1)-th smallest failure.
    bound = float(fail_v[allowed])
    tau = min(0.0, bound)
    if tau == bound:
        tau = float(torch.nextafter(torch.tensor(bound), torch.tensor(-float("inf"))))
    return tau


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n (95 % by default), clipped to [0, 1].

    (nan, nan) for n = 0. Clipping only removes rounding: the interval lies in [0, 1].
    """
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)
