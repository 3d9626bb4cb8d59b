"""Property-based tests (hypothesis) of the invariants the safety argument rests on.

What this file protects, each against a reference derived by hand or by a plain loop:

- the reach-avoid backups: h_t <= V_t <= max(l_t, h_t); V_t <= 0 exactly when the trajectory
  reaches l <= 0 from step t with h <= 0 up to and including that step; the discounted backup
  is the convex mix gamma max{h, min{l, V+}} + (1 - gamma) max{l, h}, undiscounted at
  gamma = 1, max{l, h} at gamma = 0, and monotone in V+;
- the goal search: a returned goal is feasible (V <= threshold) and no feasible candidate the
  monitor was asked about is closer to the request; a feasible request is returned as is; no
  goal is returned when nothing is feasible; each round doubles the variance; the discrete
  enumeration returns the most similar feasible object (ties: lower value, then lower index);
- the goal filter: over random sequences of requests, answers and monitor behaviours (stale
  states, failures, non-finite or wrong-length answers, no monitor), a goal is approved or
  proposed only with a value <= threshold for a state no older than ``state_timeout``,
  computed for that very goal in that very call; an accepted suggestion is executed only
  after a fresh re-check; decide() never raises and answers every request exactly once
  under a non-empty id.

The threshold is drawn non-zero (-0.1, 0.25) as well as zero, so that code comparing against 0
instead of the configured threshold is caught. Every test is derandomized and uses no example
database, so a run never depends on earlier runs. (Hypothesis also mixes constants found in the
local source into its draws, so an edit elsewhere can shift the examples; every property here
is exact, so any example must pass.) The last two tests are regressions for what they found.
"""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from salt_ros.core.backup import discounted_backup, reach_avoid_backup, trajectory_values
from salt_ros.envs import make_env
from salt_ros.safety.goal_filter import (
    CONTINUOUS,
    DISCRETE,
    Decision,
    Evaluation,
    EvaluatorUnavailableError,
    FilterConfig,
    GoalFilter,
    Request,
    Status,
)
from salt_ros.safety.goal_search import (
    ALTERNATIVE,
    NO_SAFE_GOAL,
    REQUESTED,
    ContinuousSearchConfig,
    enumerate_goals,
    search_goals,
    truncated_normal,
)


def props(n: int):
    """Reproducible settings: the same n examples everywhere, no example database."""
    return settings(max_examples=n, deadline=None, derandomize=True, database=None)


ENV = make_env("dubins")  # goals g_y in [-3, 3]
THRESHOLDS = st.sampled_from([-0.1, 0.0, 0.25])

# ------------------------------------------------------------------------------ backups

# Boundary values (0 counts as reached and as not failed) mixed with arbitrary finite ones.
MARGIN = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, -0.5]),
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
)
DTYPES = st.sampled_from([torch.float64, torch.float32])


@st.composite
def trajectories(draw):
    """Margins l, h of N trajectories over steps 0..T, as [T + 1, N] tensors."""
    t1, n = draw(st.integers(1, 8)), draw(st.integers(1, 4))
    grid = st.lists(st.lists(MARGIN, min_size=n, max_size=n), min_size=t1, max_size=t1)
    dtype = draw(DTYPES)
    return torch.tensor(draw(grid), dtype=dtype), torch.tensor(draw(grid), dtype=dtype)


def reaches_safely(lm: list[float], h: list[float], t: int) -> bool:
    """Some tau >= t has l_tau <= 0 and h_k <= 0 for every k in t..tau (a plain loop)."""
    for tau in range(t, len(lm)):
        if h[tau] > 0:
            return False
        if lm[tau] <= 0:
            return True
    return False


