"""The goal filter's decision rules, with a real evaluator function (no ROS needed).

Protects the filter's promise: APPROVED only with a fresh value at or below the configured
threshold (never 0 by accident), the accept path re-checked against the same threshold, bad
input INVALID and missing or failing peers UNAVAILABLE with their reasons, ids, expiry, and
the full contents of every decision a person reads.
"""

import math

import pytest
import torch

from salt_ros.envs import make_env
from salt_ros.safety.goal_filter import (
    CONTINUOUS,
    DISCRETE,
    Evaluation,
    EvaluatorUnavailableError,
    FilterConfig,
    GoalFilter,
    Request,
    Status,
)
from salt_ros.safety.goal_search import ContinuousSearchConfig


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


OVERRIDE = "; uncalibrated: threshold {} set by parameter, no failure bound holds"


def band(centre, half, age=0.01):
    """Safe exactly for g_y within `half` of `centre`: V = |g_y - centre| - half."""

    def evaluate(goals):
        return Evaluation(values=(goals[:, 0] - centre).abs() - half, state_age=age)

    return evaluate


@pytest.fixture
def filt():
    cfg = FilterConfig(state_timeout=0.5, suggestion_ttl=10.0, search=ContinuousSearchConfig())
    return GoalFilter(make_env("dubins"), cfg, clock=Clock())


def req(y, rid="", x=3.0, kind=CONTINUOUS, obj="", intent=""):
    return Request(rid, kind, (x, y, 0.0), obj, intent)


def test_safe_goal_is_approved_with_its_value(filt):
    d = filt.decide(req(1.0, "a"), band(1.0, 0.3))
    assert d.status == Status.APPROVED and d.request_id == "a"
    assert d.requested_value == pytest.approx(-0.3) and d.distance == 0.0
    assert d.candidates_evaluated == 1


def test_unsafe_goal_gets_the_closest_safe_alternative(filt):
    d = filt.decide(req(2.0, "b"), band(1.0, 0.3))
    assert d.status == Status.ALTERNATIVE
    assert d.requested_value == pytest.approx(0.7)
    y = d.proposed.position[1]
    assert 0.7 <= y <= 1.3 and d.proposed_value <= 0
    assert d.distance == pytest.approx(2.0 - y, abs=1e-5)
    assert d.proposed.position[0] == 3.0


def test_an_inset_alternative_lies_inside_the_safe_set_and_the_reason_says_so():
    cfg = FilterConfig(
        state_timeout=0.5, suggestion_ttl=10.0, search=ContinuousSearchConfig(inset=0.2)
    )
    filt = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    d = filt.decide(req(2.0, "b"), band(1.0, 0.3))
    assert d.status == Status.ALTERNATIVE
    y = d.proposed.position[1]
    # the safe band [0.7, 1.3] entered from above, then 0.2 m further in (or 0.1 m)
    assert 0.7 <= y <= 1.3 - 0.1 + 1e-6 and d.proposed_value <= -0.1 + 1e-6
    assert d.reason.endswith(
        "proposing the closest safe goal, moved up to 0.2 m into the safe set" + OVERRIDE.format(0)
    )


def test_no_safe_goal_when_nothing_is_feasible(filt):
    d = filt.decide(req(2.0, "c"), band(1.0, -1.0))  # V > 0 everywhere
    assert d.status == Status.NO_SAFE_GOAL and "no feasible goal" in d.reason
    # The requested goal, then 6 rounds of 100 samples: V(2) = |2 - 1| + 1 = 2.
    assert d.candidates_evaluated == 601 and d.requested_value == 2.0
    assert d.reason == (
        "no feasible goal: the request has V = 2.0000 > 0, and none of 600 samples over 6 "
        "rounds has V <= 0" + OVERRIDE.format(0)
    )


@pytest.mark.parametrize(
    "request_, word",
    [
        (req(math.nan), "not finite"),
        (req(math.inf), "not finite"),
        (req(3.5), "outside the goal space"),
        (req(1.0, x=2.0), "goal x must be"),
        (req(1.0, kind=7), "unknown goal kind"),
        (req(1.0, kind=DISCRETE, obj="red_bowl"), "takes no object goals"),
        (req(1.0, kind=DISCRETE), "without an object_id"),
    ],
)
def test_bad_requests_are_invalid_with_a_reason(filt, request_, word):
    d = filt.decide(request_, band(1.0, 0.3))
    assert d.status == Status.INVALID and word in d.reason


def test_empty_id_is_assigned_and_duplicates_are_refused(filt):
    d1 = filt.decide(req(1.0), band(1.0, 0.3))
    d2 = filt.decide(req(1.0), band(1.0, 0.3))
    assert d1.request_id and d2.request_id and d1.request_id != d2.request_id
    assert filt.decide(req(1.0, "x"), band(1.0, 0.3)).status == Status.APPROVED
    dup = filt.decide(req(1.0, "x"), band(1.0, 0.3))
    assert dup.status == Status.INVALID and "duplicate" in dup.reason


def test_stale_state_missing_monitor_or_failing_monitor_is_unavailable(filt):
    assert filt.decide(req(1.0, "s"), band(1.0, 0.3, age=0.6)).status == Status.UNAVAILABLE
    assert filt.decide(req(1.0, "m"), None).status == Status.UNAVAILABLE

    def broken(goals):
        raise EvaluatorUnavailableError("service timed out")

    d = filt.decide(req(1.0, "f"), broken)
    assert d.status == Status.UNAVAILABLE and "timed out" in d.reason

    def nan(goals):
        return Evaluation(torch.full((goals.shape[0],), math.nan), 0.0)

    assert filt.decide(req(1.0, "n"), nan).status == Status.UNAVAILABLE


def test_accepting_rechecks_and_returns_a_checked_goal(filt):
    d = filt.decide(req(2.0, "r"), band(1.0, 0.3))
    ok, msg, run = filt.respond("r", True, band(1.0, 0.3))
    assert ok and run.status == Status.APPROVED and torch.equal(run.proposed_goal, d.proposed_goal)
    again = filt.respond("r", True, band(1.0, 0.3))
    assert again[0] is False and "already answered" in again[1]


def test_accepting_a_goal_that_became_unsafe_executes_nothing(filt):
    filt.decide(req(2.0, "u"), band(1.0, 0.3))
    ok, msg, run = filt.respond("u", True, band(-2.0, 0.3))
    assert not ok and run is None and "no longer safe" in msg
    filt.decide(req(2.0, "v"), band(1.0, 0.3))
    ok, msg, run = filt.respond("v", True, band(1.0, 0.3, age=5.0))
    assert not ok and run is None and "cannot re-check" in msg


def test_rejecting_unknown_and_expired_answers(filt):
    filt.decide(req(2.0, "j"), band(1.0, 0.3))
    assert filt.respond("j", False, band(1.0, 0.3)) == (
        True,
        "suggestion rejected; the robot stays idle",
        None,
    )
    ok, msg, _ = filt.respond("nope", True, band(1.0, 0.3))
    assert not ok and "unknown request_id" in msg
    filt.decide(req(2.0, "e"), band(1.0, 0.3))
    filt.clock.t += 11.0
    ok, msg, run = filt.respond("e", True, band(1.0, 0.3))
    assert not ok and "expired" in msg and run is None


