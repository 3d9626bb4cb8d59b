"""Calibrated thresholds: a failure-rate bound that holds with a stated confidence.

The value's sign is a prediction. Calibration turns it into a statement: among the goals a
threshold tau approves (V <= tau), the failure rate is at most alpha, with confidence 1 - delta,
for goals drawn like the calibration ones (exchangeable with them: the same distribution of
states and goals, the same policy and simulator).

Method: a grid of candidate thresholds fixed before the calibration outcomes are seen, and at
each the one-sided Clopper-Pearson upper bound of the failure rate among the approved
calibration goals. Two ways to choose among them keep the guarantee:

- ``fixed_sequence`` (the default; Learn-then-Test's fixed-sequence procedure): the thresholds
  are tested in order, strictest first, each at the full level delta, and tau is the last one
  before the first whose bound exceeds alpha. A wrong certificate needs the first threshold
  whose true rate exceeds alpha to pass its own test, which happens with probability
  <= delta. The sequence starts at the strictest grid threshold that approves at least
  ``min_approved(alpha, delta)`` calibration goals (fewer cannot certify even without a
  failure); that start depends on the values alone, never on the outcomes.
- ``bonferroni``: every grid threshold at level delta / m; tau is the largest that passes.

If none passes, nothing is certified (tau = None) and nothing may be approved.
"""

from __future__ import annotations

import math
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


def min_approved(alpha: float, delta: float) -> int:
    """The fewest goals that certify ``alpha`` at 1 - delta: none of them may fail."""
    n = max(1, math.ceil(math.log(delta) / math.log(1.0 - alpha)))
    while clopper_pearson_upper(0, n, delta) > alpha:  # the log form can be one short
        n += 1
    return n


def make_grid(start: float, stop: float, step: float) -> list[float]:
    """The increasing grid start, start + step, ..., stop (rounded to 1e-9, so it prints)."""
    if not step > 0 or not stop >= start:
        raise ValueError(f"need step > 0 and stop >= start, got {start}, {stop}, {step}")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    return [round(start + i * step, 9) for i in range(n)]


METHODS = ("fixed_sequence", "bonferroni")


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
    method: str = "fixed_sequence"
    tested: int = 0  # grid thresholds tested

    @property
    def certified(self) -> bool:
        """Whether some threshold is certified."""
        return self.tau is not None

    def as_dict(self) -> dict:
        """The record written into a manifest."""
        return asdict(self)


def calibrate(
    values: torch.Tensor,
    failed: torch.Tensor,
    grid: list[float],
    alpha: float,
    delta: float,
    method: str = "fixed_sequence",
) -> Calibration:
    """The threshold of ``method`` (see the module docstring); tau None when none is certified."""
    if not grid or sorted(grid) != list(grid):
        raise ValueError("the grid must be a non-empty increasing list of thresholds")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    values, failed = values.reshape(-1), failed.reshape(-1).bool()
    if values.shape != failed.shape or not bool(torch.isfinite(values).all()):
        raise ValueError("values and outcomes must be finite and of the same length")
    counts = [(int((values <= t).sum()), int(((values <= t) & failed).sum())) for t in grid]
    return choose(counts, grid, alpha, delta, method, total=int(values.shape[0]))


def choose(
    counts: list[tuple[int, int]],
    grid: list[float],
    alpha: float,
    delta: float,
    method: str = "fixed_sequence",
    total: int = 0,
) -> Calibration:
    """The threshold of ``method`` from (approved, failed) counts at each grid threshold.

    For operating points whose approved set is not a sublevel set of fixed values (the goal
    filter's suggestions change with the threshold); ``total`` counts the calibration draws.
    """
    if not grid or sorted(grid) != list(grid) or len(counts) != len(grid):
        raise ValueError("the grid must be a non-empty increasing list, one count per threshold")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    if method == "bonferroni":
        level = delta / len(grid)
        passed = [
            i for i, (n, k) in enumerate(counts) if clopper_pearson_upper(k, n, level) <= alpha
        ]
        best, tested = (passed[-1] if passed else None), len(grid)
    else:
        level = delta
        best, tested, _ = _fixed_sequence(counts, alpha, delta)
    if best is None:
        tau, n, k, bound = None, 0, 0, 1.0
    else:
        (n, k), tau = counts[best], grid[best]
        bound = clopper_pearson_upper(k, n, level)
    return Calibration(tau, alpha, delta, total, n, k, bound, list(grid), method, tested)


