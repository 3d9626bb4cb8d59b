"""Calibrated thresholds: a failure-rate bound that holds with a stated confidence.

The value's sign is a prediction. Calibration turns it into a statement: among the goals a
threshold tau approves (V <= tau), the failure rate is at most alpha, with confidence 1 - delta,
for goals drawn like the calibration ones (exchangeable with them: the same distribution of
states and goals, the same policy and simulator).

Method: a grid of m candidate thresholds fixed before the calibration data is seen; at each,
the one-sided Clopper-Pearson upper bound of the failure rate among the approved calibration
goals at level delta / m (Bonferroni: the m bounds hold together with probability >= 1 - delta,
so choosing among them after looking keeps the guarantee); tau is the largest grid threshold
whose bound is <= alpha. If none is, nothing is certified (tau = None).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from scipy.stats import beta


def clopper_pearson_upper(failures: int, n: int, delta: float) -> float:
    """One-sided upper (1 - delta) confidence bound of a binomial rate: k failures in n."""
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    if n < 0 or not 0 <= failures <= n:
        raise ValueError(f"need 0 <= failures <= n, got {failures} of {n}")
    if failures == n:
        return 1.0
    return float(beta.ppf(1.0 - delta, failures + 1, n - failures))


def clopper_pearson_interval(failures: int, n: int, delta: float) -> tuple[float, float]:
    """Two-sided (1 - delta) Clopper-Pearson interval of a binomial rate."""
    lo = 0.0 if failures == 0 else float(beta.ppf(delta / 2, failures, n - failures + 1))
    hi = 1.0 if failures == n else float(beta.ppf(1 - delta / 2, failures + 1, n - failures))
    return lo, hi


@dataclass
class Calibration:
    """The chosen threshold and what it rests on."""

    tau: float | None  # None: no grid threshold is certified
    alpha: float
    delta: float
    n: int  # calibration goals
    approved: int  # of them with V <= tau
    failures: int  # of the approved, how many failed
    bound: float  # the Clopper-Pearson bound at tau (level delta / grid size)
    grid: list[float]
    method: str = "Clopper-Pearson, Bonferroni over the grid"

    def as_dict(self) -> dict:
        """The record written into a manifest."""
        return asdict(self)


def calibrate(
    values: torch.Tensor, failed: torch.Tensor, grid: list[float], alpha: float, delta: float
) -> Calibration:
    """The largest grid threshold whose failure bound among approvals is <= alpha."""
    if not grid or sorted(grid) != list(grid):
        raise ValueError("the grid must be a non-empty increasing list of thresholds")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    values, failed = values.reshape(-1), failed.reshape(-1).bool()
    if values.shape != failed.shape or not bool(torch.isfinite(values).all()):
        raise ValueError("values and outcomes must be finite and of the same length")
    level = delta / len(grid)
    best = None
    for tau in grid:
        ok = values <= tau
        n, k = int(ok.sum()), int((ok & failed).sum())
        bound = clopper_pearson_upper(k, n, level)
        if bound <= alpha:
            best = (tau, n, k, bound)
    if best is None:
        tau, n, k, bound = None, 0, 0, 1.0
    else:
        tau, n, k, bound = best
    return Calibration(tau, alpha, delta, int(values.shape[0]), n, k, bound, list(grid))