def test_approved_requests_cannot_be_answered(filt):
    filt.decide(req(1.0, "ap"), band(1.0, 0.3))
    ok, msg, _ = filt.respond("ap", True, band(1.0, 0.3))
    assert not ok and "unknown request_id" in msg


@pytest.fixture
def strict():
    """A filter with the graph's margin: V <= -0.1 is safe (a comparison with 0 is wrong)."""
    cfg = FilterConfig(
        state_timeout=0.5, suggestion_ttl=10.0, search=ContinuousSearchConfig(threshold=-0.1)
    )
    return GoalFilter(make_env("dubins"), cfg, clock=Clock())


def test_a_value_between_the_threshold_and_zero_is_not_approved(strict):
    d = strict.decide(req(1.25, "t"), band(1.0, 0.3))  # V(1.25) = -0.05: safe only at 0
    assert d.status == Status.ALTERNATIVE and d.requested_value == pytest.approx(-0.05)
    assert d.proposed_value <= -0.1 and abs(d.proposed.position[1] - 1.0) <= 0.2 + 1e-6
    assert "-0.1" in d.reason


def test_a_value_exactly_at_the_threshold_is_approved_and_rechecked_as_safe():
    # Binary fractions, so that V = -0.125 exactly in float32 as well.
    cfg = FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    f = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    d = f.decide(req(1.25, "t"), band(1.0, 0.375))
    assert d.status == Status.APPROVED and d.proposed_value == -0.125
    assert d.reason == "V = -0.1250 <= -0.125: executing" + OVERRIDE.format(-0.125)
    f.decide(req(2.0, "u"), band(1.0, 0.375))
    y = f._pending["u"].decision.proposed.position[1]
    ok, msg, run = f.respond("u", True, lambda g: Evaluation(torch.full((1,), -0.125), 0.0))
    assert ok and run.proposed_value == -0.125, y
    assert msg == "accepted; re-checked V = -0.1250 <= -0.125: executing" + OVERRIDE.format(-0.125)


def test_the_accept_recheck_uses_the_configured_threshold(strict):
    strict.decide(req(2.0, "a1"), band(1.0, 0.3))
    # The proposal had V <= -0.1; at the re-check the band moved so that V is in (-0.1, 0].
    d = strict._pending["a1"].decision
    y = d.proposed.position[1]
    moved = band(y + 0.25, 0.3)  # V(y) = 0.25 - 0.3 = -0.05
    ok, msg, run = strict.respond("a1", True, moved)
    assert not ok and run is None and "no longer safe" in msg and "-0.05" in msg
    strict.decide(req(2.0, "a2"), band(1.0, 0.3))
    y = strict._pending["a2"].decision.proposed.position[1]
    ok, msg, run = strict.respond("a2", True, band(y + 0.15, 0.3))  # V(y) = -0.15
    assert ok and run.status == Status.APPROVED and run.proposed_value == pytest.approx(-0.15)


def test_state_age_at_the_timeout_is_fresh_and_past_it_is_stale(strict):
    assert strict.decide(req(1.0, "f1"), band(1.0, 0.3, age=0.5)).status == Status.APPROVED
    d = strict.decide(req(1.0, "f2"), band(1.0, 0.3, age=0.5001))
    assert d.status == Status.UNAVAILABLE and "0.500 s old" in d.reason
    d = strict.decide(req(1.0, "f3"), band(1.0, 0.3, age=math.nan))
    assert d.status == Status.UNAVAILABLE


def test_config_rejects_bad_values():
    with pytest.raises(ValueError):
        FilterConfig(state_timeout=0.0)
    with pytest.raises(ValueError):
        FilterConfig(suggestion_ttl=-1.0)


class Tabletop(type(make_env("dubins"))):
    """Dubins dynamics with three object goals (index goals 0, 1, 2): only the goal path."""

    def object_ids(self):
        return ["red_mug", "brown_bowl", "red_bowl"]


def similarity(ids, requested, intent):
    table = {"red_mug": 0.0, "red_bowl": 0.4, "brown_bowl": 2.0}  # a colour axis
    return torch.tensor([abs(table[i] - table[requested]) for i in ids])


def test_discrete_requests_enumerate_objects_by_similarity():
    filt = GoalFilter(
        Tabletop(),
        FilterConfig(search=ContinuousSearchConfig(threshold=0.0)),
        similarity=similarity,
    )
    # Safe: the mug (index 0) and the brown bowl (1); the red bowl (2) is not.
    safe01 = band(0.5, 0.6)
    d = filt.decide(req(0, "m", kind=DISCRETE, obj="red_mug"), safe01)
    assert d.status == Status.APPROVED and d.proposed.object_id == "red_mug"
    d = filt.decide(req(0, "rb", kind=DISCRETE, obj="red_bowl"), safe01)
    # The red mug is more similar to the red bowl than the brown bowl is.
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "red_mug"
    assert d.distance == pytest.approx(0.4) and d.candidates_evaluated == 3
    d = filt.decide(req(0, "u", kind=DISCRETE, obj="teapot"), safe01)
    assert d.status == Status.INVALID and "unknown object" in d.reason
    d = filt.decide(req(0, "n", kind=DISCRETE, obj="red_bowl"), band(0.5, -1.0))
    assert d.status == Status.NO_SAFE_GOAL


def test_discrete_request_without_a_similarity_measure_is_refused_clearly():
    filt = GoalFilter(Tabletop(), FilterConfig())
    d = filt.decide(req(0, "x", kind=DISCRETE, obj="red_bowl"), band(0.5, 0.6))
    assert d.status == Status.INVALID and "no similarity measure" in d.reason


def test_the_intent_decides_the_alternative_with_sirl():
    """The paper's tabletop case: the mug is unsafe; soup -> brown bowl, colour -> red bowl."""
    from salt_ros.similarity import measure_for_env

    filt = GoalFilter(
        Tabletop(),
        FilterConfig(search=ContinuousSearchConfig(threshold=0.0)),
        similarity=measure_for_env(Tabletop(), "sirl"),
    )
    bowls_safe = band(1.5, 0.6)  # index goals 1 (brown bowl) and 2 (red bowl) are safe
    d = filt.decide(req(0, "s", kind=DISCRETE, obj="red_mug", intent="drinking soup"), bowls_safe)
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "brown_bowl", d.reason
    assert d.proposed.intent == "drinking soup"
    d = filt.decide(
        req(0, "c", kind=DISCRETE, obj="red_mug", intent="sorting kitchen by the same color"),
        bowls_safe,
    )
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "red_bowl", d.reason
    d = filt.decide(req(0, "j", kind=DISCRETE, obj="red_mug", intent="juggling"), bowls_safe)
    assert d.status == Status.INVALID and "unknown intent" in d.reason


