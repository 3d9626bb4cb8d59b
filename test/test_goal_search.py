"""Goal search against a real Monitor with an analytic value, and truncated_normal.

Protects argmin_g d(g, g_h) s.t. V <= threshold: the closest feasible sample (not the first),
variance doubling, enumeration with ties by value, exact result fields and messages, and the
exact truncated normal the samples come from.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs.base import Box, Environment
from salt_ros.safety.goal_search import (
    ALTERNATIVE,
    NO_SAFE_GOAL,
    REQUESTED,
    ContinuousSearchConfig,
    alternatives_at_thresholds,
    choose_inset,
    closest,
    continuous_goal_search,
    discrete_goal_search,
    draw_round,
    euclidean,
    inset_points,
    search_goals,
    truncated_normal,
)
from salt_ros.similarity.base import SimilarityUnavailableError

STATE = torch.tensor([-3.0, 0.0, 1.0])
LOW, HIGH = torch.tensor([-3.0]), torch.tensor([3.0])


def replay(seed, rounds, requested, cfg):
    """Re-draw the candidates of each round the search made, with the same seed."""
    gen = torch.Generator().manual_seed(seed)
    out, sigma2 = [], cfg.sigma2
    for _ in range(rounds):
        out.append(
            truncated_normal(torch.tensor([requested]), sigma2**0.5, LOW, HIGH, cfg.samples, gen)
        )
        sigma2 *= 2.0
    return out


# --------------------------------------------------------------- monitor itself


def test_analytic_monitor_values_and_validation(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    v = mon.values(STATE.expand(3, -1), torch.tensor([[1.0], [0.7], [-1.0]]))
    assert v.tolist() == pytest.approx([-0.3, 0.0, 1.7])
    assert mon.values_at(STATE, torch.tensor([[1.2], [2.0]])).tolist() == pytest.approx(
        [-0.1, 0.7]
    )
    with pytest.raises(InvalidInputError, match="2 states but 3 goals"):
        mon.values(STATE.expand(2, -1), torch.zeros(3, 1))
    with pytest.raises(InvalidInputError):
        mon.values(torch.tensor([[0.0, float("nan"), 0.0]]), torch.zeros(1, 1))
    with pytest.raises(InvalidInputError):
        mon.values(STATE.reshape(1, -1), torch.tensor([[3.5]]))


# --------------------------------------------------------------- continuous search


def test_requested_goal_is_approved_when_feasible(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    res = continuous_goal_search(
        mon, STATE, torch.tensor([1.1]), generator=torch.Generator().manual_seed(0)
    )
    assert res.status == REQUESTED
    assert res.goal.tolist() == pytest.approx([1.1])
    assert res.value == pytest.approx(-0.2) and res.requested_value == pytest.approx(-0.2)
    assert res.distance == 0.0 and res.candidates_evaluated == 1 and res.rounds == 0
    assert len(mon.calls) == 1 and mon.calls[0].shape == (1, 4)


def test_threshold_decides_feasibility(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    cfg = ContinuousSearchConfig(threshold=0.5)
    res = continuous_goal_search(mon, STATE, torch.tensor([1.7]), cfg)  # V = 0.4
    assert res.status == REQUESTED and res.value == pytest.approx(0.4)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_alternative_is_the_closest_feasible_sample(analytic_monitor, seed):
    mon = analytic_monitor(1.0, 0.3)  # feasible for g_y in [0.7, 1.3]
    cfg = ContinuousSearchConfig(samples=100, sigma2=0.1, max_rounds=6)
    res = continuous_goal_search(
        mon, STATE, torch.tensor([0.0]), cfg, generator=torch.Generator().manual_seed(seed)
    )
    assert res.status == ALTERNATIVE
    assert res.requested_value == pytest.approx(0.7)
    g = float(res.goal[0])
    assert 0.7 <= g <= 1.3
    assert res.value == pytest.approx(abs(g - 1.0) - 0.3, abs=1e-6)
    assert res.distance == pytest.approx(abs(g), abs=1e-6)
    assert res.candidates_evaluated == 1 + 100 * res.rounds
    assert len(mon.calls) == 1 + res.rounds  # one batched monitor call per round
    rounds = replay(seed, res.rounds, 0.0, cfg)
    for cand in rounds[:-1]:  # earlier rounds had nothing feasible
        assert not bool(((cand - 1.0).abs() - 0.3 <= 0).any())
    last = rounds[-1][:, 0]
    feasible = last[(last - 1.0).abs() - 0.3 <= 0]
    assert feasible.numel() >= 1
    best = feasible[feasible.abs().argmin()]
    assert g == float(best)
    assert bool((feasible.abs() >= res.distance - 1e-7).all())


def test_variance_doubling_reaches_a_far_feasible_region(analytic_monitor):
    mon = analytic_monitor(2.5, 0.5)  # feasible for g_y in [2, 3], requested 0: 6 sigma away
    cfg = ContinuousSearchConfig(samples=100, sigma2=0.1, max_rounds=10)
    res = continuous_goal_search(
        mon, STATE, torch.tensor([0.0]), cfg, generator=torch.Generator().manual_seed(0)
    )
    assert res.status == ALTERNATIVE
    assert res.rounds > 1, "a first round at sigma^2 = 0.1 cannot reach 6 sigma"
    assert 2.0 <= float(res.goal[0]) <= 3.0
    last = replay(0, res.rounds, 0.0, cfg)[-1][:, 0]
    feasible = last[(last - 2.5).abs() - 0.5 <= 0]
    assert float(res.goal[0]) == float(feasible.min())
    # Without the doubling (one round only) the same draw finds nothing.
    one = continuous_goal_search(
        analytic_monitor(2.5, 0.5),
        STATE,
        torch.tensor([0.0]),
        ContinuousSearchConfig(samples=100, sigma2=0.1, max_rounds=1),
        generator=torch.Generator().manual_seed(0),
    )
    assert one.status == NO_SAFE_GOAL


def test_no_safe_goal(analytic_monitor):
    mon = analytic_monitor(0.0, -1.0)  # V = |g_y| + 1 >= 1 everywhere
    cfg = ContinuousSearchConfig(samples=50, sigma2=0.1, max_rounds=4)
    res = continuous_goal_search(
        mon, STATE, torch.tensor([0.5]), cfg, generator=torch.Generator().manual_seed(4)
    )
    assert res.status == NO_SAFE_GOAL
    assert res.goal is None
    assert math.isnan(res.distance)
    assert res.rounds == 4 and res.candidates_evaluated == 1 + 50 * 4
    assert res.requested_value == pytest.approx(1.5)
    allc = torch.cat(replay(4, 4, 0.5, cfg))[:, 0]
    assert res.value == pytest.approx(min(1.5, float(allc.abs().min()) + 1.0), abs=1e-6)
    assert "no feasible goal in 200 samples over 4 rounds" in res.reason
    assert "0.8" in res.reason  # final sigma^2 = 0.1 * 2^3


def test_invalid_requests_raise(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    with pytest.raises(InvalidInputError):
        continuous_goal_search(mon, torch.tensor([0.0, float("nan"), 0.0]), torch.tensor([0.0]))
    with pytest.raises(InvalidInputError):
        continuous_goal_search(mon, STATE, torch.tensor([3.5]))
    with pytest.raises(InvalidInputError):
        continuous_goal_search(mon, STATE, torch.tensor([float("inf")]))
    with pytest.raises(InvalidInputError):
        continuous_goal_search(mon, torch.zeros(4), torch.tensor([0.0]))
    with pytest.raises(InvalidInputError):
        continuous_goal_search(mon, STATE, torch.tensor([0.0, 1.0]))
    assert mon.calls == []  # nothing reached the monitor


@pytest.mark.parametrize(
    "kw", [{"samples": 0}, {"max_rounds": 0}, {"sigma2": 0.0}, {"sigma2": float("nan")}]
)
def test_bad_search_config(kw):
    with pytest.raises(ValueError):
        ContinuousSearchConfig(**kw)


# --------------------------------------------------------------- truncated normal


def _truncated_mean(mu, sd, a, b):
    phi = lambda z: math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)  # noqa: E731
    cdf = lambda z: 0.5 * (1 + math.erf(z / math.sqrt(2)))  # noqa: E731
    al, be = (a - mu) / sd, (b - mu) / sd
    return mu + sd * (phi(al) - phi(be)) / (cdf(be) - cdf(al))


@pytest.mark.parametrize("mu, sd", [(0.0, 0.3), (2.5, 1.0), (-3.0, 2.0), (1.0, 10.0)])
def test_truncated_normal_bounds_and_mean(mu, sd):
    gen = torch.Generator().manual_seed(0)
    x = truncated_normal(torch.tensor([mu]), sd, LOW, HIGH, 20000, gen)
    assert x.shape == (20000, 1) and x.dtype == torch.float32
    assert bool((x >= -3.0).all()) and bool((x <= 3.0).all())
    expected = _truncated_mean(mu, sd, -3.0, 3.0)
    assert float(x.mean()) == pytest.approx(expected, abs=0.03)
    if mu == 2.5:
        assert expected == pytest.approx(1.9908, abs=1e-3)  # by hand: 2.5 - 0.3521 / 0.6915


def test_truncated_normal_untruncated_moments_and_seeding():
    g1, g2 = torch.Generator().manual_seed(9), torch.Generator().manual_seed(9)
    a = truncated_normal(torch.tensor([0.5]), 0.1, LOW, HIGH, 20000, g1)
    b = truncated_normal(torch.tensor([0.5]), 0.1, LOW, HIGH, 20000, g2)
    assert torch.equal(a, b)
    assert float(a.mean()) == pytest.approx(0.5, abs=0.005)
    assert float(a.std()) == pytest.approx(0.1, abs=0.005)


def test_truncated_normal_multi_dimensional():
    gen = torch.Generator().manual_seed(1)
    x = truncated_normal(
        torch.tensor([0.0, 0.9]),
        1.0,
        torch.tensor([-1.0, -3.0]),
        torch.tensor([1.0, 1.0]),
        5000,
        gen,
    )
    assert x.shape == (5000, 2)
    assert bool((x[:, 0].abs() <= 1.0).all()) and bool((x[:, 1] >= -3.0).all())
    assert bool((x[:, 1] <= 1.0).all())
    assert float(x[:, 0].mean()) == pytest.approx(0.0, abs=0.03)


# --------------------------------------------------------------- discrete search

CANDS = torch.tensor([[-2.0], [0.0], [0.8], [1.05], [2.5]])


def test_discrete_requested_feasible(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    res = discrete_goal_search(mon, STATE, CANDS, 2, euclidean(CANDS, CANDS[2]))
    assert res.status == REQUESTED and res.goal.tolist() == pytest.approx([0.8])
    assert res.value == pytest.approx(-0.1) and res.candidates_evaluated == 5
    assert len(mon.calls) == 1 and mon.calls[0].shape == (5, 4)


def test_discrete_picks_nearest_feasible(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)  # feasible: 0.8 (V -0.1), 1.05 (V -0.25)
    d = euclidean(CANDS, CANDS[1])
    torch.testing.assert_close(d, torch.tensor([2.0, 0.0, 0.8, 1.05, 2.5]))
    res = discrete_goal_search(mon, STATE, CANDS, 1, d)
    assert res.status == ALTERNATIVE
    assert res.goal.tolist() == pytest.approx([0.8])
    assert res.value == pytest.approx(-0.1) and res.requested_value == pytest.approx(0.7)
    assert res.distance == pytest.approx(0.8)


def test_discrete_ties_broken_by_lower_value(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    d = torch.tensor([2.0, 0.0, 1.0, 1.0, 3.0])  # 0.8 and 1.05 equally similar to the request
    res = discrete_goal_search(mon, STATE, CANDS, 1, d)
    assert res.status == ALTERNATIVE
    assert res.goal.tolist() == pytest.approx([1.05])
    assert res.value == pytest.approx(-0.25) and res.distance == 1.0


def test_discrete_no_safe_goal(analytic_monitor):
    mon = analytic_monitor(-2.8, 0.1)  # feasible only for g_y in [-2.9, -2.7]
    res = discrete_goal_search(mon, STATE, CANDS, 1, euclidean(CANDS, CANDS[1]))
    assert res.status == NO_SAFE_GOAL and res.goal is None
    assert res.value == pytest.approx(0.7)  # lowest value: the candidate -2.0
    assert "none of the 5 candidates" in res.reason


def test_discrete_invalid_inputs(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    d = euclidean(CANDS, CANDS[1])
    with pytest.raises(InvalidInputError):
        discrete_goal_search(mon, STATE, CANDS, 5, d)
    with pytest.raises(InvalidInputError):
        discrete_goal_search(mon, STATE, CANDS, -1, d)
    # Bad distances are the measure's fault, not the request's: no decision can be checked.
    with pytest.raises(SimilarityUnavailableError, match="distances for 5 candidates"):
        discrete_goal_search(mon, STATE, CANDS, 1, d[:4])
    with pytest.raises(SimilarityUnavailableError, match="non-finite"):
        discrete_goal_search(mon, STATE, CANDS, 1, torch.tensor([0.0, float("nan"), 1, 1, 1]))
    with pytest.raises(InvalidInputError):
        discrete_goal_search(mon, torch.tensor([float("nan"), 0.0, 0.0]), CANDS, 1, d)
    with pytest.raises(InvalidInputError):
        discrete_goal_search(mon, STATE, torch.tensor([[0.0], [4.0]]), 0, torch.tensor([0.0, 4.0]))


def test_closest_lexicographic():
    assert closest(torch.tensor([0.5, 0.2, 0.2, 0.9]), torch.tensor([0.0, -0.1, -0.3, -5.0])) == 2
    assert closest(torch.tensor([0.3]), torch.tensor([1.0])) == 0


def test_monitor_rejects_non_tensor_input_with_invalid_input_error(analytic_monitor):
    import numpy as np

    mon = analytic_monitor(1.0, 0.3)
    with pytest.raises(InvalidInputError):
        mon.values(np.zeros((1, 3), dtype=np.float32), torch.zeros(1, 1))


# ------------------------------------------------- exact results (what a log or a person reads)
def test_search_config_reads_its_section_and_names_bad_values():
    from salt_ros.safety.goal_search import search_config

    cfg = search_config({"search": {"samples": 7, "threshold": -0.1}, "other": {"samples": 1}})
    assert cfg == ContinuousSearchConfig(samples=7, threshold=-0.1)
    assert search_config({}) == ContinuousSearchConfig()
    with pytest.raises(ValueError) as err:
        ContinuousSearchConfig(samples=0)
    assert str(err.value) == (
        "search needs samples >= 1, max_rounds >= 1 and sigma2 > 0, got 0, 6, 0.1"
    )


def test_non_tensor_inputs_are_named(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)
    with pytest.raises(InvalidInputError) as err:
        continuous_goal_search(mon, [0.0, 0.0, 0.0], torch.tensor([0.0]))
    assert str(err.value) == "state must be a torch.Tensor, got list"
    with pytest.raises(InvalidInputError) as err:
        continuous_goal_search(mon, STATE, 0.5)
    assert str(err.value) == "requested goal must be a torch.Tensor, got float"


def test_the_distance_of_the_caller_is_used(analytic_monitor):
    mon = analytic_monitor(0.0, 0.5)  # feasible for g_y in [-0.5, 0.5]; request 2.0

    def prefer_low(a, b):  # a distance that prefers the lowest g_y
        return a[:, 0] + 10.0

    gen = torch.Generator().manual_seed(0)
    res = continuous_goal_search(mon, STATE, torch.tensor([2.0]), None, gen, prefer_low)
    cands = torch.cat([c for c in mon.calls[1:]])[:, 3]
    feasible = cands[(cands.abs() <= 0.5)]
    assert res.status == ALTERNATIVE and float(res.goal[0]) == float(feasible.min())
    assert res.distance == pytest.approx(float(feasible.min()) + 10.0)


def test_a_double_request_gives_a_float32_goal():
    from salt_ros.envs.dubins import DubinsCorridor
    from salt_ros.safety.goal_search import search_goals

    env = DubinsCorridor()
    res = search_goals(env, lambda g: g[:, 0] - 5.0, torch.tensor([1.0], dtype=torch.float64))
    assert res.status == REQUESTED and res.goal.dtype == torch.float32


def test_enumeration_results_in_full():
    from salt_ros.safety.goal_search import enumerate_goals

    v = torch.tensor([0.5, -0.2, 0.3])
    cands = torch.tensor([[0.0], [1.0], [2.0]])
    res = enumerate_goals(lambda g: v, cands, 0, torch.tensor([0.0, 1.0, 2.0]))
    assert (res.status, res.value, res.requested_value) == (ALTERNATIVE, pytest.approx(-0.2), 0.5)
    assert (res.distance, res.candidates_evaluated, res.rounds) == (1.0, 3, 1)
    res = enumerate_goals(lambda g: v, cands, 1, torch.zeros(3))
    assert (res.status, res.value, res.requested_value, res.distance) == (
        REQUESTED,
        pytest.approx(-0.2),
        pytest.approx(-0.2),
        0.0,
    )
    assert (res.candidates_evaluated, res.rounds) == (3, 1)
    res = enumerate_goals(lambda g: v + 1.0, cands, 0, torch.zeros(3))
    assert res.status == NO_SAFE_GOAL and res.requested_value == 1.5
    assert math.isnan(res.distance) and (res.candidates_evaluated, res.rounds) == (3, 1)
    # The default threshold is 0: V = 0.5 is not safe, V = 0 is.
    res = enumerate_goals(lambda g: torch.tensor([0.5, 0.0, 0.0]), cands, 0, torch.zeros(3))
    assert res.status == ALTERNATIVE
    with pytest.raises(InvalidInputError) as err:
        enumerate_goals(lambda g: v, cands, 3, torch.zeros(3))
    assert str(err.value) == "requested index 3 not among 3 candidates"
    with pytest.raises(SimilarityUnavailableError) as err:
        enumerate_goals(lambda g: v, cands, 0, torch.zeros(2))
    assert str(err.value) == (
        "the similarity measure gave [2] distances for 3 candidates, or non-finite ones"
    )


def test_discrete_search_passes_its_threshold_on(analytic_monitor):
    mon = analytic_monitor(1.0, 0.3)  # V(0.8) = -0.1, V(1.05) = -0.25
    d = euclidean(CANDS, CANDS[2])
    res = discrete_goal_search(mon, STATE, CANDS, 2, d, threshold=-0.2)
    assert res.status == ALTERNATIVE and res.goal.tolist() == pytest.approx([1.05])


@pytest.mark.parametrize(
    "centre, radius, requested",
    [(1.0, 0.3, 0.0), (2.5, 0.5, 0.0), (0.0, -1.0, 0.5), (0.2, 0.4, 0.1), (-2.6, 0.2, 1.0)],
)
@pytest.mark.parametrize("seed", range(5))
def test_one_call_gives_the_round_by_round_answer(
    analytic_monitor, centre, radius, requested, seed
):
    """All rounds in one evaluator call: the same goal, value, distance and round."""
    base = dict(samples=40, sigma2=0.1, max_rounds=6, threshold=0.0)
    out = {}
    for one in (False, True):
        mon = analytic_monitor(centre, radius)
        gen = torch.Generator().manual_seed(seed)
        out[one] = continuous_goal_search(
            mon,
            STATE,
            torch.tensor([requested]),
            ContinuousSearchConfig(**base, one_call=one),
            generator=gen,
        )
        out[one, "calls"] = len(mon.calls)
        out[one, "next"] = torch.rand(3, generator=gen)  # where the generator was left
    assert torch.equal(out[False, "next"], out[True, "next"])  # the next request's draws too
    a, b = out[False], out[True]
    assert (a.status, a.rounds, a.requested_value) == (b.status, b.rounds, b.requested_value)
    assert (a.goal is None and b.goal is None) or torch.equal(a.goal, b.goal)
    assert a.value == b.value and (a.distance == b.distance or math.isnan(a.distance))
    if a.status == REQUESTED:
        assert out[True, "calls"] == 1 and b.candidates_evaluated == 1
    else:
        assert out[True, "calls"] == 2 and b.candidates_evaluated == 1 + 40 * 6
    if a.status == NO_SAFE_GOAL:
        assert a.reason == b.reason.replace(str(b.candidates_evaluated - 1), "240")


def test_one_call_without_a_generator_draws_from_torch_default_generator(analytic_monitor):
    """generator=None means torch's default generator, in both modes, with the same answer."""
    cfg = dict(samples=40, sigma2=0.1, max_rounds=6, threshold=0.0)
    out = {}
    for one in (False, True):
        torch.manual_seed(7)
        out[one] = continuous_goal_search(
            analytic_monitor(1.0, 0.2),
            STATE,
            torch.tensor([2.0]),
            ContinuousSearchConfig(**cfg, one_call=one),
            generator=None,
        )
        out[one, "next"] = torch.rand(3)  # the default generator was left where it would be
    assert out[True].status == out[False].status == ALTERNATIVE
    assert torch.equal(out[True].goal, out[False].goal)
    assert torch.equal(out[True, "next"], out[False, "next"])


