"""DubinsCorridor.step against the closed-form solution, and rollouts with hand policies.

Protects the navigation simulator every label comes from: Dubins steps against the closed-form
arc, heading wrap, and rollouts with hand policies.
"""

from __future__ import annotations

import math

import pytest
import torch

from salt_ros.core.outcome import Outcome
from salt_ros.envs.dubins import TWO_PI, DubinsCorridor, DubinsParams
from salt_ros.rollouts.batched import rollout_outcomes

REACHED, FAILED, TIMEOUT = Outcome.REACHED, Outcome.FAILED, Outcome.TIMED_OUT


def closed_form(x0, y0, phi0, w, t, v=1.0):
    """x' = v sin(phi), y' = v cos(phi), phi' = w, integrated exactly (float64)."""
    if w == 0.0:
        return x0 + v * t * math.sin(phi0), y0 + v * t * math.cos(phi0), phi0
    x = x0 + (v / w) * (math.cos(phi0) - math.cos(phi0 + w * t))
    y = y0 + (v / w) * (math.sin(phi0 + w * t) - math.sin(phi0))
    return x, y, phi0 + w * t


def wrap(a):
    return a % TWO_PI


OMEGAS = [-2.0, -1.3, -0.4, 0.25, 0.7, 1.5, 2.0]
STARTS = [(0.0, 0.0, 0.0), (1.2, -2.5, 1.0), (-3.0, 2.0, 4.5), (2.0, 1.0, 6.1)]


@pytest.mark.parametrize("w", OMEGAS)
@pytest.mark.parametrize("start", STARTS)
def test_one_step_matches_closed_form_float64(env, start, w):
    s = torch.tensor([start], dtype=torch.float64)
    out = env.step(s, torch.tensor([w], dtype=torch.float64))
    x, y, phi = closed_form(*start, w, 0.1)
    assert out.dtype == torch.float64
    assert out[0, 0].item() == pytest.approx(x, abs=1e-12)
    assert out[0, 1].item() == pytest.approx(y, abs=1e-12)
    assert out[0, 2].item() == pytest.approx(wrap(phi), abs=1e-12)


@pytest.mark.parametrize("w", OMEGAS)
def test_one_step_matches_closed_form_float32(env, w):
    start = (1.2, -2.5, 1.0)
    out = env.step(torch.tensor([start]), torch.tensor([w]))
    x, y, phi = closed_form(*start, w, 0.1)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out[0], torch.tensor([x, y, wrap(phi)]), atol=2e-6, rtol=0.0)


@pytest.mark.parametrize("w", [-1.7, 0.9])
def test_ten_steps_compose_to_the_closed_form_at_one_second(env, w):
    # Exact integration with omega held: ten 0.1 s steps equal the closed form at t = 1 s.
    start = (-1.0, 0.5, 2.0)
    s = torch.tensor([start], dtype=torch.float64)
    for _ in range(10):
        s = env.step(s, torch.tensor([w], dtype=torch.float64))
    x, y, phi = closed_form(*start, w, 1.0)
    assert s[0, 0].item() == pytest.approx(x, abs=1e-12)
    assert s[0, 1].item() == pytest.approx(y, abs=1e-12)
    assert s[0, 2].item() == pytest.approx(wrap(phi), abs=1e-12)


def test_heading_convention_x_dot_is_sin_phi(env):
    # phi = 0 drives along +y, phi = pi/2 along +x, phi = pi along -y.
    s = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2], [0.0, 0.0, math.pi]])
    out = env.step(s, torch.zeros(3))
    torch.testing.assert_close(out[:, :2], torch.tensor([[0.0, 0.1], [0.1, 0.0], [0.0, -0.1]]))


@pytest.mark.parametrize("w", [0.0, 1e-9, -1e-9])
def test_straight_line_for_zero_and_tiny_omega(env, w):
    start = (0.3, -0.7, 0.8)
    for dtype in (torch.float32, torch.float64):
        out = env.step(torch.tensor([start], dtype=dtype), torch.tensor([w], dtype=dtype))
        assert bool(torch.isfinite(out).all())
        # The straight line is off by about v t (w t / 2) = 5e-12 m for |w| = 1e-9.
        tol = 1e-6 if dtype == torch.float32 else 1e-10
        assert out[0, 0].item() == pytest.approx(0.3 + 0.1 * math.sin(0.8), abs=tol)
        assert out[0, 1].item() == pytest.approx(-0.7 + 0.1 * math.cos(0.8), abs=tol)
        assert out[0, 2].item() == pytest.approx(0.8 + w * 0.1, abs=tol)


def test_omega_is_clipped_to_plus_minus_two(env):
    s = torch.tensor([[0.0, 0.0, 1.0]] * 4, dtype=torch.float64)
    a = torch.tensor([5.0, 2.0, -7.0, -2.0], dtype=torch.float64)
    out = env.step(s, a)
    assert torch.equal(out[0], out[1])
    assert torch.equal(out[2], out[3])
    assert out[0, 2].item() == pytest.approx(1.2, abs=1e-12)
    assert out[2, 2].item() == pytest.approx(0.8, abs=1e-12)
    x, y, _ = closed_form(0.0, 0.0, 1.0, 2.0, 0.1)
    assert out[0, 0].item() == pytest.approx(x, abs=1e-12)
    assert out[0, 1].item() == pytest.approx(y, abs=1e-12)


