"""The one home of the network definitions: MLPs, the policy module and the value module.

Both modules take *raw* augmented states (state then goal, as the environment lays them out)
and carry the environment's feature encoding inside, so their TorchScript files are
self-contained: ``policy(aug) -> action`` and ``value(aug) -> V``.
"""

from __future__ import annotations

import torch
from torch import nn

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


class SymLog(nn.Module):
    """Odd, strictly increasing squashing f(v) = sign(v) c log(1 + |v| / c), and its inverse.

    A strictly increasing f with f(0) = 0 commutes with max and min, so learning the value of
    the margins f(l), f(h) gives f(V): the same zero level set, on a tamer scale (l is a squared
    distance up to ~100 m^2, while the boundary lies within centimetres of zero). A scale of
    zero or less makes f the identity. Scriptable, so it travels inside the value network.
    """

    def __init__(self, scale: float):
        super().__init__()
        self.scale = float(scale)

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        """Apply f."""
        if self.scale <= 0:
            return v
        return torch.sign(v) * self.scale * torch.log1p(v.abs() / self.scale)

    @torch.jit.export
    def inverse(self, y: torch.Tensor) -> torch.Tensor:
        """Apply f^-1."""
        if self.scale <= 0:
            return y
        return torch.sign(y) * self.scale * torch.expm1(y.abs() / self.scale)


def mlp(in_dim: int, hidden: int, layers: int, out_dim: int, activation: str) -> nn.Sequential:
    """``layers`` hidden layers of width ``hidden`` with the named activation, linear output."""
    if activation not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; choose from {sorted(_ACTIVATIONS)}")
    mods: list[nn.Module] = []
    d = in_dim
    for _ in range(layers):
        mods += [nn.Linear(d, hidden), _ACTIVATIONS[activation]()]
        d = hidden
    mods.append(nn.Linear(d, out_dim))
    return nn.Sequential(*mods)


class PolicyNet(nn.Module):
    """Deterministic goal-conditioned policy pi(s; g): raw augmented state -> clipped action."""

    def __init__(
        self,
        features: nn.Module,
        feature_dim: int,
        action_low: list[float],
        action_high: list[float],
        hidden: int = 128,
        layers: int = 3,
        activation: str = "relu",
    ):
        super().__init__()
        self.features = features
        self.body = mlp(feature_dim, hidden, layers, len(action_low), activation)
        self.register_buffer("action_low", torch.tensor(action_low, dtype=torch.float32))
        self.register_buffer("action_high", torch.tensor(action_high, dtype=torch.float32))

    def raw(self, aug: torch.Tensor) -> torch.Tensor:
        """Unclipped network output [N, action_dim] (what behaviour cloning regresses)."""
        return self.body(self.features(aug))

    def forward(self, aug: torch.Tensor) -> torch.Tensor:
        """Action [N, action_dim] clipped to the action bounds; [N] for a 1-D action."""
        a = torch.maximum(torch.minimum(self.raw(aug), self.action_high), self.action_low)
        if a.shape[1] == 1:
            return a[:, 0]
        return a


class ValueNet(nn.Module):
    """Reach-avoid value V(s; g): raw augmented state -> V (V <= 0: safe and live).

    The network regresses ``f(V / target_scale)`` for the SymLog squashing ``f`` of scale
    ``value_scale`` (``value_scale <= 0`` means no squashing; ``target_scale`` brings labels of
    a few millimetres to order one); ``forward`` returns V in margin units and ``squashed``
    returns f(V / target_scale) itself. Both have the same sign.

    With ``structured`` the MLP's estimate W of f(V) is projected onto the bounds that the
    true value always satisfies, h <= V <= max{l, h} (from V = max{h, min{l, V(s+)}}):
    f(V) = max{f(h), min{f(l), W}}, with the task's analytic margins (``margins`` returns
    (l, h)). The projection can only move an estimate closer to the true value. Training
    regresses W itself (:meth:`raw`), so no gradient is lost where the bounds are active.
    Every value then obeys V >= h and V <= max{l, h} (up to
    float rounding of the squashing, and exactly in sign): a state inside a wall is never
    called safe, a state in the target is never called unsafe.
    """

    def __init__(
        self,
        features: nn.Module,
        feature_dim: int,
        margins: nn.Module,
        hidden: int = 512,
        layers: int = 3,
        activation: str = "tanh",
        value_scale: float = 0.0,
        structured: bool = False,
        target_scale: float = 1.0,
    ):
        super().__init__()
        if not target_scale > 0:
            raise ValueError(f"target_scale must be > 0, got {target_scale}")
        self.features = features
        self.margins = margins
        self.body = mlp(feature_dim, hidden, layers, 1, activation)
        self.squash = SymLog(value_scale)
        self.structured = bool(structured)
        self.target_scale = float(target_scale)

    @torch.jit.export
    def raw(self, aug: torch.Tensor) -> torch.Tensor:
        """The MLP's estimate W of f(V), before any projection, [N]."""
        return self.body(self.features(aug))[:, 0]

    def squashed(self, aug: torch.Tensor) -> torch.Tensor:
        """f(V / target_scale), [N] (projected onto the value's bounds when ``structured``)."""
        w = self.raw(aug)
        if self.structured:
            lm, h = self.margins(aug)
            s = self.target_scale
            w = torch.maximum(self.squash(h / s), torch.minimum(self.squash(lm / s), w))
        return w

    def forward(self, aug: torch.Tensor) -> torch.Tensor:
        """Value V in margin units, [N]."""
        return self.target_scale * self.squash.inverse(self.squashed(aug))


def build_policy(env, cfg: dict) -> PolicyNet:
    """A policy network for ``env`` from the ``bc.network`` config section."""
    feats = env.features()
    return PolicyNet(
        feats,
        feats.out_dim,
        list(env.action_space.low),
        list(env.action_space.high),
        hidden=int(cfg.get("hidden", 128)),
        layers=int(cfg.get("layers", 3)),
        activation=str(cfg.get("activation", "relu")),
    )


def build_value(env, cfg: dict) -> ValueNet:
    """A value network for ``env`` from the ``value.network`` config section."""
    feats = env.features()
    return ValueNet(
        feats,
        feats.out_dim,
        env.margin_module(),
        hidden=int(cfg.get("hidden", 512)),
        layers=int(cfg.get("layers", 3)),
        activation=str(cfg.get("activation", "tanh")),
        value_scale=float(cfg.get("value_scale", 0.0)),
        structured=bool(cfg.get("structured", False)),
        target_scale=float(cfg.get("target_scale", 1.0)),
    )