@props(300)
@given(trajectories())
def test_trajectory_values_bounds_sign_and_closed_form(lh):
    lm, h = lh
    v = trajectory_values(lm, h)
    assert v.shape == lm.shape and v.dtype == lm.dtype
    assert bool((h <= v).all())
    assert bool((v <= torch.maximum(lm, h)).all())
    t1, n = lm.shape
    for j in range(n):
        lj, hj, vj = lm[:, j].tolist(), h[:, j].tolist(), v[:, j].tolist()
        for t in range(t1):
            assert (vj[t] <= 0) == reaches_safely(lj, hj, t), (t, j, lj, hj, vj)
            # V_t = min over tau >= t of max(l_tau, max_{t <= k <= tau} h_k): only max and
            # min of the inputs, so it is exact in any float type.
            closed = min(max(lj[tau], *hj[t : tau + 1]) for tau in range(t, t1))
            assert vj[t] == closed


@st.composite
def backup_inputs(draw, bound=1e6):
    """l, h, V+ of n states (float64) with |x| <= bound, so that no mix can overflow."""
    n = draw(st.integers(1, 8))
    x = st.one_of(st.sampled_from([0.0, 1.0, -1.0]), st.floats(-bound, bound))
    return tuple(
        torch.tensor(draw(st.lists(x, min_size=n, max_size=n)), dtype=torch.float64)
        for _ in range(3)
    )


@props(300)
@given(backup_inputs(), st.floats(0.0, 1.0))
def test_discounted_backup_is_the_convex_mix(lhv, gamma):
    lm, h, vn = lhv
    ra = reach_avoid_backup(lm, h, vn)
    out = discounted_backup(lm, h, vn, gamma)
    for i, (li, hi, vi) in enumerate(zip(lm.tolist(), h.tolist(), vn.tolist(), strict=True)):
        assert ra[i].item() == max(hi, min(li, vi))
        # Python floats are IEEE doubles: the same two products and one sum, bit for bit.
        assert out[i].item() == gamma * max(hi, min(li, vi)) + (1.0 - gamma) * max(li, hi)
    # A convex mix of ra <= max{l, h}: between the two, up to the rounding of one mix (and
    # of a subnormal product).
    top = torch.maximum(lm, h)
    assert bool((ra <= top).all())
    tol = 4 * torch.finfo(torch.float64).eps * torch.maximum(ra.abs(), top.abs()) + 1e-300
    assert bool((ra - tol <= out).all()) and bool((out <= top + tol).all())


@props(200)
@given(backup_inputs())
def test_discounted_backup_at_gamma_one_and_zero(lhv):
    lm, h, vn = lhv
    assert torch.equal(discounted_backup(lm, h, vn, 1.0), reach_avoid_backup(lm, h, vn))
    assert torch.equal(discounted_backup(lm, h, vn, 0.0), torch.maximum(lm, h))


@props(300)
@given(backup_inputs(), st.lists(st.floats(0.0, 1e6), min_size=8, max_size=8), st.floats(0, 1))
def test_discounted_backup_is_monotone_in_the_next_value(lhv, bumps, gamma):
    lm, h, lo = lhv
    hi = lo + torch.tensor(bumps[: lo.shape[0]], dtype=torch.float64)  # hi >= lo elementwise
    assert bool((lo <= hi).all())
    assert bool((reach_avoid_backup(lm, h, lo) <= reach_avoid_backup(lm, h, hi)).all())
    assert bool((discounted_backup(lm, h, lo, gamma) <= discounted_backup(lm, h, hi, gamma)).all())


# ------------------------------------------------------------------------ goal search


class Intervals:
    """V(g) = min_i |g_y - c_i| - w_i in closed form (1 everywhere with no interval).

    Feasible (V <= thr) exactly on the union of the intervals [c_i - w_i - thr, c_i + w_i +
    thr]; nowhere when every w_i < -thr. Records every batch it is asked about.
    """

    def __init__(self, centres: list[float], halves: list[float]):
        self.c = torch.tensor(centres, dtype=torch.float32)
        self.w = torch.tensor(halves, dtype=torch.float32)
        self.calls: list[tuple[torch.Tensor, torch.Tensor]] = []

    def value(self, goals: torch.Tensor) -> torch.Tensor:
        if self.c.numel() == 0:
            return torch.ones(goals.shape[0])
        return ((goals[:, :1] - self.c).abs() - self.w).min(dim=1).values

    def __call__(self, goals: torch.Tensor) -> torch.Tensor:
        v = self.value(goals)
        self.calls.append((goals.clone(), v.clone()))
        return v