def _fixed_sequence(counts: list[tuple[int, int]], alpha: float, delta: float):
    """(index certified last or None, thresholds tested, whether the sequence has stopped)."""
    need = min_approved(alpha, delta)
    best, tested = None, 0
    for i, (n, k) in enumerate(counts):
        if tested == 0 and n < need:
            continue  # too few approvals to certify anything: not yet in the sequence
        tested += 1
        if clopper_pearson_upper(k, n, delta) > alpha:
            return best, tested, True
        best = i
    return best, tested, False


def sequence_stopped(counts: list[tuple[int, int]], alpha: float, delta: float) -> bool:
    """Whether the fixed sequence over these counts has stopped (later thresholds are moot)."""
    return _fixed_sequence(counts, alpha, delta)[2]


@dataclass(frozen=True)
class OperatingPoint:
    """The thresholds a monitor runs at and what they rest on (quoted in every decision)."""

    approve: float  # a requested goal is approved when V <= approve (-inf: never)
    suggest: float  # a goal is suggested when V <= suggest (-inf: never)
    text: str
    calibrated: bool


def guarantee_text(alpha: float, delta: float, joint: float | None = None) -> str:
    """What a calibration certifies, as it holds: each point at 1 - delta, both at 1 - joint.

    Approvals and suggestions are certified separately; both hold together only at the
    union bound, 1 - 2 delta, unless the calibration split its level (``joint``).
    """
    joint = min(1.0, 2.0 * delta) if joint is None else joint
    return (
        f"failure <= {100 * alpha:g} % for approvals and for suggestions, each at "
        f"{100 * (1 - delta):g} % confidence, both at {100 * (1 - joint):g} %"
    )


def operating_point(entry: dict, override: float = math.nan) -> OperatingPoint:
    """The operating point of a value model from its manifest entry, or a parameter's.

    ``override`` (finite) replaces both thresholds, and the text then says that the calibrated
    guarantee does not hold. An entry without a calibration runs at V <= 0, uncalibrated. A
    calibration made for another file (its sha256 differs) is an error: the model was swapped.
    """
    if math.isfinite(override):
        return OperatingPoint(
            override,
            override,
            f"uncalibrated: threshold {override:g} set by parameter, "
            "the calibrated failure bound does not hold",
            False,
        )
    if not math.isnan(override):
        raise ValueError(f"threshold must be a finite number or NaN (calibrated), got {override}")
    rec = entry.get("calibration")
    if not rec:
        return OperatingPoint(
            0.0, 0.0, "uncalibrated: no calibration in the model's manifest (V <= 0)", False
        )
    if rec.get("value_sha256") != entry.get("sha256"):
        raise ValueError(
            "the calibration in the manifest was made for another value file (sha256 "
            f"{str(rec.get('value_sha256'))[:12]}, the file has {str(entry.get('sha256'))[:12]}):"
            " calibrate again (python -m salt_ros.evaluation.calibrate)"
        )
    ta, tb = rec.get("approve_threshold"), rec.get("suggest_threshold")
    bound = guarantee_text(rec["alpha"], rec["delta"], rec.get("joint_delta"))
    parts = [
        f"approve V <= {ta:g} (n = {rec['approve_n']})"
        if ta is not None
        else f"no approval threshold certified (n = {rec['approve_n']}): nothing approved",
        f"suggest V <= {tb:g} (n = {rec['suggest_made']})"
        if tb is not None
        else f"no suggestion threshold certified (n = {rec['suggest_made']}): nothing suggested",
    ]
    return OperatingPoint(
        -math.inf if ta is None else float(ta),
        -math.inf if tb is None else float(tb),
        f"calibrated: {bound}, {'; '.join(parts)}",
        True,
    )