def test_custom_omega_max_is_respected():
    env = DubinsCorridor(DubinsParams(omega_max=1.0))
    out = env.step(torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64), torch.tensor([3.0]))
    assert out[0, 2].item() == pytest.approx(1.1, abs=1e-6)


def test_heading_wraps_into_zero_two_pi(env):
    s = torch.tensor([[0.0, 0.0, 6.2], [0.0, 0.0, 0.05], [0.0, 0.0, 3.0]], dtype=torch.float64)
    out = env.step(s, torch.tensor([2.0, -2.0, 0.0], dtype=torch.float64))
    assert out[0, 2].item() == pytest.approx(6.4 - TWO_PI, abs=1e-12)
    assert out[1, 2].item() == pytest.approx(TWO_PI - 0.15, abs=1e-12)
    assert out[2, 2].item() == pytest.approx(3.0, abs=1e-12)
    # A long spin stays inside [0, 2 pi) at every step.
    s = torch.tensor([[0.0, 0.0, 0.1], [0.0, 0.0, 6.0]])
    for _ in range(100):
        s = env.step(s, torch.tensor([-2.0, 2.0]))
        assert bool((s[:, 2] >= 0).all()) and bool((s[:, 2] < TWO_PI).all())


def test_heading_never_equals_two_pi_in_float32(env):
    s = torch.tensor([[0.0, 0.0, 0.0]])
    out = env.step(s, torch.tensor([-1e-6]))
    phi = float(out[0, 2])
    assert 0.0 <= phi < TWO_PI


def test_batched_step_equals_one_by_one(env):
    g = torch.Generator().manual_seed(3)
    n = 9
    states = env.sample_states(n, g)
    actions = torch.linspace(-3.0, 3.0, n)  # includes clipped values
    batched = env.step(states, actions)
    for i in range(n):
        single = env.step(states[i : i + 1], actions[i : i + 1])
        torch.testing.assert_close(batched[i], single[0], atol=1e-6, rtol=0.0)
    # [N, 1] actions (what a policy network with 1-D output could give) are accepted too.
    torch.testing.assert_close(env.step(states, actions.reshape(-1, 1)), batched)


def test_step_does_not_modify_its_inputs(env):
    s = torch.tensor([[1.0, 2.0, 3.0]])
    a = torch.tensor([1.0])
    s0, a0 = s.clone(), a.clone()
    env.step(s, a)
    assert torch.equal(s, s0) and torch.equal(a, a0)


# --------------------------------------------------------------------------- rollouts


def test_rollout_outcomes_with_hand_policies(env):
    straight = lambda aug: torch.zeros(aug.shape[0])  # noqa: E731
    states = torch.tensor(
        [
            [3.0, -2.05, 0.0],  # drives +y into the goal disk of (3, 0): y >= -0.5 at step 16
            [3.0, 3.05, 0.0],  # drives +y into the border wall at y = 4.5: step 15
            [3.0, 0.2, 0.0],  # already inside the goal disk: reached at step 0
            [0.0, 2.0, 0.0],  # starts inside the middle wall: failed at step 0
        ]
    )
    goals = torch.zeros(4, 1)
    out = rollout_outcomes(env, straight, states, goals, horizon=50)
    assert out.outcome.tolist() == [REACHED, FAILED, REACHED, FAILED]
    assert out.end_step.tolist() == [16, 15, 0, 0]
    assert out.success.tolist() == [True, False, True, False]


def test_rollout_timeout_when_spinning_in_place(env):
    spin = lambda aug: torch.full((aug.shape[0],), 2.0)  # noqa: E731  radius 0.5 m circle
    out = rollout_outcomes(
        env, spin, torch.tensor([[-3.0, -3.0, 0.0]]), torch.zeros(1, 1), horizon=40
    )
    assert out.outcome.tolist() == [TIMEOUT]
    assert out.end_step.tolist() == [40]
    assert not bool(out.success[0])


def test_rollout_compaction_does_not_change_outcomes(env, pursuit):
    g = torch.Generator().manual_seed(5)
    s, gl = env.sample_states(300, g), env.sample_goals(300, g)
    a = rollout_outcomes(env, pursuit, s, gl, horizon=120, compact_fraction=0.0)
    b = rollout_outcomes(env, pursuit, s, gl, horizon=120, compact_fraction=2.0)  # never
    assert torch.equal(a.outcome, b.outcome)
    assert torch.equal(a.end_step, b.end_step)
    assert b.policy_rows == 300 * 120
    assert a.policy_rows < b.policy_rows
    assert 0 < int(a.success.sum()) < 300


def test_speed_parameter_scales_the_closed_form():
    env = DubinsCorridor(DubinsParams(speed=2.0))
    start = (0.5, -1.0, 2.5)
    out = env.step(
        torch.tensor([start], dtype=torch.float64), torch.tensor([-1.1], dtype=torch.float64)
    )
    x, y, phi = closed_form(*start, -1.1, 0.1, v=2.0)
    assert out[0].tolist() == pytest.approx([x, y, wrap(phi)], abs=1e-12)