@st.composite
def interval_worlds(draw, feasible_somewhere=True):
    """(centres, half widths, threshold, requested g_y) with 1 to 3 intervals (0 to 3 when
    nothing is to be feasible)."""
    thr = draw(THRESHOLDS)
    k = draw(st.integers(1 if feasible_somewhere else 0, 3))
    centres = draw(st.lists(st.floats(-3.0, 3.0), min_size=k, max_size=k))
    if feasible_somewhere:
        half = st.one_of(st.floats(0.05, 1.0), st.floats(-0.5, 1.0))
    else:  # w_i < -thr for every interval: V >= -w_i > thr everywhere
        half = st.floats(-1.0, -thr - 1e-3)  # clear of -thr after rounding to float32
    halves = draw(st.lists(half, min_size=k, max_size=k))
    if centres and draw(st.booleans()):  # often near an interval, so every branch is taken
        off = draw(st.one_of(st.floats(0.2, 1.5), st.floats(-1.5, -0.2), st.floats(-2, 2)))
        requested = min(3.0, max(-3.0, draw(st.sampled_from(centres)) + off))
    else:
        requested = draw(st.one_of(st.floats(-3.0, 3.0), st.sampled_from([-3.0, 0.0, 3.0])))
    return centres, halves, thr, requested


SEARCH_CONFIGS = st.builds(
    dict,
    samples=st.one_of(st.integers(8, 24), st.integers(1, 24)),
    sigma2=st.sampled_from([0.01, 0.1, 0.5, 2.0]),
    max_rounds=st.integers(1, 4),
)


def run_search(world, cfg_kw, seed):
    centres, halves, thr, requested = world
    value = Intervals(centres, halves)
    cfg = ContinuousSearchConfig(threshold=thr, **cfg_kw)
    req = torch.tensor([requested], dtype=torch.float32)
    res = search_goals(ENV, value, req, cfg, torch.Generator().manual_seed(seed))
    return value, cfg, req, res


@props(300)
@given(interval_worlds(), SEARCH_CONFIGS, st.integers(0, 2**16))
def test_search_returns_a_feasible_goal_closest_among_those_evaluated(world, cfg_kw, seed):
    value, cfg, req, res = run_search(world, cfg_kw, seed)
    thr = cfg.threshold
    assert len(value.calls) >= 1 and torch.equal(value.calls[0][0], req.reshape(1, 1))
    v_req = float(value.value(req.reshape(1, 1))[0])
    assert res.requested_value == v_req
    assert res.candidates_evaluated == sum(g.shape[0] for g, _ in value.calls)
    if v_req <= thr:  # a feasible request is approved as it is, with one evaluation
        assert res.status == REQUESTED and torch.equal(res.goal, req)
        assert res.distance == 0.0 and res.value == v_req and len(value.calls) == 1
        return
    feasible = [
        (g[i], float(v[i])) for g, v in value.calls for i in range(g.shape[0]) if v[i] <= thr
    ]
    if not feasible:  # nothing evaluated was feasible: no goal, after every round
        assert res.status == NO_SAFE_GOAL and res.goal is None and math.isnan(res.distance)
        assert len(value.calls) == 1 + cfg.max_rounds
        return
    assert res.status == ALTERNATIVE and res.goal is not None
    # The goal is one the monitor was asked about, with the value it gave, and feasible.
    assert any(torch.equal(g, res.goal) and v == res.value for g, v in feasible)
    assert float(value.value(res.goal.reshape(1, 1))[0]) == res.value <= thr
    # Distances are float32 norms of a batch: compare with a rounding slack of 1e-6 m.
    assert res.distance == pytest.approx(abs(float(res.goal[0]) - float(req[0])), abs=1e-6)
    # No feasible candidate evaluated, in any round, is closer to the request.
    for g, _ in feasible:
        assert abs(float(g[0]) - float(req[0])) >= res.distance - 1e-6
    # Candidates stay inside the goal space.
    for g, _ in value.calls:
        assert bool(((g >= -3.0) & (g <= 3.0)).all())