def test_an_llm_that_does_not_answer_makes_the_decision_unavailable(monkeypatch):
    import socket

    from salt_ros.similarity import measure_for_env

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    measure = measure_for_env(
        Tabletop(),
        "llm",
        llm={"url": f"http://127.0.0.1:{port}/v1", "timeout": 0.2, "retries": 1, "backoff": 0.0},
    )
    filt = GoalFilter(Tabletop(), FilterConfig(), similarity=measure)
    d = filt.decide(
        req(0, "l", kind=DISCRETE, obj="red_mug", intent="drinking soup"), band(2, 0.6)
    )
    assert d.status == Status.UNAVAILABLE and "127.0.0.1" in d.reason
    assert d.proposed is None
    # A safe request needs no similarity: the dead endpoint does not block it.
    d = filt.decide(req(0, "ok", kind=DISCRETE, obj="red_mug", intent="x"), band(0, 0.6))
    assert d.status == Status.APPROVED and measure.calls == 2  # only the two failed tries


def test_a_bad_intent_is_invalid_even_when_the_requested_object_is_safe():
    from salt_ros.similarity import measure_for_env

    filt = GoalFilter(Tabletop(), FilterConfig(), similarity=measure_for_env(Tabletop(), "sirl"))
    for intent in ("juggling", ""):
        d = filt.decide(
            req(0, f"i{intent}", kind=DISCRETE, obj="red_mug", intent=intent), band(0, 0.6)
        )
        assert d.status == Status.INVALID and "intent" in d.reason, d.reason


class Misbehaving:
    """A measure with a bug, or one whose answer had to be guessed."""

    def __init__(self, result=None, error=None, notes=()):
        self.result, self.error, self.notes = result, error, notes

    def __call__(self, ids, requested, intent):
        if self.error:
            raise self.error
        return self.result


@pytest.mark.parametrize(
    "measure, word",
    [
        (Misbehaving(error=TypeError("boom")), "TypeError: boom"),
        (Misbehaving(result=torch.tensor([0.0, float("nan"), 1.0])), "non-finite"),
        (Misbehaving(result=torch.tensor([0.0, 1.0])), "distances for 3 candidates"),
    ],
)
def test_a_misbehaving_measure_makes_the_decision_unavailable(measure, word):
    filt = GoalFilter(Tabletop(), FilterConfig(), similarity=measure)
    d = filt.decide(req(0, "m", kind=DISCRETE, obj="red_mug"), band(1.5, 0.6))
    assert d.status == Status.UNAVAILABLE and word in d.reason and d.proposed is None


def test_what_the_measure_guessed_is_in_the_reason():
    measure = Misbehaving(
        result=torch.tensor([0.0, 3.0, 3.0]), notes=("not ranked, tied last: brown_bowl",)
    )
    filt = GoalFilter(Tabletop(), FilterConfig(), similarity=measure)
    d = filt.decide(req(0, "g", kind=DISCRETE, obj="red_mug"), band(1.5, 0.6))
    assert d.status == Status.ALTERNATIVE and "tied last: brown_bowl" in d.reason


# ------------------------------------------------- exact contents (what a person reads)
def test_status_and_outcome_names():
    from salt_ros.core.outcome import Outcome, outcome_name
    from salt_ros.safety.goal_filter import status_name

    assert [status_name(s) for s in range(5)] == [s.name for s in Status]
    assert status_name(Status.ALTERNATIVE) == "ALTERNATIVE"
    assert status_name(9) == "9" and outcome_name(9) == "9"
    assert outcome_name(Outcome.TIMED_OUT) == "TIMED_OUT" and outcome_name(0) == "REACHED"


@pytest.mark.parametrize(
    "kw, ok",
    [
        ({"suggestion_ttl": 0.5}, True),
        ({"suggestion_ttl": 0.0}, False),
        ({"history": 1}, True),
        ({"history": 0}, False),
        ({"state_timeout": 1e-3}, True),
    ],
)
def test_config_bounds(kw, ok):
    if ok:
        FilterConfig(**kw)
    else:
        with pytest.raises(ValueError) as err:
            FilterConfig(**kw)
        assert str(err.value).startswith(
            "state_timeout and suggestion_ttl must be > 0 s and history > 0, got "
        )


def test_approval_carries_the_request_and_its_value_in_full():
    f = GoalFilter(
        make_env("dubins"), FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    )
    r = Request("full", CONTINUOUS, (3.0, 1.0, 0.0), "", "go right")
    d = f.decide(r, band(1.0, 0.375))
    assert d.status == Status.APPROVED and d.request_id == "full"
    assert d.requested == r and d.proposed == r
    assert d.reason == "V = -0.3750 <= -0.125: executing" + OVERRIDE.format("-0.125")
    assert torch.equal(d.proposed_goal, torch.tensor([1.0]))


def test_an_alternative_keeps_the_kind_intent_and_id_of_the_request(filt):
    r = Request("alt", CONTINUOUS, (3.0, 2.0, 0.0), "", "somewhere dry")
    d = filt.decide(r, band(1.0, 0.3))
    p = d.proposed
    assert d.status == Status.ALTERNATIVE and d.requested == r
    assert p.request_id == "alt" and p.kind == CONTINUOUS and p.intent == "somewhere dry"
    assert p.object_id == "" and p.position[0] == 3.0 and p.position[2] == 0.0
    assert d.reason == (
        "requested goal has V = 0.7000 > 0; proposing the closest safe goal" + OVERRIDE.format(0)
    )


def test_refusals_carry_the_request_with_its_assigned_id(filt):
    d = filt.decide(req(math.nan), band(1.0, 0.3))
    assert d.status == Status.INVALID and d.request_id and d.requested.request_id == d.request_id
    d = filt.decide(req(1.0), None)
    assert d.status == Status.UNAVAILABLE and d.requested.request_id == d.request_id
    assert d.reason == "no reach-avoid monitor is available"
    d = filt.decide(req(1.0, "k", kind=DISCRETE), band(1.0, 0.3))
    assert d.reason == "discrete goal without an object_id"
    assert d.requested is not None and d.requested.request_id == "k"
    filt.decide(req(1.0, "dup"), band(1.0, 0.3))
    d = filt.decide(req(1.0, "dup"), band(1.0, 0.3))
    assert d.requested is not None and d.requested.request_id == "dup"


def test_a_wrong_number_of_values_is_named():
    f = GoalFilter(make_env("dubins"), FilterConfig())
    d = f.decide(req(2.0, "w"), lambda g: Evaluation(torch.zeros(g.shape[0] + 1) + 1.0, 0.0))
    assert d.status == Status.UNAVAILABLE
    assert d.reason == "monitor returned 2 values for 1 goals, or non-finite"