# ------------------------------------------- every threshold from one set of draws (calibration)


class PlaneGoals:
    """A goal space of two dimensions, (g_y, g_z) in [-3, 3] x [-1, 1], for the search alone."""

    goal_space = Box((-3.0, -1.0), (3.0, 1.0), ("g_y", "g_z"))
    check_goals = Environment.check_goals


def ring(centre, half_width, calls):
    """V = |g_y - centre| - half_width over goals [M, d], recording every batch asked about."""

    def evaluate(goals):
        calls.append(goals.clone())
        return (goals[:, 0] - centre).abs() - half_width

    return evaluate


def replay_rounds(env, requested, cfg, seed):
    """Every round's draws, in order, from a generator seeded ``seed``: sigma^2 doubling."""
    gen = torch.Generator().manual_seed(seed)
    low, high = env.goal_space.low_tensor(), env.goal_space.high_tensor()
    out = []
    for r in range(cfg.max_rounds):
        sd = (cfg.sigma2 * 2**r) ** 0.5
        out.append(truncated_normal(requested, sd, low, high, cfg.samples, gen))
    return out


def by_hand(rounds, values, t, requested):
    """The first round with a sample of V <= t, and its nearest such sample: (goal, d, v)."""
    for cand, v in zip(rounds, values, strict=True):
        ok = torch.nonzero(v <= t)[:, 0]
        if ok.numel():
            d = (cand[ok] - requested).norm(dim=1)
            i = int(ok[d.argmin()])
            return cand[i], float(d.min()), float(v[i])
    return None


