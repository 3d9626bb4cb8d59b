"""Goal search: the closest goal to the requested one that the monitor predicts safe and live.

SALT solves argmin_g d(g, g_h) subject to V(s; g) <= threshold. For continuous goals it samples
around g_h from a Gaussian truncated to the goal space, keeps the feasible samples and returns
the one closest to g_h (the paper's rule, not merely the first feasible one), doubling the
variance after a round with no feasible sample. For discrete goals it enumerates the
candidates. Each round is one batched monitor call.

The closest feasible goal lies on the level set V = threshold, where the value is least sure.
With ``inset`` > 0 (continuous goals) the search proposes instead the goal ``inset`` further
from the request along the ray from it through the closest feasible goal, if that goal is
feasible too, else half as far, else the closest one itself (one more monitor call): a goal
inside the predicted safe set rather than on its edge, at a price in similarity of at most
``inset``. The calibration certifies the rule's own output.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Environment
from salt_ros.safety.monitor import Monitor
from salt_ros.similarity.base import SimilarityUnavailableError
from salt_ros.similarity.euclidean import euclidean

#: The requested goal is safe and live: execute it.
REQUESTED = "requested"
#: The requested goal is not; ``goal`` is the closest feasible alternative found.
ALTERNATIVE = "alternative"
#: Neither the requested goal nor any candidate is feasible.
NO_SAFE_GOAL = "no_safe_goal"

Distance = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class ContinuousSearchConfig:
    """Settings of the sampling search (the paper: 100 samples, sigma^2 = 0.1)."""

    samples: int = 100
    sigma2: float = 0.1
    max_rounds: int = 6
    threshold: float = 0.0
    # The requested goal alone, then (if it is not safe) one evaluator call with every round's
    # candidates, drawn up front (the draws do not depend on the values). The answer is the
    # round-by-round answer for the same generator state; only the count of evaluated goals
    # differs. For a remote monitor: at most 2 round trips instead of up to max_rounds + 1.
    one_call: bool = False
    #: goal-space units the proposal is moved into the safe set (0: the closest goal itself)
    inset: float = 0.0

    def __post_init__(self):
        if self.samples < 1 or self.max_rounds < 1 or not self.sigma2 > 0:
            raise ValueError(
                "search needs samples >= 1, max_rounds >= 1 and sigma2 > 0, got "
                f"{self.samples}, {self.max_rounds}, {self.sigma2}"
            )
        if not 0.0 <= self.inset < float("inf"):
            raise ValueError(f"search inset must be finite and >= 0, got {self.inset}")


def search_config(cfg: dict) -> ContinuousSearchConfig:
    """The ``search`` section of a config (missing keys take the paper's values)."""
    return ContinuousSearchConfig(**cfg.get("search", {}))


@dataclass
class SearchResult:
    """What the search decided, with everything a person or a log needs to trust it."""

    status: str
    goal: torch.Tensor | None  # the goal to execute or propose; None when no safe goal
    value: float  # V(s; goal), or the best value seen when no safe goal
    requested_value: float
    distance: float  # d(goal, requested); 0 when the request itself is approved
    candidates_evaluated: int
    rounds: int
    reason: str = ""


def closest(distances: torch.Tensor, values: torch.Tensor) -> int:
    """Index of the smallest distance, ties broken by the lower value (lexicographic)."""
    best = distances.min()
    tied = torch.nonzero(distances == best)[:, 0]
    return int(tied[torch.argmin(values[tied])])


def truncated_normal(
    mean: torch.Tensor,
    std: float,
    low: torch.Tensor,
    high: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Exact samples [n, d] of N(mean, std^2) truncated to [low, high] per dimension."""
    a = torch.special.ndtr((low - mean) / std)
    b = torch.special.ndtr((high - mean) / std)
    u = torch.rand(n, mean.numel(), generator=generator, dtype=torch.float64)
    p = a.double() + u * (b - a).double()
    p = p.clamp(1e-12, 1 - 1e-12)
    x = mean.double() + std * torch.special.ndtri(p)
    return torch.minimum(torch.maximum(x, low.double()), high.double()).to(mean.dtype)


def continuous_goal_search(
    monitor: Monitor,
    state: torch.Tensor,
    requested: torch.Tensor,
    config: ContinuousSearchConfig | None = None,
    generator: torch.Generator | None = None,
    distance: Distance = euclidean,
) -> SearchResult:
    """Approve ``requested`` if feasible, else the closest feasible Gaussian sample.

    ``state`` is one state [state_dim] and ``requested`` one goal [goal_dim]; both are checked
    (InvalidInputError on NaN, wrong size or a goal outside the goal space).
    """
    env = monitor.env
    for name, x in (("state", state), ("requested goal", requested)):
        if not isinstance(x, torch.Tensor):
            raise InvalidInputError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    state = env.check_states(state.reshape(1, -1)).to(torch.float32)
    return search_goals(
        env,
        lambda goals: monitor.values_at(state[0], goals),
        requested,
        config,
        generator,
        distance,
    )


def draw_round(
    env: Environment,
    requested: torch.Tensor,
    cfg: ContinuousSearchConfig,
    r: int,
    generator: torch.Generator | None,
) -> torch.Tensor:
    """The candidates [samples, goal_dim] of round r (1-based): sigma^2 doubled r - 1 times."""
    sd = (cfg.sigma2 * 2.0 ** (r - 1)) ** 0.5
    low, high = env.goal_space.low_tensor(), env.goal_space.high_tensor()
    return truncated_normal(requested, sd, low, high, cfg.samples, generator)


def alternatives_at_thresholds(
    env: Environment,
    evaluate: Callable[[torch.Tensor], torch.Tensor],
    requested: torch.Tensor,
    thresholds: list[float],
    config: ContinuousSearchConfig | None = None,
    generator: torch.Generator | None = None,
    distance: Distance = euclidean,
) -> list[tuple[torch.Tensor, float, float] | None]:
    """The search's alternative at each of many thresholds, from one set of draws.

    For each threshold, (goal, distance, value) or None: what :func:`search_goals` returns
    for a request it rejects, with the same generator state (the draws do not depend on the
    values, so one evaluator call of every round's candidates answers every threshold). For
    calibrating the suggestion threshold, where one search per threshold would cost |grid|
    times as much.
    """
    cfg = config or ContinuousSearchConfig()
    requested = env.check_goals(requested.reshape(1, -1)).to(torch.float32)
    drawn = [
        draw_round(env, requested[0], cfg, r, generator) for r in range(1, cfg.max_rounds + 1)
    ]
    values = evaluate(torch.cat(drawn)).split(cfg.samples)
    out: list[tuple[torch.Tensor, float, float] | None] = []
    for t in thresholds:
        picks = (pick(c, v, t, requested[0], distance) for c, v in zip(drawn, values, strict=True))
        out.append(next((p for p in picks if p is not None), None))
    if cfg.inset > 0 and any(f is not None for f in out):
        # every threshold's inset points in one call, as the filter makes one call for its own
        found = [(i, f) for i, f in enumerate(out) if f is not None]
        pts = [inset_points(env, requested[0], f[0], cfg.inset) for _, f in found]
        vals = evaluate(torch.cat(pts)).split(2)
        for (i, f), p, v in zip(found, pts, vals, strict=True):
            out[i] = choose_inset(f, p, v, thresholds[i], requested[0], distance)
    return out


def inset_points(
    env: Environment, requested: torch.Tensor, goal: torch.Tensor, inset: float
) -> torch.Tensor:
    """[2, goal_dim]: ``goal`` moved ``inset`` and ``inset / 2`` further from ``requested``.

    Along the ray from the request through the goal, clipped to the goal space.
    """
    ray = goal - requested
    norm = float(ray.norm())
    unit = ray / norm if norm > 0 else torch.zeros_like(ray)
    low, high = env.goal_space.low_tensor(), env.goal_space.high_tensor()
    pts = torch.stack([goal + inset * unit, goal + 0.5 * inset * unit])
    return torch.minimum(torch.maximum(pts, low), high).to(goal.dtype)


def choose_inset(
    found: tuple[torch.Tensor, float, float],
    points: torch.Tensor,
    values: torch.Tensor,
    threshold: float,
    requested: torch.Tensor,
    distance,
) -> tuple[torch.Tensor, float, float]:
    """The first of the inset points with value <= threshold, else the closest goal found."""
    for p, v in zip(points, values, strict=True):
        if float(v) <= threshold:
            return p, float(distance(p.reshape(1, -1), requested)[0]), float(v)
    return found


def pick(
    cand: torch.Tensor, values: torch.Tensor, threshold: float, requested: torch.Tensor, distance
) -> tuple[torch.Tensor, float, float] | None:
    """One round's answer: the closest candidate with value <= threshold, (goal, d, value)."""
    ok = values <= threshold
    if not bool(ok.any()):
        return None
    d = distance(cand[ok], requested)
    i = closest(d, values[ok])
    return cand[ok][i], float(d[i]), float(values[ok][i])


def search_goals(
    env: Environment,
    evaluate: Callable[[torch.Tensor], torch.Tensor],
    requested: torch.Tensor,
    config: ContinuousSearchConfig | None = None,
    generator: torch.Generator | None = None,
    distance: Distance = euclidean,
    *,
    approve: float | None = None,
    suggest: float | None = None,
) -> SearchResult:
    """The continuous search over any evaluator of goals [M, goal_dim] -> values [M].

    The requested goal is taken when its value is <= ``approve``, an alternative when its value
    is <= ``suggest`` (both ``config.threshold`` unless given: a monitor's operating point).

    The evaluator is bound to one state (a local monitor, or a remote one answering for its
    current state); each round is one call, or (``one_call``) all rounds are one call after
    the requested goal's. With ``one_call`` the generator is then set back to where the
    round-by-round search leaves it (the draws of the rounds that search would have made), so a
    sequence of requests gets the same answers either way.
    """
    cfg = config or ContinuousSearchConfig()
    approve = cfg.threshold if approve is None else approve
    suggest = cfg.threshold if suggest is None else suggest
    requested = env.check_goals(requested.reshape(1, -1)).to(torch.float32)
    v_req = float(evaluate(requested)[0])
    if v_req <= approve:
        return SearchResult(REQUESTED, requested[0], v_req, v_req, 0.0, 1, 0)

    def draw(r: int) -> torch.Tensor:
        return draw_round(env, requested[0], cfg, r, generator)

    if cfg.one_call:
        gen = generator if generator is not None else torch.default_generator
        start = gen.get_state()
        drawn = [draw(r) for r in range(1, cfg.max_rounds + 1)]
        values = evaluate(torch.cat(drawn)).split(cfg.samples)
        evaluated = 1 + cfg.samples * cfg.max_rounds
    else:
        evaluated = 1
    best_seen = v_req
    for r in range(1, cfg.max_rounds + 1):
        if cfg.one_call:
            cand, v = drawn[r - 1], values[r - 1]
        else:
            cand = draw(r)
            v = evaluate(cand)
            evaluated += cand.shape[0]
        best_seen = min(best_seen, float(v.min()))
        found = pick(cand, v, suggest, requested[0], distance)
        if found is not None:
            if cfg.one_call:  # leave the generator where round r would have
                gen.set_state(start)
                for k in range(1, r + 1):
                    draw(k)
            if cfg.inset > 0:
                pts = inset_points(env, requested[0], found[0], cfg.inset)
                found = choose_inset(found, pts, evaluate(pts), suggest, requested[0], distance)
                evaluated += 2
            goal, d, value = found
            return SearchResult(ALTERNATIVE, goal, value, v_req, d, evaluated, r)
    final = cfg.sigma2 * 2.0 ** (cfg.max_rounds - 1)
    return SearchResult(
        NO_SAFE_GOAL,
        None,
        best_seen,
        v_req,
        float("nan"),
        evaluated,
        cfg.max_rounds,
        reason=f"no feasible goal in {evaluated - 1} samples over {cfg.max_rounds} rounds "
        f"(final sigma^2 {final:.3g}); lowest value seen {best_seen:.3g}",
    )


def discrete_goal_search(
    monitor: Monitor,
    state: torch.Tensor,
    candidates: torch.Tensor,
    requested_index: int,
    distances: torch.Tensor,
    threshold: float = 0.0,
) -> SearchResult:
    """Enumerate candidate goals [M, goal_dim] in one monitor call.

    ``distances`` [M] are d(candidate, requested) from the configured similarity measure. The
    requested candidate is approved when feasible; otherwise the feasible candidate with the
    smallest distance wins, ties broken by lower value.
    """
    return enumerate_goals(
        lambda goals: monitor.values_at(state, goals),
        candidates,
        requested_index,
        distances,
        threshold,
    )


def enumerate_goals(
    evaluate: Callable[[torch.Tensor], torch.Tensor],
    candidates: torch.Tensor,
    requested_index: int,
    distances: torch.Tensor | Callable[[], torch.Tensor],
    threshold: float = 0.0,
    *,
    approve: float | None = None,
    suggest: float | None = None,
) -> SearchResult:
    """The discrete search over any evaluator bound to one state (one call for all).

    The requested candidate is taken when its value is <= ``approve``, another when its value
    is <= ``suggest`` (both ``threshold`` unless given: a monitor's operating point).

    ``distances`` may be a callable: it is then asked only when the requested goal is unsafe,
    so a slow or unreachable similarity measure never delays or blocks a safe request
    (or one with no safe alternative).
    """
    m = candidates.shape[0]
    if not 0 <= requested_index < m:
        raise InvalidInputError(f"requested index {requested_index} not among {m} candidates")
    approve = threshold if approve is None else approve
    suggest = threshold if suggest is None else suggest
    v = evaluate(candidates)
    v_req = float(v[requested_index])
    if v_req <= approve:
        return SearchResult(REQUESTED, candidates[requested_index], v_req, v_req, 0.0, m, 1)
    ok = v <= suggest
    ok[requested_index] = False
    if not bool(ok.any()):
        return SearchResult(
            NO_SAFE_GOAL,
            None,
            float(v.min()),
            v_req,
            float("nan"),
            m,
            1,
            reason=f"none of the {m} candidates is predicted safe "
            f"(lowest value {float(v.min()):.3g})",
        )
    if callable(distances):
        distances = distances()
    distances = torch.as_tensor(distances)  # the measure's own precision
    if distances.shape != (m,) or not bool(torch.isfinite(distances).all()):
        # The measure misbehaved, not the request: no decision can be checked.
        raise SimilarityUnavailableError(
            f"the similarity measure gave {list(distances.shape)} distances for {m} candidates, "
            "or non-finite ones"
        )
    idx = torch.nonzero(ok)[:, 0]
    best = int(idx[closest(distances[idx], v[idx])])
    return SearchResult(
        ALTERNATIVE, candidates[best], float(v[best]), v_req, float(distances[best]), m, 1
    )