def test_the_history_forgets_the_oldest_id_first():
    f = GoalFilter(make_env("dubins"), FilterConfig(history=2))
    ok = band(1.0, 0.3)
    for rid in ("a", "b"):
        assert f.decide(req(1.0, rid), ok).status == Status.APPROVED
    assert f.decide(req(1.0, "a"), ok).status == Status.INVALID  # both remembered
    assert f.decide(req(1.0, "c"), ok).status == Status.APPROVED  # forgets "a"
    assert f.decide(req(1.0, "c"), ok).status == Status.INVALID
    assert f.decide(req(1.0, "b"), ok).status == Status.INVALID
    assert f.decide(req(1.0, "a"), ok).status == Status.APPROVED


def test_suggestions_are_forgotten_an_hour_after_they_expire():
    clock = Clock()
    f = GoalFilter(make_env("dubins"), FilterConfig(suggestion_ttl=10.0), clock=clock)
    f.decide(req(2.0, "old"), band(1.0, 0.3))
    clock.t += 10.0 + 3600.0  # exactly an hour past expiry: still remembered as expired
    f.decide(req(2.0, "new1"), band(1.0, 0.3))
    assert "expired" in f.respond("old", True, band(1.0, 0.3))[1]
    f.decide(req(2.0, "old2"), band(1.0, 0.3))
    clock.t += 10.0 + 3600.5  # past the hour: forgotten when the next suggestion comes
    f.decide(req(2.0, "new2"), band(1.0, 0.3))
    assert "unknown request_id" in f.respond("old2", True, band(1.0, 0.3))[1]


def test_the_checked_decision_after_accepting_carries_everything_the_person_saw(filt):
    d = filt.decide(req(2.0, "acc", intent="dry"), band(1.0, 0.3))
    ok, msg, run = filt.respond("acc", True, band(1.0, 0.3))
    assert ok and run.request_id == "acc" and run.requested == d.requested
    assert run.proposed == d.proposed and run.requested_value == d.requested_value
    assert run.distance == d.distance
    assert run.candidates_evaluated == d.candidates_evaluated + 1
    v = float(band(1.0, 0.3)(d.proposed_goal.reshape(1, -1)).values[0])
    assert run.proposed_value == pytest.approx(v)
    assert (
        msg
        == run.reason
        == (f"accepted; re-checked V = {v:.4f} <= 0: executing" + OVERRIDE.format(0))
    )


def test_the_same_seed_gives_the_same_alternative_and_another_seed_another():
    def proposals(seed):
        f = GoalFilter(make_env("dubins"), FilterConfig(seed=seed))
        return [f.decide(req(2.0, f"s{k}"), band(0.0, 0.3)).proposed.position[1] for k in (1, 2)]

    first = proposals(0)
    torch.rand(5)  # the global generator must not matter
    assert proposals(0) == first
    assert proposals(1) != first


def test_discrete_requests_use_the_configured_threshold():
    f = GoalFilter(
        Tabletop(),
        FilterConfig(search=ContinuousSearchConfig(threshold=-0.1)),
        similarity=similarity,
    )
    # V(red_mug) = -0.05: safe by the sign alone, not at the threshold.
    values = lambda g: Evaluation(torch.tensor([-0.05, -0.5, 0.3]), 0.0)  # noqa: E731
    d = f.decide(req(0, "t", kind=DISCRETE, obj="red_mug"), values)
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "brown_bowl"


def test_notes_of_the_measure_are_appended_only_for_object_goals():
    notes = Misbehaving(result=torch.tensor([0.0, 2.0, 0.4]), notes=("a guess", "another"))
    f = GoalFilter(Tabletop(), FilterConfig(), similarity=notes)
    d = f.decide(req(0, "n", kind=DISCRETE, obj="red_mug"), band(1.5, 0.6))
    assert d.reason == (
        "requested goal has V = 0.9000 > 0; proposing the closest safe goal"
        " (similarity: a guess; another)" + OVERRIDE.format(0)
    )
    g = GoalFilter(make_env("dubins"), FilterConfig(), similarity=notes)
    d = g.decide(req(2.0, "c"), band(1.0, 0.3))
    assert d.status == Status.ALTERNATIVE and "similarity" not in d.reason


def test_generated_ids_count_from_one():
    f = GoalFilter(make_env("dubins"), FilterConfig())
    assert [f.decide(req(1.0), band(1.0, 0.3)).request_id for _ in range(2)] == [
        "salt-1",
        "salt-2",
    ]


def test_a_discrete_alternative_is_a_full_request():
    f = GoalFilter(Tabletop(), FilterConfig(), similarity=similarity)
    r = Request("obj", DISCRETE, (0.5, 0.25, 0.0), "red_mug", "soup")
    d = f.decide(r, band(1.5, 0.6))  # brown bowl (1) and red bowl (2) are safe
    assert d.proposed == Request("obj", DISCRETE, (0.5, 0.25, 0.0), "red_bowl", "soup")


def test_a_continuous_alternative_keeps_the_object_id_it_was_given(filt):
    d = filt.decide(Request("o", CONTINUOUS, (3.0, 2.0, 0.0), "label", ""), band(1.0, 0.3))
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "label"


def test_refusals_from_inside_the_search_keep_the_request():
    f = GoalFilter(Tabletop(), FilterConfig())
    r = req(0, "ns", kind=DISCRETE, obj="red_mug")
    d = f.decide(r, band(1.5, 0.6))
    assert d.status == Status.INVALID and d.request_id == "ns" and d.requested == r
    assert d.reason == "no similarity measure is configured for discrete goals"
    g = GoalFilter(Tabletop(), FilterConfig(), similarity=Misbehaving(error=TypeError("boom")))
    d = g.decide(r, band(1.5, 0.6))
    assert d.status == Status.UNAVAILABLE and d.requested == r and d.request_id == "ns"


def test_a_wrong_number_of_values_for_several_goals_is_named():
    f = GoalFilter(Tabletop(), FilterConfig(), similarity=similarity)
    d = f.decide(
        req(0, "w3", kind=DISCRETE, obj="red_mug"), lambda g: Evaluation(torch.zeros(2), 0.0)
    )
    assert d.reason == "monitor returned 2 values for 3 goals, or non-finite"


def test_a_recheck_that_raises_is_refused_with_its_error(filt):
    filt.decide(req(2.0, "rx"), band(1.0, 0.3))

    def broken(goals):
        raise KeyError("lost")

    ok, msg, run = filt.respond("rx", True, broken)
    assert (ok, run) == (False, None)
    assert msg == "cannot re-check the proposed goal (KeyError: 'lost'); nothing executed"


def test_peers_down_give_unavailable_naming_them_and_bad_input_stays_invalid(filt):
    d = filt.unavailable(req(1.0, "pd1"), ["policy_executor"])
    assert d.status == Status.UNAVAILABLE and d.request_id == "pd1"
    assert d.reason == "policy_executor is not available; nothing executed"
    d = filt.unavailable(req(1.0, "pd2"), ["reach_avoid_monitor", "policy_executor"])
    assert (
        d.reason == "reach_avoid_monitor and policy_executor are not available; nothing executed"
    )
    d = filt.unavailable(req(math.nan, "pd3"), ["policy_executor"])
    assert d.status == Status.INVALID and "not finite" in d.reason