@props(150)
@given(interval_worlds(), SEARCH_CONFIGS, st.integers(0, 2**16))
def test_search_rounds_double_the_variance(world, cfg_kw, seed):
    value, cfg, req, res = run_search(world, cfg_kw, seed)
    rounds = value.calls[1:]
    assert len(rounds) == res.rounds <= cfg.max_rounds
    gen = torch.Generator().manual_seed(seed)
    low, high = ENV.goal_space.low_tensor(), ENV.goal_space.high_tensor()
    sigma2 = cfg.sigma2
    for r, (goals, v) in enumerate(rounds, start=1):
        # Round r draws samples from N(requested, sigma2 * 2^(r - 1)) truncated to the space.
        expected = truncated_normal(req, sigma2**0.5, low, high, cfg.samples, gen)
        assert torch.equal(goals, expected), f"round {r} is not at sigma^2 = {sigma2}"
        assert bool((v <= cfg.threshold).any()) == (r == res.rounds and res.status == ALTERNATIVE)
        sigma2 *= 2.0


@props(100)
@given(interval_worlds(feasible_somewhere=False), SEARCH_CONFIGS, st.integers(0, 2**16))
def test_search_returns_no_goal_when_nothing_is_feasible(world, cfg_kw, seed):
    value, cfg, _, res = run_search(world, cfg_kw, seed)
    assert res.status == NO_SAFE_GOAL and res.goal is None
    assert len(value.calls) == 1 + cfg.max_rounds
    lowest = min(float(v.min()) for _, v in value.calls)
    assert res.value == lowest > cfg.threshold


# Few distinct values, so that ties in distance and in value are common.
SCORE32 = st.one_of(
    st.sampled_from([-1.0, -0.1, 0.0, 0.25, 0.5, 1.0, 2.0]), st.floats(-2, 2, width=32)
)
DIST32 = st.one_of(st.sampled_from([0.5, 1.0]), st.sampled_from([0.0, 0.5, 1.0, 2.0]), SCORE32)


@props(400)
@given(st.data(), THRESHOLDS, st.booleans())
def test_enumeration_returns_the_most_similar_feasible_object(data, thr, lazy):
    m = data.draw(st.one_of(st.integers(3, 6), st.integers(1, 6)))
    cands = torch.arange(m, dtype=torch.float32).reshape(m, 1)  # goal k is object k
    values = torch.tensor(data.draw(st.lists(SCORE32, min_size=m, max_size=m)))
    dist = torch.tensor(data.draw(st.lists(DIST32.map(abs), min_size=m, max_size=m)))
    req = data.draw(st.integers(0, m - 1))
    asked = []

    def evaluate(goals):
        asked.append(goals.clone())
        return values.clone()

    def distances():
        asked.append("distances")
        return dist.clone()

    res = enumerate_goals(evaluate, cands, req, distances if lazy else dist, thr)
    assert torch.equal(asked[0], cands) and res.candidates_evaluated == m
    v, d = values.tolist(), dist.tolist()
    others = [k for k in range(m) if k != req and v[k] <= thr]
    if v[req] <= thr:
        assert res.status == REQUESTED and torch.equal(res.goal, cands[req])
        assert res.distance == 0.0 and res.value == v[req]
    elif not others:
        assert res.status == NO_SAFE_GOAL and res.goal is None and res.value == min(v)
    else:
        # Smallest distance; ties by lower value, then (argmin) by lower index.
        best = min(others, key=lambda k: (d[k], v[k], k))
        assert res.status == ALTERNATIVE and torch.equal(res.goal, cands[best])
        assert res.value == v[best] <= thr and res.distance == d[best]
        for k in others:
            assert (d[k], v[k]) >= (d[best], v[best])
    # The similarity measure is asked only when an alternative must be ranked.
    assert ("distances" in asked) == (lazy and v[req] > thr and bool(others))
    assert len(asked) == 1 + ("distances" in asked)


