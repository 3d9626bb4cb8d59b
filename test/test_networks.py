"""Policy and value networks: clipping, squashing, TorchScript round trips, the monitor.

Protects the shipped network modules: action clipping, value squashing and the bound
projection, and that TorchScript files behave as the eager modules.
"""

from __future__ import annotations

import pytest
import torch

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.model_store import load_model, save_model
from salt_ros.learning.networks import PolicyNet, ValueNet, build_policy, build_value, mlp
from salt_ros.safety.monitor import LearnedValueMonitor, MonitorError


@pytest.fixture
def aug(env):
    g = torch.Generator().manual_seed(0)
    return torch.cat([env.sample_states(64, g), env.sample_goals(64, g)], dim=1)


@pytest.fixture
def policy(env):
    torch.manual_seed(0)
    p = build_policy(env, {"hidden": 32, "layers": 2})
    with torch.no_grad():  # make the raw output reach well past the action bounds
        p.body[-1].weight.mul_(30.0)
    return p.eval()


@pytest.fixture
def value_net(env):
    torch.manual_seed(1)
    v = build_value(env, {"hidden": 32, "layers": 2, "value_scale": 1.0})
    with torch.no_grad():
        v.body[-1].weight.mul_(5.0)
    return v.eval()


def test_mlp_layout_and_bad_activation():
    net = mlp(6, 16, 3, 1, "tanh")
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [
        (6, 16),
        (16, 16),
        (16, 16),
        (16, 1),
    ]
    assert sum(isinstance(m, torch.nn.Tanh) for m in net) == 3
    with pytest.raises(ValueError, match="unknown activation"):
        mlp(6, 16, 2, 1, "gelu")


def test_policy_output_clipped_and_shaped(policy, aug):
    with torch.no_grad():
        a = policy(aug)
        raw = policy.raw(aug)
    assert isinstance(policy, PolicyNet)
    assert a.shape == (64,)
    assert raw.shape == (64, 1)
    assert bool((raw.abs() > 2.0).any()), "the test needs raw outputs beyond the bounds"
    assert bool((a >= -2.0).all()) and bool((a <= 2.0).all())
    torch.testing.assert_close(a, raw[:, 0].clamp(-2.0, 2.0))


def test_value_forward_is_inverse_of_squashed(value_net, aug):
    with torch.no_grad():
        v = value_net(aug)
        y = value_net.squashed(aug)
    assert isinstance(value_net, ValueNet)
    assert v.shape == y.shape == (64,)
    torch.testing.assert_close(v, value_net.squash.inverse(y))
    assert torch.equal(torch.sign(v), torch.sign(y))
    assert bool((v > 0).any()) and bool((v < 0).any())
    # f^-1 stretches: |V| >= |f(V)| for the SymLog
    assert bool((v.abs() >= y.abs() - 1e-6).all())


def test_value_without_squash_is_the_raw_output(env, aug):
    torch.manual_seed(2)
    net = build_value(env, {"hidden": 16, "layers": 1}).eval()
    with torch.no_grad():
        assert torch.equal(net(aug), net.squashed(aug))


def test_build_reads_network_settings(env):
    p = build_policy(env, {"hidden": 8, "layers": 1, "activation": "tanh"})
    assert isinstance(p.body[1], torch.nn.Tanh) and p.body[0].out_features == 8
    assert p.body[0].in_features == 6  # the feature encoding's width
    v = build_value(env, {"hidden": 12, "layers": 2, "value_scale": 3.0})
    assert v.squash.scale == 3.0 and v.body[0].out_features == 12


def test_torchscript_round_trip(policy, value_net, aug):
    sp = torch.jit.script(policy)
    sv = torch.jit.script(value_net)
    with torch.no_grad():
        torch.testing.assert_close(sp(aug), policy(aug), atol=1e-6, rtol=0)
        torch.testing.assert_close(sv(aug), value_net(aug), atol=1e-5, rtol=1e-6)