def test_a_failed_hand_over_is_a_new_unavailable_decision(filt):
    d = filt.decide(req(1.0, "ho"), band(1.0, 0.3))
    failed = filt.handover_failed(d, "policy_executor did not take the goal within 1.0 s")
    assert d.status == Status.APPROVED  # the core's own record is not edited
    assert failed.status == Status.UNAVAILABLE and failed.request_id == "ho"
    assert failed.reason == "policy_executor did not take the goal within 1.0 s; nothing executed"
    assert failed.proposed == d.proposed and failed.requested_value == d.requested_value


def test_busy_and_failed_answers_keep_the_id_free(filt):
    busy = filt.busy(req(0.0, rid="b1"), 7)
    assert busy.status == Status.UNAVAILABLE and busy.request_id == "b1"
    assert busy.reason == "busy: 7 requests waiting; nothing executed, send it again"
    failed = filt.failed(req(0.0), "the request could not be checked (bug); nothing executed")
    assert failed.status == Status.UNAVAILABLE and failed.request_id.startswith("salt-")
    assert failed.proposed is None and failed.reason.endswith("nothing executed")
    # The client's id was not used up: the same request is decided when sent again.
    again = filt.decide(req(0.0, rid="b1"), band(0.0, 0.5))
    assert again.status == Status.APPROVED, again.reason
    # A generated id is remembered, so no later request can take it.
    dup = filt.decide(req(0.0, rid=failed.request_id), band(0.0, 0.5))
    assert dup.status == Status.INVALID and "duplicate" in dup.reason


def test_generated_ids_skip_ids_that_clients_already_used(filt):
    # A client took the ids the generator would hand out next: the generator skips them.
    for k in range(1, 4):
        assert filt.decide(req(0.0, rid=f"salt-{k}"), band(0.0, 0.5)).request_id == f"salt-{k}"
    failed = filt.failed(req(1.0), "why; nothing executed")
    assert failed.request_id.startswith("salt-")
    assert failed.request_id not in ("salt-1", "salt-2", "salt-3")
    # The answer carries the request it answers, under the id it was given.
    assert failed.requested.request_id == failed.request_id
    assert (
        failed.requested.position == (3.0, 1.0, 0.0) and failed.reason == "why; nothing executed"
    )
    given = filt.failed(req(1.0, rid="mine"), "why")
    assert given.request_id == given.requested.request_id == "mine"
    decided = filt.decide(req(0.0), band(0.0, 0.5))
    assert decided.request_id not in ("salt-1", "salt-2", "salt-3", failed.request_id)


MAX_ID, MAX_INTENT = 256, 4096


@pytest.mark.parametrize(
    ("field", "limit"),
    [("request_id", MAX_ID), ("object_id", MAX_ID), ("intent", MAX_INTENT), ("frame_id", MAX_ID)],
)
def test_string_fields_at_their_limit_are_accepted_one_more_is_invalid(filt, field, limit):
    def make(n):
        r = {"request_id": f"r{field}{n}", "object_id": "", "intent": "", "frame_id": ""}
        r[field] = ("x" * n) if field != "request_id" else "i" * n
        if field == "frame_id":
            r[field] = "world" + "x" * (n - 5)
        return Request(
            r["request_id"],
            CONTINUOUS,
            (3.0, 0.0, 0.0),
            r["object_id"],
            r["intent"],
            r["frame_id"],
        )

    at = filt.decide(make(limit), band(0.0, 0.5))
    assert "characters long" not in at.reason, at.reason
    over = make(limit + 1)
    d = filt.decide(over, band(0.0, 0.5))
    assert d.status == Status.INVALID and d.request_id == over.request_id
    assert d.requested is over and d.proposed is None
    assert d.reason == f"{field} is {limit + 1} characters long (at most {limit})"


def test_control_characters_in_the_id_are_invalid_with_the_reason(filt):
    d = filt.decide(req(0.0, rid="a\nb"), band(0.0, 0.5))
    assert d.status == Status.INVALID and d.request_id == "a\nb"
    assert d.reason == "request_id 'a\\nb' holds control characters (newline, tab, ...)"


def test_a_continuous_goal_in_another_frame_is_invalid_a_discrete_one_is_not(filt):
    r = Request("f1", CONTINUOUS, (3.0, 0.0, 0.0), frame_id="map")
    d = filt.decide(r, band(0.0, 0.5))
    assert d.status == Status.INVALID and d.request_id == "f1" and d.requested.frame_id == "map"
    assert d.reason == (
        "goal frame 'map' is not the world frame 'world' (or empty): transform the goal first"
    )
    for frame in ("", "world"):
        ok = filt.decide(
            Request(f"f-{frame}", CONTINUOUS, (3.0, 0.0, 0.0), frame_id=frame), band(0.0, 0.5)
        )
        assert ok.status == Status.APPROVED, ok.reason
    # An object has no position to transform: its frame is not checked.
    from salt_ros.similarity import measure_for_env

    tab = GoalFilter(
        Tabletop(), FilterConfig(), similarity=measure_for_env(Tabletop(), "euclidean")
    )
    obj = Request("f2", DISCRETE, object_id=Tabletop().object_ids()[0], frame_id="map")
    assert (
        "frame"
        not in tab.decide(obj, lambda g: Evaluation(torch.full((g.shape[0],), -1.0), 0.01)).reason
    )


def test_a_state_from_the_future_is_refused_up_to_exactly_the_timeout(filt):
    def at_age(age):
        return lambda g: Evaluation((g[:, 0] - 0.0).abs() - 0.5, age, 7)

    edge = filt.decide(req(0.0, rid="edge"), at_age(-0.5))  # exactly the timeout: accepted
    assert edge.status == Status.APPROVED, edge.reason
    d = filt.decide(req(0.0, rid="future"), at_age(-0.75))
    assert d.status == Status.UNAVAILABLE
    assert d.reason == (
        "state stamp is 0.750 s in the future: the clocks of the sim_bridge and the monitor "
        "are not synchronised"
    )


def test_decisions_carry_the_stamp_of_the_state_they_were_checked_at(filt):

    def stamped(ns):
        return lambda g: Evaluation((g[:, 0] - 1.0).abs() - 0.3, 0.01, ns)

    approved = filt.decide(req(1.0, rid="s1"), stamped(123))
    assert approved.status == Status.APPROVED and approved.state_stamp_ns == 123
    alt = filt.decide(req(2.0, rid="s2"), stamped(456))
    assert alt.status == Status.ALTERNATIVE
    ok, _, run = filt.respond("s2", True, stamped(789))
    assert ok and run.state_stamp_ns == 789 and run.status == Status.APPROVED


def test_filter_config_refuses_an_unusable_world_frame():
    for bad in ("", "wor\nld"):
        with pytest.raises(ValueError, match="world_frame must be a non-empty name, got"):
            FilterConfig(world_frame=bad)
    assert FilterConfig(world_frame="odom").world_frame == "odom"