# ------------------------------------------------------------------------ goal filter

TIMEOUT, TTL, FILTER_THR, ROUNDS = 0.5, 10.0, -0.1, 2

# Ages at, below and just above state_timeout = 0.5 s, infinite and NaN; mostly fresh.
AGES = st.sampled_from(
    [0.0, 0.0, 0.0, 0.01, 0.3, 0.5, 0.5, 0.5000001, 0.6, 5.0, math.inf, math.nan]
)
ERRORS = st.sampled_from([RuntimeError, ZeroDivisionError, KeyError, ValueError, TypeError])
AGE = st.one_of(st.sampled_from([0.0, 0.2, 0.5]), AGES)  # fresh more often than not
BAND = st.tuples(st.just("band"), st.floats(-3.0, 3.0), st.floats(-0.5, 1.5), AGE)
# Values just above the threshold -0.1 (safe only to a comparison against 0) come first: the
# earlier elements of sampled_from are the ones hypothesis draws most.
CONST = st.tuples(st.just("const"), st.sampled_from([-0.05, 0.0, -0.1, -1.0, 0.05, 0.7]), AGE)
COLUMN = st.tuples(st.just("column"), st.floats(-3.0, 3.0), AGE)  # [M, 1] values: well-formed
BAD = st.one_of(
    st.tuples(st.just("nonfinite"), st.sampled_from([math.nan, math.inf, -math.inf]), AGE),
    st.tuples(st.just("length"), st.sampled_from([-1, 1]), AGE),
    st.tuples(st.just("unavailable")),
    st.tuples(st.just("error"), ERRORS),
)
BEHAVIOUR = st.one_of(BAND, BAND, CONST, CONST, COLUMN, BAD)
EVALUATORS = st.lists(BEHAVIOUR, max_size=3).map(lambda b: b or None)  # [] is no monitor


class Scripted:
    """A monitor answering call i with behaviour i (the last repeats); records every call."""

    def __init__(self, behaviours):
        self.behaviours = behaviours
        self.calls: list[tuple[torch.Tensor, Evaluation | BaseException]] = []

    def __call__(self, goals: torch.Tensor) -> Evaluation:
        kind, *arg = self.behaviours[min(len(self.calls), len(self.behaviours) - 1)]
        goals = goals.clone()
        if kind in ("unavailable", "error"):
            exc = EvaluatorUnavailableError("monitor down") if kind == "unavailable" else arg[0]()
            self.calls.append((goals, exc))
            raise exc
        if kind == "band":
            v = (goals[:, 0] - arg[0]).abs() - arg[1]
        elif kind == "const":
            v = torch.full((goals.shape[0],), arg[0])
        elif kind == "nonfinite":
            v = (goals[:, 0] - 1.0).abs() - 0.5
            v[-1] = arg[0]
        elif kind == "length":  # one value missing, or one extra (safe-looking) value
            v = (goals[:, 0] - 1.0).abs() - 0.5
            v = v[:-1] if arg[0] < 0 else torch.cat([v, torch.tensor([-1.0])])
        else:  # "column"
            v = ((goals[:, 0] - arg[0]).abs() - 0.5).reshape(-1, 1)
        ev = Evaluation(values=v, state_age=arg[-1])
        self.calls.append((goals, Evaluation(v.clone(), ev.state_age)))
        return ev