def test_save_load_round_trip(env, policy, value_net, aug, tmp_path):
    for net, name, kind in ((policy, "policy.pt", "policy"), (value_net, "value.pt", "value")):
        save_model(
            net,
            tmp_path,
            name,
            kind=kind,
            env_description=env.describe(),
            config={"hidden": 32},
            seed=0,
            metrics={"note": "test"},
            input_dim=env.aug_dim,
        )
    lp, ep = load_model(tmp_path, "policy.pt", kind="policy", env_description=env.describe())
    lv, ev = load_model(tmp_path, "value.pt", kind="value", env_description=env.describe())
    assert ep["kind"] == "policy" and ev["kind"] == "value"
    assert ep["input_dim"] == ev["input_dim"] == 4
    with torch.no_grad():
        torch.testing.assert_close(lp(aug), policy(aug), atol=1e-6, rtol=0)
        torch.testing.assert_close(lv(aug), value_net(aug), atol=1e-5, rtol=1e-6)
        torch.testing.assert_close(lv.squashed(aug), value_net.squashed(aug), atol=1e-6, rtol=0)
    # A monitor built from the folder gives the same values through validation.
    mon = LearnedValueMonitor.from_folder(env, tmp_path)
    s, g = env.split(aug)
    torch.testing.assert_close(mon.values(s, g), value_net(aug).detach(), atol=1e-5, rtol=1e-6)


def test_learned_monitor_rejects_wrong_input_dim_and_nan_output(env, value_net, aug):
    scripted = torch.jit.script(value_net)
    with pytest.raises(InvalidInputError, match="5-D"):
        LearnedValueMonitor(env, scripted, {"input_dim": 5})
    broken = build_value(env, {"hidden": 8, "layers": 1}).eval()
    with torch.no_grad():
        broken.body[-1].bias.fill_(float("nan"))
    mon = LearnedValueMonitor(env, torch.jit.script(broken), {"input_dim": 4})
    s, g = env.split(aug)
    with pytest.raises(MonitorError):
        mon.values(s, g)


@pytest.mark.parametrize("scale", [0.0, 1.0])
def test_structured_value_obeys_reach_avoid_structure(env, scale):
    torch.manual_seed(3)
    net = build_value(
        env, {"hidden": 16, "layers": 2, "value_scale": scale, "structured": True}
    ).eval()
    with torch.no_grad():
        net.body[-1].weight.mul_(50.0)  # an MLP output W of either sign, large
    g = torch.Generator().manual_seed(4)
    s, gl = env.sample_states(20000, g), env.sample_goals(20000, g)
    s[:2000, 0] = 3.0 + 0.3 * torch.rand(2000, generator=g)  # many points at the goals
    s[:2000, 1] = gl[:2000, 0]
    aug = env.augment(s, gl)
    with torch.no_grad():
        v = net(aug)
    lm, h = env.target_margin(s, gl), env.failure_margin(s, gl)
    # Signs are exact: a state inside a wall is never safe, one in the target never unsafe.
    assert not bool(((h > 0) & (v <= 0)).any())
    assert not bool(((lm <= 0) & (h <= 0) & (v > 0)).any())
    # Bounds h <= V <= max(l, h) hold up to the rounding of the SymLog round trip (1 ulp).
    tol = 1e-6 * (1.0 + h.abs())
    assert bool((v >= h - tol).all())
    assert bool((v <= torch.maximum(lm, h) + 1e-6 * (1.0 + lm.abs())).all())
    assert bool((v < 0).any()) and bool((v > 0).any())
    with torch.no_grad():
        torch.testing.assert_close(torch.jit.script(net)(aug), v)


def test_unstructured_value_can_contradict_the_margins(env):
    # Without the structure nothing ties V to h: the structured flag is what makes the above hold.
    torch.manual_seed(3)
    net = build_value(env, {"hidden": 16, "layers": 2, "structured": False}).eval()
    with torch.no_grad():
        net.body[-1].bias.fill_(-100.0)
    wall = torch.tensor([[0.0, 2.0, 0.0, 0.0]])
    with torch.no_grad():
        assert net(wall).item() < 0