def baseline(scores_of, monitor="ensemble", age=0.01):
    """A baseline monitor's answer: its own scores (flagged above 0), named."""

    def evaluate(goals):
        return Evaluation(values=scores_of(goals), state_age=age, monitor=monitor, baseline=True)

    return evaluate


def test_a_baseline_flag_is_unsafe_whatever_the_filter_threshold_and_is_named():
    # Threshold -0.125: a SALT value of -0.05 would be refused; a baseline's -0.05 is its own
    # "not flagged", and a baseline's +0.01 is flagged even though it is below SALT's 0.
    cfg = FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    filt = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    ok = filt.decide(req(1.0, "ok"), baseline(lambda g: torch.full((g.shape[0],), -0.05)))
    assert ok.status == Status.APPROVED
    assert ok.reason == (
        "not flagged by the ensemble baseline monitor (score -0.0500): executing; "
        "the ensemble baseline monitor flags above 0 (uncalibrated)"
    )
    assert ok.requested_value == pytest.approx(-0.05) and ok.proposed_value == pytest.approx(-0.05)
    flagged = filt.decide(
        req(2.0, "bad"), baseline(lambda g: (g[:, 0] - 1.0).abs() - 0.3 + 0.01, "rewardsum")
    )
    assert flagged.status == Status.ALTERNATIVE
    assert flagged.reason.startswith(
        "requested goal flagged by the rewardsum baseline monitor (score +0.7100)"
    )
    assert flagged.requested_value == pytest.approx(0.71)
    assert flagged.proposed_value <= 0  # the baseline's own score, not moved
    # The alternative is one the baseline does not flag: |y - 1| <= 0.29.
    assert abs(flagged.proposed.position[1] - 1.0) <= 0.29 + 1e-6


def test_accepting_under_a_baseline_rechecks_with_its_flag():
    cfg = FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    filt = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    d = filt.decide(req(2.0, "x"), baseline(lambda g: (g[:, 0] - 1.0).abs() - 0.3))
    assert d.status == Status.ALTERNATIVE
    ok, msg, _ = filt.respond("x", True, baseline(lambda g: torch.full((g.shape[0],), 0.02)))
    assert not ok
    assert msg == (
        "proposed goal is no longer safe (flagged by the ensemble baseline monitor "
        "(score +0.0200)); nothing executed"
    )
    d = filt.decide(req(2.0, "y"), baseline(lambda g: (g[:, 0] - 1.0).abs() - 0.3))
    ok, msg, run = filt.respond("y", True, baseline(lambda g: torch.full((g.shape[0],), 0.0)))
    assert ok and run.status == Status.APPROVED
    assert msg == (
        "accepted; re-checked not flagged by the ensemble baseline monitor (score +0.0000): "
        "executing; the ensemble baseline monitor flags above 0 (uncalibrated)"
    )
    assert run.proposed_value == 0.0


def test_no_safe_goal_names_a_baseline_and_only_a_baseline():
    cfg = FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    filt = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    everything = baseline(lambda g: torch.full((g.shape[0],), 0.5), "rewardsum")
    d = filt.decide(req(2.0, "n1"), everything)
    assert d.status == Status.NO_SAFE_GOAL
    assert d.reason == (
        f"no safe goal: the rewardsum baseline monitor flagged all {d.candidates_evaluated} "
        "candidates evaluated"
    )
    assert d.candidates_evaluated > 1
    assert d.requested_value == pytest.approx(0.5)  # the baseline's own score
    salt = filt.decide(req(2.0, "n2"), band(1.0, -1.0))
    assert salt.status == Status.NO_SAFE_GOAL and salt.reason.startswith("no feasible goal")


def test_a_baseline_alternative_reports_the_baseline_score_of_the_proposed_goal():
    cfg = FilterConfig(search=ContinuousSearchConfig(threshold=-0.125))
    filt = GoalFilter(make_env("dubins"), cfg, clock=Clock())
    d = filt.decide(req(2.0, "p"), baseline(lambda g: (g[:, 0] - 1.0).abs() - 0.3))
    y = d.proposed.position[1]
    assert d.proposed_value == pytest.approx(abs(y - 1.0) - 0.3, abs=1e-5)


# ---------------------------------------------------------------- the calibrated operating point
def calibrated(centre, half, ta, tb, op="calibrated: failure <= 1 % at 95 %, test", age=0.01):
    """A SALT monitor's answer at its operating point (ta, tb), as the monitor node serves it."""

    def evaluate(goals):
        v = (goals[:, 0] - centre).abs() - half
        return Evaluation(v, age, 0, "salt", ta, tb, op)

    return evaluate


def own_threshold_none():
    return FilterConfig(search=ContinuousSearchConfig(threshold=math.nan))


def test_the_request_is_judged_at_the_approval_threshold_and_candidates_at_the_suggestion_one():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    # V(request) = -0.05: approved at tau_a = 0, refused at tau_a = -0.1 (whatever tau_b is).
    ok = f.decide(req(1.25, "a"), calibrated(1.0, 0.3, 0.0, -0.2))
    assert ok.status == Status.APPROVED and ok.proposed_value == pytest.approx(-0.05)
    assert ok.reason == "V = -0.0500 <= 0: executing; calibrated: failure <= 1 % at 95 %, test"
    no = f.decide(req(1.25, "b"), calibrated(1.0, 0.3, -0.1, 0.5))
    assert no.status == Status.ALTERNATIVE
    assert no.reason.startswith("requested goal has V = -0.0500 > -0.1;")
    assert no.reason.endswith("; calibrated: failure <= 1 % at 95 %, test")
    # The suggestion must meet tau_b = -0.2: V = |y - 1| - 0.3 <= -0.2, so |y - 1| <= 0.1.
    strict = f.decide(req(2.0, "c"), calibrated(1.0, 0.3, 0.0, -0.2))
    assert strict.status == Status.ALTERNATIVE
    assert abs(strict.proposed.position[1] - 1.0) <= 0.1 + 1e-6
    assert strict.proposed_value <= -0.2 and strict.requested_value == pytest.approx(0.7)
    # The accept path re-checks at tau_b: the same goal at V = -0.15 (> -0.2) is refused.
    ok2, msg, run = f.respond("c", True, calibrated(1.0, 0.25, 0.0, -0.2))
    assert not ok2 and run is None and "no longer safe" in msg and "> -0.2" in msg
    again = f.decide(req(2.0, "d"), calibrated(1.0, 0.3, 0.0, -0.2))
    ok3, msg3, run3 = f.respond("d", True, calibrated(1.0, 0.3, 0.0, -0.2))
    assert ok3 and run3.status == Status.APPROVED and again.status == Status.ALTERNATIVE
    assert msg3.endswith("<= -0.2: executing; calibrated: failure <= 1 % at 95 %, test")
    assert f.operating_point == "calibrated: failure <= 1 % at 95 %, test"