def usable(goals: torch.Tensor, out) -> torch.Tensor | None:
    """The values of a call if it may justify a decision (fresh, one finite value per goal)."""
    if not isinstance(out, Evaluation) or not out.state_age <= TIMEOUT:
        return None
    v = out.values.reshape(-1)
    if v.shape[0] != goals.shape[0] or not bool(torch.isfinite(v).all()):
        return None
    return v


def checked_value(calls, goal: torch.Tensor) -> float | None:
    """A value <= threshold computed for exactly this goal in one of these calls, if any."""
    for goals, out in calls:
        v = usable(goals, out)
        if v is None:
            continue
        for i in range(goals.shape[0]):
            if torch.equal(goals[i], goal.reshape(-1)) and float(v[i]) <= FILTER_THR:
                return float(v[i])
    return None


def expected_status(calls) -> Status:
    """The decision a continuous, valid, new request must get, from the monitor's answers."""
    for i, (goals, out) in enumerate(calls):
        v = usable(goals, out)
        if v is None or bool((v <= FILTER_THR).any()):
            assert i == len(calls) - 1, "the monitor was asked again after a decisive answer"
            if v is None:
                return Status.UNAVAILABLE
            return Status.APPROVED if i == 0 else Status.ALTERNATIVE
    assert len(calls) == 1 + ROUNDS
    return Status.NO_SAFE_GOAL


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


# Client ids include salt-N, the form the filter gives to empty ids, so that the two collide.
IDS = st.one_of(st.just(""), st.sampled_from(["a", "b", "c", "d", "salt-1", "salt-2", "salt-3"]))
VALID_REQUESTS = st.builds(
    Request,
    request_id=IDS,
    kind=st.just(CONTINUOUS),
    position=st.tuples(st.just(3.0), st.floats(-3.0, 3.0), st.just(0.0)),
)
ANY_REQUESTS = st.builds(
    Request,
    request_id=IDS,
    kind=st.sampled_from([CONTINUOUS, DISCRETE, 7]),
    position=st.tuples(
        st.sampled_from([3.0, 2.0]),
        st.one_of(st.floats(-3.0, 3.0), st.sampled_from([3.5, -3.5, math.nan, math.inf])),
        st.just(0.0),
    ),
)
REQUESTS = st.one_of(VALID_REQUESTS, VALID_REQUESTS, ANY_REQUESTS)
# A request whose goal the monitor finds unsafe on a fresh state, so that a search runs and
# suggestions to answer are common; what the monitor says next is again any behaviour.
SAFE_CONST = st.tuples(st.just("const"), st.sampled_from([-0.1, -1.0]), AGE)
UNSAFE_FIRST = st.lists(
    st.one_of(SAFE_CONST, SAFE_CONST, BAND, BEHAVIOUR), min_size=1, max_size=2
).map(lambda b: [("const", 0.7, 0.0), *b])
# Re-checks: values about the threshold, on states of any age, safe-looking bad answers, or
# any behaviour.
RECHECK = st.tuples(st.just("const"), st.sampled_from([-0.0999, -0.05, 0.0, -0.1, -1.0]), AGE)
RECHECKS = st.one_of(
    st.lists(st.one_of(RECHECK, RECHECK, BAD, BEHAVIOUR), min_size=1, max_size=2),
    st.lists(st.one_of(RECHECK, RECHECK, BAD, BEHAVIOUR), min_size=1, max_size=2),
    st.tuples(st.just("const"), st.just(-1.0), AGES).map(lambda b: [b]),
    st.none(),
)
STEPS = st.sampled_from([0.0, 0.0, 1.0, 4.0, 10.0, 10.5])  # suggestion_ttl = 10 s
# An episode: one request, then up to two answers, mostly to that request's own id.
ANSWER = st.tuples(
    st.sampled_from(["own", "own", "own", "own", "earlier", "never-sent"]),
    st.sampled_from([True, True, False]),
    RECHECKS,
    STEPS,
)
EPISODES = st.lists(
    st.tuples(
        st.one_of(
            st.tuples(REQUESTS, EVALUATORS),
            st.tuples(VALID_REQUESTS, UNSAFE_FIRST),
            st.tuples(VALID_REQUESTS, UNSAFE_FIRST),
            st.tuples(VALID_REQUESTS, st.lists(st.one_of(SAFE_CONST, CONST, BAND), min_size=1)),
        ),
        STEPS,
        st.lists(ANSWER, max_size=2),
    ),
    min_size=1,
    max_size=8,
)


