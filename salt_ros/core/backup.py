"""The reach-avoid backups: the one place that defines how l and h combine into a value.

Conventions: target set ``l <= 0``, failure set ``h > 0``. The undiscounted value obeys

    V(s) = max{h(s), min{l(s), V(s+)}},

and the learnable discounted form (Fisac et al., Hsu et al.) is

    V(s) = gamma max{h(s), min{l(s), V(s+)}} + (1 - gamma) max{l(s), h(s)}.

``V <= 0`` means: from s the policy reaches the target without failing first.
"""

from __future__ import annotations

import torch


def reach_avoid_backup(l: torch.Tensor, h: torch.Tensor, v_next: torch.Tensor) -> torch.Tensor:
    """Undiscounted backup max{h, min{l, V(s+)}}."""
    return torch.maximum(h, torch.minimum(l, v_next))


def discounted_backup(
    l: torch.Tensor, h: torch.Tensor, v_next: torch.Tensor, gamma: float
) -> torch.Tensor:
    """Discounted backup gamma max{h, min{l, V(s+)}} + (1 - gamma) max{l, h}."""
    return gamma * reach_avoid_backup(l, h, v_next) + (1.0 - gamma) * torch.maximum(l, h)


def trajectory_values(l: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """Exact undiscounted values along trajectories, by the backup applied backwards.

    ``l`` and ``h`` are [T + 1, N] margins at steps 0..T. The value at the last step is
    max{l, h} (no future), and V_t = max{h_t, min{l_t, V_{t+1}}} before it; so V_t <= 0
    exactly when the trajectory from step t reaches l <= 0 by step T with h <= 0 throughout.
    """
    v = torch.empty_like(l)
    v[-1] = torch.maximum(l[-1], h[-1])
    for t in range(l.shape[0] - 2, -1, -1):
        v[t] = reach_avoid_backup(l[t], h[t], v[t + 1])
    return v