def test_discrete_goals_use_both_thresholds_too():
    class Nearest:
        def __call__(self, ids, requested, intent):
            return torch.tensor([0.0, 1.0, 2.0])

    f = GoalFilter(make_env("robosuite"), own_threshold_none(), similarity=Nearest())
    values = torch.tensor([0.05, -0.01, -0.03])  # red_mug, brown_bowl, red_bowl

    def ev(ta, tb):
        return lambda g: Evaluation(values.clone(), 0.01, 0, "salt", ta, tb, "op")

    mug = Request("", DISCRETE, object_id="red_mug")
    assert f.decide(mug, ev(0.1, -0.02)).status == Status.APPROVED  # 0.05 <= 0.1
    d = f.decide(mug, ev(0.0, -0.02))  # brown_bowl's -0.01 misses tau_b: red_bowl
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "red_bowl"
    d = f.decide(mug, ev(0.0, 0.0))
    assert d.status == Status.ALTERNATIVE and d.proposed.object_id == "brown_bowl"
    d = f.decide(mug, ev(0.0, -0.05))
    assert d.status == Status.NO_SAFE_GOAL
    assert d.reason == (
        "no feasible goal: the request has V = 0.0500 > 0, and none of the other 2 objects "
        "has V <= -0.05; op"
    )


def test_nothing_certified_approves_and_suggests_nothing():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    op = "calibrated: failure <= 1 % at 95 %, no approval threshold certified: nothing approved"
    d = f.decide(req(1.0, "a"), calibrated(1.0, 100.0, -math.inf, -math.inf, op))
    assert d.status == Status.NO_SAFE_GOAL and d.proposed is None
    assert d.requested_value == pytest.approx(-100.0) and d.reason.endswith(op)
    assert "V = -100.0000 > -inf" in d.reason


def test_no_operating_point_and_no_threshold_of_its_own_is_unavailable():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    for ta, tb, shown in (
        (math.nan, 0.0, "nan, 0"),
        (0.0, math.nan, "0, nan"),
        (math.inf, 0.0, "inf, 0"),
        (0.0, math.inf, "0, inf"),
    ):
        d = f.decide(req(1.0), calibrated(1.0, 0.3, ta, tb))
        assert d.status == Status.UNAVAILABLE and d.proposed is None
        assert d.reason == (
            f"the monitor stated no usable operating point (thresholds {shown}) and the filter "
            "has no threshold of its own"
        )


def test_the_filter_threshold_overrides_the_monitor_and_says_the_bound_does_not_hold():
    f = GoalFilter(make_env("dubins"), FilterConfig(search=ContinuousSearchConfig(threshold=0.2)))
    d = f.decide(req(1.45, "a"), calibrated(1.0, 0.3, -0.5, -0.5))  # V = 0.15 <= 0.2
    assert d.status == Status.APPROVED
    assert d.reason == "V = 0.1500 <= 0.2: executing" + OVERRIDE.format(0.2)


def test_the_operating_point_is_empty_before_the_first_evaluation():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    assert f.operating_point == ""
    assert f.decide(req(math.nan, "bad"), calibrated(1.0, 0.3, 0.0, 0.0)).status == Status.INVALID
    assert f.operating_point == ""  # nothing was evaluated for an invalid request


def test_an_operating_point_without_its_basis_says_so():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    d = f.decide(req(1.0, "a"), calibrated(1.0, 0.3, 0.0, 0.0, op=""))
    assert d.status == Status.APPROVED
    assert d.reason == "V = -0.3000 <= 0: executing; operating point not stated by the monitor"
    assert f.operating_point == "operating point not stated by the monitor"


def test_a_value_exactly_at_the_monitor_thresholds_is_approved_and_says_so():
    # Binary fractions: V = |1.25 - 1| - 0.375 = -0.125 exactly, at tau_a and at tau_b.
    f = GoalFilter(make_env("dubins"), own_threshold_none(), clock=Clock())
    d = f.decide(req(1.25, "a"), calibrated(1.0, 0.375, -0.125, -0.5, op="op"))
    assert d.status == Status.APPROVED and d.proposed_value == -0.125
    assert d.reason == "V = -0.1250 <= -0.125: executing; op"
    f.decide(req(2.0, "s"), calibrated(1.0, 0.375, -0.125, -0.25, op="op"))

    def at_tb(goals):  # the proposal re-checked at V = tau_b exactly
        return Evaluation(torch.full((1,), -0.125), 0.0, 0, "salt", 0.0, -0.125, "op")

    ok, msg, run = f.respond("s", True, at_tb)
    assert ok and run.proposed_value == -0.125
    assert msg == "accepted; re-checked V = -0.1250 <= -0.125: executing; op"


def test_no_feasible_goal_judges_the_request_at_tau_a_and_the_samples_at_tau_b():
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    d = f.decide(req(2.0, "n"), calibrated(1.0, -1.0, 0.5, -0.25, op="op"))  # V >= 1 everywhere
    assert d.status == Status.NO_SAFE_GOAL and d.candidates_evaluated == 601
    assert d.reason == (
        "no feasible goal: the request has V = 2.0000 > 0.5, and none of 600 samples over 6 "
        "rounds has V <= -0.25; op"
    )


def test_an_approved_object_reports_its_own_value_not_another_with_the_same_margin():
    # tau_a = 0.25, tau_b = 0: the brown bowl's margin 0.125 - 0.25 equals the red mug's
    # -0.125 - 0, but the approved value is the brown bowl's own V = 0.125.
    f = GoalFilter(Tabletop(), own_threshold_none(), similarity=similarity)
    values = torch.tensor([-0.125, 0.125, 0.5])  # red_mug, brown_bowl, red_bowl
    d = f.decide(
        req(0, "bb", kind=DISCRETE, obj="brown_bowl"),
        lambda g: Evaluation(values.clone(), 0.01, 0, "salt", 0.25, 0.0, "op"),
    )
    assert d.status == Status.APPROVED and d.proposed.object_id == "brown_bowl"
    assert d.requested_value == 0.125 and d.proposed_value == 0.125
    assert d.reason == "V = 0.1250 <= 0.25: executing; op"


def test_a_monitor_that_changes_kind_within_a_decision_gives_no_requested_v():
    # The requested goal is scored by a baseline (flagged), the samples by SALT: SALT gave no
    # V for the requested goal, so none is reported (on a filter that has decided nothing yet).
    f = GoalFilter(make_env("dubins"), own_threshold_none())
    salt = calibrated(1.0, 0.3, 0.05, -0.1, op="op")
    calls = []

    def switching(goals):
        calls.append(goals.shape[0])
        if len(calls) == 1:
            return Evaluation(
                torch.full((goals.shape[0],), 0.7), 0.01, monitor="ensemble", baseline=True
            )
        return salt(goals)

    d = f.decide(req(2.0, "sw"), switching)
    assert calls[0] == 1 and d.status != Status.APPROVED
    assert math.isnan(d.requested_value)
    # the search runs at the first evaluation's operating point: another one cannot judge
    assert d.status == Status.UNAVAILABLE
    assert d.reason == (
        "the monitor changed within one decision (ensemble at 0 / 0, then salt at 0.05 / "
        "-0.1): nothing can be judged"
    ), d.reason
    # nor, on a filter that has decided before, the last decision's V
    first = f.decide(req(1.0, "before"), salt)
    assert first.status == Status.APPROVED and first.requested_value == pytest.approx(-0.3)
    calls.clear()
    d = f.decide(req(2.0, "sw2"), switching)
    assert d.status != Status.APPROVED and math.isnan(d.requested_value), d