def valid(request: Request) -> bool:
    x, y, _ = request.position
    return request.kind == CONTINUOUS and x == 3.0 and math.isfinite(y) and -3.0 <= y <= 3.0


def make_filter() -> GoalFilter:
    search = ContinuousSearchConfig(
        samples=10, sigma2=0.5, max_rounds=ROUNDS, threshold=FILTER_THR
    )
    cfg = FilterConfig(state_timeout=TIMEOUT, suggestion_ttl=TTL, search=search)
    return GoalFilter(ENV, cfg, clock=Clock())


class Model:
    """What the person has seen: the ids answered and the suggestions (ALTERNATIVE) made."""

    def __init__(self):
        self.ids: list[str] = []
        self.pending: dict[str, dict] = {}


def check_decide(filt: GoalFilter, model: Model, request: Request, behaviours) -> Decision:
    ev = None if behaviours is None else Scripted(behaviours)
    d = filt.decide(request, ev)  # never raises
    calls = [] if ev is None else ev.calls
    assert isinstance(d, Decision) and isinstance(d.request_id, str) and d.request_id
    if request.request_id and request.request_id in model.ids:
        assert d.status == Status.INVALID and "duplicate" in d.reason and not calls
        assert d.request_id == request.request_id
    else:
        if request.request_id:
            assert d.request_id == request.request_id
        assert d.request_id not in model.ids
        model.ids.append(d.request_id)
        if not valid(request):
            assert d.status == Status.INVALID and d.reason and not calls
        elif ev is None:
            assert d.status == Status.UNAVAILABLE
        else:
            assert d.status == expected_status(calls), d.reason
    if d.status in (Status.APPROVED, Status.ALTERNATIVE):
        # Handed on only with a value <= threshold for a fresh state, for that very goal,
        # computed in this call.
        v = checked_value(calls, d.proposed_goal)
        assert v is not None and d.proposed_value == v, (d, calls)
        if d.status == Status.APPROVED:
            assert torch.equal(d.proposed_goal, ENV.goal_from_position(request.position))
            assert d.proposed.position == request.position
            assert d.requested_value == v and d.distance == 0.0
        else:
            assert d.proposed.position == ENV.position_of_goal(d.proposed_goal)
            assert d.requested_value > FILTER_THR
            model.pending[d.request_id] = {"decision": d, "expires": filt.clock.t + TTL}
    else:
        assert d.proposed is None and d.proposed_goal is None
    return d


def check_respond(filt: GoalFilter, model: Model, rid: str, accept: bool, behaviours) -> None:
    ev = None if behaviours is None else Scripted(behaviours)
    calls = [] if ev is None else ev.calls
    p = model.pending.get(rid)
    ok, msg, run = filt.respond(rid, accept, ev)  # never raises, whatever the monitor does
    if p is None:
        assert (ok, run) == (False, None) and "unknown request_id" in msg and not calls
    elif p.get("answered"):
        assert (ok, run) == (False, None) and "already answered" in msg and not calls
    elif filt.clock.t > p["expires"]:
        assert (ok, run) == (False, None) and "expired" in msg and not calls
    elif not accept:
        assert (ok, run) == (True, None) and not calls
    else:
        # Executed only if the one re-check at this moment, of the proposed goal, is fresh and
        # <= threshold.
        goal = p["decision"].proposed_goal
        assert len(calls) == (0 if ev is None else 1)
        assert all(torch.equal(g, goal.reshape(1, -1)) for g, _ in calls)
        v = checked_value(calls, goal)
        if v is None:
            assert (ok, run) == (False, None), (msg, calls)
        else:
            assert ok and run is not None and run.status == Status.APPROVED
            assert run.request_id == rid and torch.equal(run.proposed_goal, goal)
            assert run.proposed_value == v and run.proposed == p["decision"].proposed
    if p is not None:
        p["answered"] = True


