"""Target and failure margins at hand-computed points, features, and input validation.

Protects l and h, the definition of success and failure, at hand-computed points, and their
input validation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.envs import make_env
from salt_ros.envs.base import check_batch
from salt_ros.envs.dubins import DubinsCorridor

# ---------------------------------------------------------------- target margin


@pytest.mark.parametrize(
    "x, y, gy, expected",
    [
        (3.0, 0.0, 0.0, -0.25),  # goal centre
        (3.0, 0.3, 0.0, 0.09 - 0.25),  # inside the disk
        (3.5, 1.0, 1.0, 0.0),  # on the rim: counts as reached (l <= 0)
        (3.0, 2.4, 3.0, 0.36 - 0.25),  # just outside
        (0.0, 0.0, -3.0, 9.0 + 9.0 - 0.25),
        (-4.0, 4.0, 3.0, 49.0 + 1.0 - 0.25),
    ],
)
def test_target_margin_hand_values(env, x, y, gy, expected):
    lm = env.target_margin(torch.tensor([[x, y, 1.0]]), torch.tensor([[gy]]))
    assert lm.shape == (1,)
    assert lm.item() == pytest.approx(expected, abs=1e-6)


def test_target_margin_batched_and_ignores_heading(env):
    s = torch.tensor([[3.0, 0.3, 0.0], [3.0, 0.3, 2.0], [2.0, 1.0, 5.0]])
    g = torch.tensor([[0.0], [0.0], [1.0]])
    torch.testing.assert_close(env.target_margin(s, g), torch.tensor([-0.16, -0.16, 0.75]))


# ---------------------------------------------------------------- failure margin


@pytest.mark.parametrize(
    "x, y, expected",
    [
        (0.0, 0.0, -0.5),  # gap centre: 0.5 m to either wall block
        (0.0, 2.0, 0.5),  # inside the middle wall block, 0.5 m from its sides
        (0.0, -3.0, 0.5),  # inside the lower block
        (0.0, 0.3, -0.2),  # in the gap, 0.2 m below the upper block
        (4.9, 0.0, 0.4),  # in the right border wall (free space ends at x = 4.5)
        (-4.6, 1.0, 0.1),  # in the left border wall
        (-3.0, -3.0, -1.5),  # free space, 1.5 m from the border
        (6.0, 0.0, 1.5),  # outside the world
        (-6.0, -6.0, math.hypot(1.5, 1.5)),  # outside the world, beyond a corner
        (1.0, 0.0, -math.hypot(0.5, 0.5)),  # free, nearest wall points: gap corners
        (0.8, 0.1, -0.5),  # free, nearest: the gap corner (0.5, 0.5), distance 0.5
        (0.5, 0.5, 0.0),  # exactly on the corner: h = 0 is not a failure
        (2.0, 4.5, 0.0),  # exactly on the border wall
    ],
)
def test_failure_margin_hand_values(env, x, y, expected):
    h = env.failure_margin(torch.tensor([[x, y, 0.7]]), torch.tensor([[0.0]]))
    assert h.shape == (1,)
    assert h.item() == pytest.approx(expected, abs=1e-6)


def test_failure_margin_ignores_goal_and_heading(env):
    s = torch.tensor([[0.8, 0.1, 0.0], [0.8, 0.1, 4.0]])
    a = env.failure_margin(s, torch.tensor([[-3.0], [3.0]]))
    b = env.failure_margin(s)
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(a, torch.tensor([-0.5, -0.5]))


def test_failure_margin_is_a_distance_in_free_space(env):
    # In free space, |h| is the distance to the nearest wall point, so h is 1-Lipschitz.
    g = torch.Generator().manual_seed(0)
    s = env.sample_free_states(2000, g)
    d = torch.randn(2000, 2, generator=g) * 0.05
    s2 = s.clone()
    s2[:, :2] += d
    dh = (env.failure_margin(s2) - env.failure_margin(s)).abs()
    assert bool((dh <= d.norm(dim=1) + 1e-5).all())


def test_sample_free_states_respects_clearance(env):
    g = torch.Generator().manual_seed(1)
    s = env.sample_free_states(500, g, clearance=0.3)
    assert s.shape == (500, 3)
    assert bool((env.failure_margin(s) <= -0.3).all())


# ---------------------------------------------------------------- features


def test_features_hand_values(env):
    feats = env.features()
    aug = torch.tensor([[2.5, -1.0, math.pi / 2, 1.5]])
    out = feats(aug)
    torch.testing.assert_close(out, torch.tensor([[0.5, -0.2, 1.0, 0.0, 0.6, 0.3]]))
    assert feats.out_dim == 6
    scripted = torch.jit.script(feats)
    torch.testing.assert_close(scripted(aug), out)


def test_make_env_and_describe():
    env = make_env({"name": "dubins", "speed": 1.0})
    assert isinstance(env, DubinsCorridor)
    assert env.aug_dim == 4
    d = env.describe()
    assert d["name"] == "dubins" and d["dt"] == 0.1 and d["horizon"] == 400
    assert isinstance(make_env("dubins"), DubinsCorridor)
    with pytest.raises(ValueError, match="unknown environment"):
        make_env({"name": "cartpole"})


def test_augment_and_split_round_trip(env):
    s = torch.tensor([[1.0, 2.0, 3.0]])
    g = torch.tensor([[-1.5]])
    aug = env.augment(s, g)
    assert aug.tolist() == [[1.0, 2.0, 3.0, -1.5]]
    s2, g2 = env.split(aug)
    assert torch.equal(s2, s) and torch.equal(g2, g)


# ---------------------------------------------------------------- validation

BAD_STATES = [
    torch.tensor([[0.0, 0.0, float("nan")]]),
    torch.tensor([[0.0, 0.0, 0.0], [float("inf"), 0.0, 0.0]]),
    torch.tensor([[0.0, -float("inf"), 0.0]]),
    torch.zeros(3),  # 1-D
    torch.zeros(2, 4),  # wrong width
    torch.zeros(1, 2, 3),  # 3-D
    torch.zeros(2, 3, dtype=torch.long),  # not floating point
]


@pytest.mark.parametrize("bad", BAD_STATES)
def test_check_states_rejects(env, bad):
    with pytest.raises(InvalidInputError):
        env.check_states(bad)


def test_check_states_rejects_non_tensor_and_names_row(env):
    with pytest.raises(InvalidInputError, match="torch.Tensor"):
        env.check_states(np.zeros((2, 3), dtype=np.float32))
    bad = torch.zeros(5, 3)
    bad[3, 1] = float("nan")
    with pytest.raises(InvalidInputError, match="index 3"):
        env.check_states(bad)


def test_check_states_accepts_valid_and_returns_it(env):
    s = torch.tensor([[0.0, 0.0, 0.0], [10.0, -10.0, 7.0]])  # bounds are not enforced on states
    assert env.check_states(s) is s
    assert check_batch("x", torch.zeros(0, 3), 3).shape == (0, 3)


BAD_GOALS = [
    torch.tensor([[float("nan")]]),
    torch.tensor([[0.0], [float("inf")]]),
    torch.tensor([[3.5]]),
    torch.tensor([[-3.01]]),
    torch.tensor([0.0]),  # 1-D
    torch.zeros(1, 2),  # g_x is not a goal coordinate
    torch.zeros(1, 1, dtype=torch.int32),
]


@pytest.mark.parametrize("bad", BAD_GOALS)
def test_check_goals_rejects(env, bad):
    with pytest.raises(InvalidInputError):
        env.check_goals(bad)


def test_check_goals_accepts_bounds_and_names_row(env):
    ok = torch.tensor([[-3.0], [0.0], [3.0], [3.0 + 5e-7]])
    assert env.check_goals(ok) is ok
    with pytest.raises(InvalidInputError, match="index 2"):
        env.check_goals(torch.tensor([[0.0], [1.0], [4.0]]))


def test_margin_module_matches_env_margins_and_scripts(env):
    g = torch.Generator().manual_seed(4)
    s, gl = env.sample_states(500, g), env.sample_goals(500, g)
    s[:100, :2] *= 1.3  # some points outside the world too
    aug = env.augment(s, gl)
    mod = env.margin_module()
    lm, h = mod(aug)
    torch.testing.assert_close(lm, env.target_margin(s, gl))
    torch.testing.assert_close(h, env.failure_margin(s, gl))
    scripted = torch.jit.script(mod)
    ls, hs = scripted(aug)
    torch.testing.assert_close(ls, lm)
    torch.testing.assert_close(hs, h)
    # hand values through the module: gap centre and a wall point, goal (3, 0)
    lm, h = mod(torch.tensor([[0.0, 0.0, 0.0, 0.0], [0.0, 2.0, 1.0, 0.0]]))
    torch.testing.assert_close(lm, torch.tensor([8.75, 12.75]))
    torch.testing.assert_close(h, torch.tensor([-0.5, 0.5]))


@pytest.mark.parametrize("name", ["dubins", "robosuite"])
def test_small_batches_are_checked_as_the_tensor_ops_check_them(monkeypatch, name):
    """The Python-float path for small batches gives the same answer and message as torch's."""
    from salt_ros.envs import base

    e = make_env(name)
    gen = torch.Generator().manual_seed(0)
    low, high = e.goal_space.low_tensor(), e.goal_space.high_tensor()
    d = e.goal_space.dim
    cases = []
    for dtype in (torch.float32, torch.float64):
        for n in (1, 2, 5):
            for _ in range(40):
                g = (low + (high - low) * torch.rand(n, d, generator=gen)).to(dtype)
                k = int(torch.randint(0, 8, (1,), generator=gen))
                r, c = int(torch.randint(0, n, (1,), generator=gen)), k % d
                # the widened bounds in this dtype, and the values next to them: which side
                # these fall on depends on the rounding in this dtype
                lo = e.goal_space.low_tensor(dtype)[c] - 1e-6
                hi = e.goal_space.high_tensor(dtype)[c] + 1e-6
                inf = torch.tensor(math.inf, dtype=dtype)
                edge = [lo, hi, torch.nextafter(lo, -inf), torch.nextafter(hi, inf)]
                edge += [torch.nextafter(lo, inf), torch.nextafter(hi, -inf)]
                if k < 6:
                    g[r, c] = edge[k]
                elif k == 6:
                    g[r, c] = float("nan") if r % 2 else float("inf")
                cases.append(g)

    def outcome(fn, g):
        try:
            return ("ok", fn(g) is g)
        except InvalidInputError as exc:
            return ("error", str(exc))

    def check(g):  # the base class's check (an environment may add its own rules)
        return base.Environment.check_goals(e, g)

    fast = [outcome(check, g) for g in cases]
    monkeypatch.setattr(base, "SMALL_BATCH", 0)
    tensor = [outcome(check, g) for g in cases]
    assert fast == tensor
    assert {f[0] for f in fast} == {"ok", "error"}
    assert sum("non-finite" in str(f[1]) for f in fast) > 10
    assert sum("outside" in str(f[1]) for f in fast) > 10


def test_small_state_batches_are_checked_as_the_tensor_ops_check_them(monkeypatch):
    from salt_ros.envs import base

    gen = torch.Generator().manual_seed(1)
    cases = []
    for n in (1, 3, 7):
        for _ in range(30):
            x = torch.randn(n, 3, generator=gen)
            for _ in range(int(torch.randint(0, 3, (1,), generator=gen))):  # 0-2 bad entries
                r, c = (int(v) for v in torch.randint(0, 3, (2,), generator=gen))
                x[r % n, c] = (float("nan"), float("inf"), -float("inf"))[(r + c) % 3]
            cases.append(x)

    def outcome(x):
        try:
            return ("ok", base.check_batch("states", x, 3) is x)
        except InvalidInputError as exc:
            return ("error", str(exc))

    fast = [outcome(x) for x in cases]
    monkeypatch.setattr(base, "SMALL_BATCH", 0)
    assert fast == [outcome(x) for x in cases]
    assert {f[0] for f in fast} == {"ok", "error"}