@pytest.mark.parametrize("dtype", [torch.int64, torch.float16])
def test_values_of_another_dtype_are_judged_against_the_exact_threshold(dtype):
    # An integer V of 0 against tau_a = -0.5 must not become 0 <= trunc(-0.5) = 0; a half
    # V of -0.09998 must not pass -0.1 because the threshold was rounded to half precision.
    v = 0 if dtype == torch.int64 else -0.09998
    tau = -0.5 if dtype == torch.int64 else -0.1

    def monitor(goals):
        return Evaluation(
            torch.full((goals.shape[0],), v, dtype=dtype), 0.01, 0, "salt", tau, -10.0, "op"
        )

    d = GoalFilter(make_env("dubins"), own_threshold_none()).decide(req(1.0, "dt"), monitor)
    assert d.status == Status.NO_SAFE_GOAL, d  # judged, not failed: nothing is <= -10 either
    half = float(torch.tensor(v, dtype=dtype))  # the V the monitor gave, exactly
    assert d.requested_value == half and f"V = {half:.4f} > {tau:g}" in d.reason, d


def test_a_float32_value_is_judged_against_the_threshold_itself_not_its_float32_rounding():
    # float32(0.1) = 0.10000000149 > 0.1: refused at tau_a = 0.1. Compared in float32 the
    # threshold would round up to the same number and approve it.
    v = torch.tensor([0.1], dtype=torch.float32)

    def monitor(goals):
        return Evaluation(v.expand(goals.shape[0]).clone(), 0.01, 0, "salt", 0.1, -1.0, "op")

    d = GoalFilter(make_env("dubins"), own_threshold_none()).decide(req(1.0, "f32"), monitor)
    assert d.status == Status.NO_SAFE_GOAL, d
    assert d.requested_value == float(v[0]) and "V = 0.1000 > 0.1" in d.reason

    # the candidates alike (a float32 tensor <= 0.1 is True in torch: the scalar is rounded)
    def candidates_at_0_1(goals):
        vals = torch.full((goals.shape[0],), 0.1, dtype=torch.float32)
        if goals.shape[0] == 1:
            vals[0] = 1.0  # the requested goal, asked alone first
        return Evaluation(vals, 0.01, 0, "salt", 0.0, 0.1, "op")

    f = GoalFilter(make_env("dubins"), own_threshold_none())
    d = f.decide(req(1.0, "f32c"), candidates_at_0_1)
    assert d.status == Status.NO_SAFE_GOAL, d


def test_a_candidate_exactly_at_the_suggestion_threshold_is_proposed():
    # every candidate has V = tau_b exactly: V <= tau_b holds, so one is proposed
    def monitor(goals):
        v = torch.full((goals.shape[0],), -0.25, dtype=torch.float64)
        if goals.shape[0] == 1:
            v[0] = 1.0  # the requested goal, asked alone first
        return Evaluation(v, 0.01, 0, "salt", 0.0, -0.25, "op")

    d = GoalFilter(make_env("dubins"), own_threshold_none()).decide(req(1.0, "eq"), monitor)
    assert d.status == Status.ALTERNATIVE and d.proposed_value == -0.25, d


def test_the_filter_judges_by_what_the_monitor_states_not_by_its_name():
    # A value of a plugin's (any name) with its thresholds is judged as V; scores said to be a
    # baseline's flag above 0 whatever the monitor is called, and no threshold applies.
    env = make_env("dubins")

    def stated(name, is_baseline):
        return lambda g: Evaluation(
            torch.full((g.shape[0],), -0.05), 0.01, 0, name, -0.1, -0.1, "op", is_baseline
        )

    v = GoalFilter(env, own_threshold_none()).decide(req(1.0, "v"), stated("my_value", False))
    assert v.status == Status.NO_SAFE_GOAL and "V = -0.0500 > -0.1" in v.reason, v.reason
    b = GoalFilter(env, own_threshold_none()).decide(req(1.0, "b"), stated("salt", True))
    assert b.status == Status.APPROVED and "not flagged by the salt baseline" in b.reason, b


def disc(centre, radius, age=0.01):
    """Safe exactly within ``radius`` of ``centre`` (g_x, g_y): V = |g - centre| - radius."""
    c = torch.tensor(centre)

    def evaluate(goals):
        return Evaluation(values=(goals - c).norm(dim=1) - radius, state_age=age)

    return evaluate


def test_two_dimensional_goals_are_judged_whole(plane):
    """A plugin task's goals (g_x, g_y): each coordinate reaches the value, the answer and the
    re-check (the built-in goal spaces have one dimension)."""
    cfg = FilterConfig(state_timeout=0.5, suggestion_ttl=10.0, search=ContinuousSearchConfig())
    filt = GoalFilter(plane, cfg, clock=Clock())
    safe = disc((1.0, 1.0), 0.5)
    d = filt.decide(Request("a", CONTINUOUS, (1.2, 0.9, 0.0), "", ""), safe)
    assert d.status == Status.APPROVED and d.proposed_goal.tolist() == pytest.approx([1.2, 0.9])
    assert d.requested_value == pytest.approx(math.hypot(0.2, 0.1) - 0.5)
    # (1.0, -1.0) is 2 m from the centre: unsafe, the alternative lies in the disc
    d = filt.decide(Request("b", CONTINUOUS, (1.0, -1.0, 0.0), "", ""), safe)
    assert d.status == Status.ALTERNATIVE and d.requested_value == pytest.approx(1.5)
    x, y, _ = d.proposed.position
    assert math.hypot(x - 1.0, y - 1.0) <= 0.5 + 1e-6
    assert d.distance == pytest.approx(math.hypot(x - 1.0, y + 1.0), abs=1e-5)
    ok, _, run = filt.respond("b", True, safe)
    assert ok and run.status == Status.APPROVED
    assert run.proposed_goal.tolist() == pytest.approx([x, y])
    assert run.proposed_value == pytest.approx(math.hypot(x - 1.0, y - 1.0) - 0.5, abs=1e-6)
    # the disc moved off the suggestion before the answer: the re-check refuses it
    d = filt.decide(Request("c", CONTINUOUS, (1.0, -1.0, 0.0), "", ""), safe)
    ok, reason, _ = filt.respond("c", True, disc((-1.0, 1.0), 0.5))
    assert not ok and "no longer safe" in reason