@props(400)
@given(EPISODES, st.randoms(use_true_random=False))
def test_filter_hands_on_only_freshly_checked_safe_goals(episodes, rnd):
    filt, model = make_filter(), Model()
    for (request, behaviours), step, answers in episodes:
        filt.clock.t += step
        d = check_decide(filt, model, request, behaviours)
        for target, accept, rechecks, wait in answers:
            filt.clock.t += wait
            if target == "own":
                rid = d.request_id
            elif target == "earlier":
                rid = rnd.choice(model.ids) if model.ids else "never-sent"
            else:
                rid = "never-sent"
            check_respond(filt, model, rid, accept, rechecks)


# Suggestions for sure: the request is unsafe, then every sample is safe (V <= -0.1), both
# on fresh states; only a duplicate id can stop one.
SUGGESTIONS = st.lists(
    st.tuples(
        IDS,
        st.floats(-3.0, 3.0),
        st.sampled_from([0.0, 0.2, 0.5]),
        st.sampled_from([-1.0, -0.1]),
        STEPS,
    ),
    min_size=1,
    max_size=3,
)
ANSWERS = st.lists(
    st.tuples(st.integers(-1, 3), st.sampled_from([True, True, False]), RECHECKS, STEPS),
    min_size=1,
    max_size=6,
)


@props(400)
@given(SUGGESTIONS, ANSWERS)
def test_filter_executes_a_suggestion_only_after_a_fresh_safe_recheck(suggestions, answers):
    filt, model = make_filter(), Model()
    rids = []
    for rid, y, age, v, step in suggestions:
        filt.clock.t += step
        request = Request(rid, CONTINUOUS, (3.0, y, 0.0))
        d = check_decide(filt, model, request, [("const", 0.7, age), ("const", v, age)])
        assert d.status == Status.ALTERNATIVE or "duplicate" in d.reason
        rids.append(d.request_id)
    for pick, accept, rechecks, wait in answers:
        filt.clock.t += wait
        rid = rids[pick % len(rids)] if pick >= 0 else "never-sent"
        check_respond(filt, model, rid, accept, rechecks)


# ------------------------------------------------ regressions for what these properties found


def safe_band(goals):
    return Evaluation((goals[:, 0] - 1.0).abs() - 0.5, 0.0)


def test_an_assigned_request_id_never_collides_with_a_client_id():
    # Was: the empty id became salt-1, which the client had used, and the request was refused
    # as a duplicate under the empty request_id "".
    filt = make_filter()
    assert (
        filt.decide(Request("salt-1", CONTINUOUS, (3.0, 1.0, 0.0)), safe_band).status
        == Status.APPROVED
    )
    d = filt.decide(Request("", CONTINUOUS, (3.0, 1.0, 0.0)), safe_band)
    assert d.request_id and d.request_id != "salt-1"
    assert d.status == Status.APPROVED


def test_respond_never_raises_when_the_recheck_fails():
    # Was: a monitor error other than EvaluatorUnavailableError escaped from respond() (decide()
    # turns it into UNAVAILABLE), after the suggestion had been marked answered.
    filt = make_filter()
    unsafe_then_safe = Scripted([("const", 1.0, 0.0), ("const", -1.0, 0.0)])
    assert (
        filt.decide(Request("r", CONTINUOUS, (3.0, 2.5, 0.0)), unsafe_then_safe).status
        == Status.ALTERNATIVE
    )

    def broken(goals):
        raise RuntimeError("monitor bug")

    ok, _, run = filt.respond("r", True, broken)
    assert not ok and run is None