# Unsorted, with thresholds met in the first round, only in a later one, in none (below the
# lowest value, -half_width) and at once (above every value).
GRID = [0.0, -0.4, 0.25, -0.29, 3.5, -0.1, -0.2999]


@pytest.mark.parametrize(
    "centre, half_width, requested", [(1.0, 0.3, 0.0), (2.5, 0.3, 0.0), (-2.0, 0.3, 1.5)]
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_alternatives_at_thresholds_are_the_search_at_each_threshold(
    env, centre, half_width, requested, seed
):
    # The config's own threshold plays no part: every threshold comes from the list.
    cfg = ContinuousSearchConfig(samples=30, sigma2=0.1, max_rounds=5, threshold=7.0)
    req = torch.tensor([requested])
    calls = []
    found = alternatives_at_thresholds(
        env, ring(centre, half_width, calls), req, GRID, cfg, torch.Generator().manual_seed(seed)
    )
    assert len(found) == len(GRID)
    # One evaluator call: every round's draws (sigma^2 doubling), from the caller's generator.
    rounds = replay_rounds(env, req, cfg, seed)
    assert len(calls) == 1 and torch.equal(calls[0], torch.cat(rounds))
    assert calls[0].shape == (30 * 5, 1) and calls[0].dtype == torch.float32
    values = [(c[:, 0] - centre).abs() - half_width for c in rounds]
    kinds = set()
    for t, alt in zip(GRID, found, strict=True):
        # What the search itself returns for a rejected request, threshold t, the same seed.
        res = search_goals(
            env,
            ring(centre, half_width, []),
            req,
            dataclasses.replace(cfg, threshold=t),
            torch.Generator().manual_seed(seed),
        )
        want = by_hand(rounds, values, t, req)
        if want is None:
            assert alt is None and res.status == NO_SAFE_GOAL
            kinds.add("none")
            continue
        goal, d, v = alt
        assert torch.equal(goal, want[0]) and d == want[1] and v == want[2]
        assert d == float((goal - req).abs()[0])
        assert v == float((goal[0] - centre).abs() - half_width) and v <= t
        assert goal.shape == (1,) and goal.dtype == torch.float32
        if res.status == REQUESTED:  # V(requested) <= t: the search stops there
            assert t >= abs(requested - centre) - half_width
            kinds.add("requested")
            continue
        assert res.status == ALTERNATIVE
        assert torch.equal(goal, res.goal) and d == res.distance and v == res.value
        kinds.add(res.rounds)
    assert "none" in kinds  # -0.4 is below every value


def test_alternatives_reach_the_last_round_and_no_further(env):
    """A feasible region only the last round reaches; with one round fewer, nothing."""
    cfg = ContinuousSearchConfig(samples=100, sigma2=0.1, max_rounds=10)
    req = torch.tensor([0.0])
    res = search_goals(env, ring(2.5, 0.5, []), req, cfg, torch.Generator().manual_seed(0))
    assert res.status == ALTERNATIVE and res.rounds > 1
    last = res.rounds
    cfg = dataclasses.replace(cfg, max_rounds=last)
    calls = []
    (alt,) = alternatives_at_thresholds(
        env, ring(2.5, 0.5, calls), req, [0.0], cfg, torch.Generator().manual_seed(0)
    )
    assert torch.equal(alt[0], res.goal) and alt[1] == res.distance and alt[2] == res.value
    assert calls[0].shape == (100 * last, 1)
    fewer = dataclasses.replace(cfg, max_rounds=last - 1)
    assert alternatives_at_thresholds(
        env, ring(2.5, 0.5, []), req, [0.0], fewer, torch.Generator().manual_seed(0)
    ) == [None]


def test_alternatives_take_the_nearest_feasible_sample_of_the_first_feasible_round(env):
    """Round 1 has far feasible samples, round 2 nearer ones: round 1's nearest is the answer."""
    cfg = ContinuousSearchConfig(samples=4, sigma2=0.1, max_rounds=2)
    drawn = replay_rounds(env, torch.tensor([0.0]), cfg, 3)
    r1, r2 = drawn[0][:, 0], drawn[1][:, 0]
    # V by position in the batch: round 1 feasible at samples 0 and 2, round 2 at every one.
    table = torch.tensor([-1.0, 2.0, -0.5, 2.0, -3.0, -3.0, -3.0, -3.0])
    (alt,) = alternatives_at_thresholds(
        env, lambda g: table, torch.tensor([0.0]), [0.0], cfg, torch.Generator().manual_seed(3)
    )
    i = 0 if abs(float(r1[0])) <= abs(float(r1[2])) else 2
    assert float(alt[0][0]) == float(r1[i]) and alt[2] == float(table[i])
    assert alt[1] == abs(float(r1[i]))
    assert not bool((r2 == alt[0][0]).any())
    # At threshold -2 only round 2 qualifies; all its V tie, so the nearest of round 2.
    (alt,) = alternatives_at_thresholds(
        env, lambda g: table, torch.tensor([0.0]), [-2.0], cfg, torch.Generator().manual_seed(3)
    )
    assert float(alt[0][0]) == float(r2[r2.abs().argmin()]) and alt[2] == -3.0
    assert alt[1] == float(r2.abs().min())


def test_alternatives_default_config_and_a_double_request(env):
    """config=None is the paper's search (6 rounds of 100); the goal comes back in float32."""
    calls = []
    req = torch.tensor([0.0], dtype=torch.float64)
    found = alternatives_at_thresholds(
        env, ring(1.0, 0.3, calls), req, [0.0, -1.0], None, torch.Generator().manual_seed(5)
    )
    rounds = replay_rounds(env, torch.tensor([0.0]), ContinuousSearchConfig(), 5)
    assert len(calls) == 1 and torch.equal(calls[0], torch.cat(rounds))
    assert calls[0].dtype == torch.float32
    res = search_goals(env, ring(1.0, 0.3, []), req, None, torch.Generator().manual_seed(5))
    assert torch.equal(found[0][0], res.goal) and found[0][0].dtype == torch.float32
    assert found[1] is None
    assert alternatives_at_thresholds(env, ring(1.0, 0.3, []), req, [], None) == []


def test_alternatives_in_a_two_dimensional_goal_space():
    """Each goal is a row [goal_dim]; the distance is over both dimensions."""
    env = PlaneGoals()
    cfg = ContinuousSearchConfig(samples=50, sigma2=0.2, max_rounds=4)
    req = torch.tensor([0.0, 0.5])
    calls = []
    found = alternatives_at_thresholds(
        env, ring(1.2, 0.3, calls), req, [0.0, -0.2, -0.5], cfg, torch.Generator().manual_seed(2)
    )
    rounds = replay_rounds(env, req, cfg, 2)
    assert torch.equal(calls[0], torch.cat(rounds)) and calls[0].shape == (200, 2)
    for t, alt in zip([0.0, -0.2], found, strict=False):
        res = search_goals(
            env,
            ring(1.2, 0.3, []),
            req,
            dataclasses.replace(cfg, threshold=t),
            torch.Generator().manual_seed(2),
        )
        assert res.status == ALTERNATIVE and torch.equal(alt[0], res.goal)
        assert alt[0].shape == (2,) and alt[1] == res.distance and alt[2] == res.value
        assert alt[1] == pytest.approx(float((alt[0] - req).norm()), rel=1e-6)
    assert found[2] is None
    with pytest.raises(InvalidInputError):
        alternatives_at_thresholds(env, ring(1.2, 0.3, []), torch.tensor([0.0, 1.5]), [0.0], cfg)


def test_alternatives_use_the_callers_distance(env):
    def prefer_low(a, b):  # prefers the lowest g_y, whatever the request
        return a[:, 0] + 10.0

    cfg = ContinuousSearchConfig(samples=40, max_rounds=6)
    req = torch.tensor([2.0])
    (alt,) = alternatives_at_thresholds(
        env, ring(0.0, 0.5, []), req, [0.0], cfg, torch.Generator().manual_seed(0), prefer_low
    )
    res = search_goals(
        env, ring(0.0, 0.5, []), req, cfg, torch.Generator().manual_seed(0), prefer_low
    )
    assert res.status == ALTERNATIVE and torch.equal(alt[0], res.goal)
    cand = replay_rounds(env, req, cfg, 0)[res.rounds - 1][:, 0]
    assert float(alt[0][0]) == float(cand[cand.abs() <= 0.5].min())
    assert alt[1] == float(alt[0][0] + 10.0) == res.distance  # float32, as computed


def test_alternatives_refuse_an_evaluator_answering_the_wrong_number_of_goals(env):
    """Values for fewer (or more) goals than drawn are an error, not "nothing feasible"."""
    cfg = ContinuousSearchConfig(samples=10, max_rounds=3)
    for n in (20, 40):
        with pytest.raises(ValueError):
            alternatives_at_thresholds(
                env, lambda g, n=n: torch.ones(n), torch.tensor([0.0]), [0.0], cfg
            )


def test_draw_round_doubles_sigma2_per_round(env):
    cfg = ContinuousSearchConfig(samples=7, sigma2=0.05)
    low, high = env.goal_space.low_tensor(), env.goal_space.high_tensor()
    for r, sigma2 in [(1, 0.05), (2, 0.1), (4, 0.4)]:
        got = draw_round(env, torch.tensor([0.5]), cfg, r, torch.Generator().manual_seed(r))
        want = truncated_normal(
            torch.tensor([0.5]), sigma2**0.5, low, high, 7, torch.Generator().manual_seed(r)
        )
        assert torch.equal(got, want) and got.shape == (7, 1)


def test_the_requested_goal_and_the_alternatives_have_thresholds_of_their_own(analytic_monitor):
    """A monitor's operating point: approve at one threshold, suggest at another."""
    from salt_ros.safety.goal_search import enumerate_goals

    mon = analytic_monitor(1.0, 0.3)  # V = |g - 1| - 0.3
    evaluate = lambda g: mon.values_at(STATE, g)  # noqa: E731
    d = euclidean(CANDS, CANDS[2])
    # 0.8 has V = -0.1: approved at tau_a = 0, refused at tau_a = -0.2 ...
    assert enumerate_goals(evaluate, CANDS, 2, d, approve=0.0, suggest=-0.2).status == REQUESTED
    res = enumerate_goals(evaluate, CANDS, 2, d, approve=-0.2, suggest=-0.2)
    assert res.status == ALTERNATIVE and res.goal.tolist() == pytest.approx([1.05])  # V -0.25
    # ... and an alternative must pass tau_b, not tau_a
    res = enumerate_goals(evaluate, CANDS, 2, d, approve=-0.2, suggest=-0.3)
    assert res.status == NO_SAFE_GOAL
    # the continuous search alike: V(1.1) = -0.2 is refused at tau_a = -0.25, and every
    # alternative it proposes passes tau_b = -0.28 (and so lies within 0.02 of 1.0)
    for seed in range(4):
        res = search_goals(
            mon.env,
            evaluate,
            torch.tensor([1.1]),
            ContinuousSearchConfig(threshold=5.0),  # the arguments win over the config's
            torch.Generator().manual_seed(seed),
            approve=-0.25,
            suggest=-0.28,
        )
        assert res.status == ALTERNATIVE and res.value <= -0.28
        assert res.requested_value == pytest.approx(-0.2)
        assert abs(float(res.goal[0]) - 1.0) <= 0.02 + 1e-6


@pytest.mark.parametrize(
    "half_width, requested",
    [
        (0.3, 0.0),  # the safe interval [0.7, 1.3] from below: 0.2 inside fits
        (0.08, 0.0),  # [0.92, 1.08]: often only half of it fits
        (0.04, 0.0),  # [0.96, 1.04]: often neither: the closest goal itself
        (0.3, 2.5),  # from above: the ray points down
    ],
)
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_an_inset_moves_the_proposal_into_the_safe_set_along_the_ray(
    env, half_width, requested, seed
):
    inset_case(env, half_width, requested, seed)


def inset_case(env, half_width, requested, seed) -> list[float]:
    """Check one inset search against the rule by hand; the inset points that fitted."""
    cfg = ContinuousSearchConfig(samples=200, sigma2=0.1, max_rounds=6, inset=0.2)
    plain = dataclasses.replace(cfg, inset=0.0)
    req = torch.tensor([requested])
    gen = torch.Generator().manual_seed
    edge = search_goals(env, ring(1.0, half_width, []), req, plain, gen(seed))
    calls = []
    res = search_goals(env, ring(1.0, half_width, calls), req, cfg, gen(seed))
    assert edge.status == res.status == ALTERNATIVE
    # the rule by hand: 0.2, else 0.1 further from the request, else the closest goal
    g0 = float(edge.goal[0])
    away = 1.0 if g0 > requested else -1.0
    inside = [g0 + away * m for m in (0.2, 0.1) if abs(g0 + away * m - 1.0) <= half_width]
    want = inside[0] if inside else g0
    assert float(res.goal[0]) == pytest.approx(want, abs=1e-6)
    assert res.value == pytest.approx(abs(float(res.goal[0]) - 1.0) - half_width, abs=1e-6)
    assert res.value <= 0.0 and res.distance == pytest.approx(abs(float(res.goal[0]) - requested))
    # one more call with both inset points, counted
    assert calls[-1].shape == (2, 1) and res.candidates_evaluated == edge.candidates_evaluated + 2
    # the thresholds' form gives the same proposal from the same draws
    (alt,) = alternatives_at_thresholds(env, ring(1.0, half_width, []), req, [0.0], cfg, gen(seed))
    assert torch.equal(alt[0], res.goal) and alt[2] == pytest.approx(res.value)
    return inside


def test_the_inset_cases_are_all_seen(env):
    seen = set()
    for hw in (0.3, 0.08, 0.04):
        for seed in range(4):
            seen.add(len(inset_case(env, hw, 0.0, seed)))
    assert seen == {0, 1, 2}  # neither inset point fitted, only the half one, both


def test_an_inset_stays_in_the_goal_space(env):
    # safe near the top edge only: the ray points up, the inset is clipped at 3
    cfg = ContinuousSearchConfig(samples=200, sigma2=0.1, max_rounds=6, inset=0.5)
    res = search_goals(env, ring(3.0, 0.2, []), torch.tensor([2.0]), cfg, torch.Generator())
    assert res.status == ALTERNATIVE and float(res.goal[0]) == pytest.approx(3.0)


@pytest.mark.parametrize("inset", [-0.1, math.inf, math.nan])
def test_a_negative_or_unbounded_inset_is_refused(inset):
    with pytest.raises(ValueError, match="inset"):
        ContinuousSearchConfig(inset=inset)


def test_inset_points_go_along_the_ray_in_two_dimensions():
    """From (0, 0) through (1.2, 0.5), a ray of length 1.3: 0.26 and 0.13 further along it."""
    env = PlaneGoals()
    pts = inset_points(env, torch.tensor([0.0, 0.0]), torch.tensor([1.2, 0.5]), 0.26)
    assert pts.tolist() == [pytest.approx([1.44, 0.6]), pytest.approx([1.32, 0.55])]
    # clipped to the goal space ([-3, 3] x [-1, 1]): the ray leaves it through g_z = 1
    pts = inset_points(env, torch.tensor([0.0, 0.0]), torch.tensor([0.0, 0.9]), 0.5)
    assert pts.tolist() == [pytest.approx([0.0, 1.0]), pytest.approx([0.0, 1.0])]
    # a goal at the request itself has no ray: both points are the goal
    pts = inset_points(env, torch.tensor([0.5, 0.5]), torch.tensor([0.5, 0.5]), 0.26)
    assert pts.tolist() == [[0.5, 0.5], [0.5, 0.5]]


def test_choose_inset_takes_the_first_point_at_or_below_the_threshold():
    found = (torch.tensor([1.0, 0.0]), 1.0, -0.05)
    req = torch.tensor([0.0, 0.0])
    pts = torch.tensor([[1.2, 0.0], [1.1, 0.0]])
    # exactly at the threshold counts
    p, d, v = choose_inset(found, pts, torch.tensor([0.0, -0.1]), 0.0, req, euclidean)
    assert p.tolist() == pytest.approx([1.2, 0.0]) and d == pytest.approx(1.2) and v == 0.0
    p, d, v = choose_inset(found, pts, torch.tensor([0.1, -0.1]), 0.0, req, euclidean)
    assert p.tolist() == pytest.approx([1.1, 0.0]) and d == pytest.approx(1.1)
    assert v == pytest.approx(-0.1)
    assert choose_inset(found, pts, torch.tensor([0.1, 0.2]), 0.0, req, euclidean) is found
    # values that do not match the points are an error, not a shorter list
    with pytest.raises(ValueError):
        choose_inset(found, pts, torch.tensor([0.1, 0.2, 0.3]), 0.0, req, euclidean)
    # the distance is asked as every distance is: candidates [M, goal_dim]
    shapes = []

    def recording(cand, requested):
        shapes.append(tuple(cand.shape))
        return euclidean(cand, requested)

    choose_inset(found, pts, torch.tensor([0.1, -0.1]), 0.0, req, recording)
    assert shapes == [(1, 2)]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_an_inset_at_many_thresholds_is_the_search_at_each(env, seed):
    """The thresholds' form with an inset: each threshold's answer is the search's own."""
    cfg = ContinuousSearchConfig(samples=200, sigma2=0.1, max_rounds=6, inset=0.2)
    req = torch.tensor([0.0])
    grid = [0.0, -0.2, -0.25, 0.1]
    found = alternatives_at_thresholds(
        env, ring(1.0, 0.3, []), req, grid, cfg, torch.Generator().manual_seed(seed)
    )
    for t, alt in zip(grid, found, strict=True):
        res = search_goals(
            env, ring(1.0, 0.3, []), req, cfg, torch.Generator().manual_seed(seed), suggest=t
        )
        assert res.status == ALTERNATIVE
        assert torch.equal(alt[0], res.goal) and alt[1] == pytest.approx(res.distance)
        assert alt[2] == pytest.approx(res.value) and alt[2] <= t
