"""TopRank and RelRank: how well a measure's ranking agrees with a (simulated) human's.

As defined in the SALT paper, for one query (a requested goal and n candidates):

- TopRank is 1 if the measure's most similar candidate is the human's most similar one, else 0.
- RelRank is the fraction of the C(n, 2) candidate pairs whose relative order the measure gets
  the same as the human; a disagreeing pair counts 0 (not -1).

Both take distances (lower is more similar) so that a measure's ties are visible: the human's
rankings are strict, and a pair the measure ties, or a tie at its top, counts as a disagreement.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


def _check(method: torch.Tensor, human: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    m = torch.as_tensor(method, dtype=torch.float64).reshape(-1)
    h = torch.as_tensor(human, dtype=torch.float64).reshape(-1)
    if m.shape != h.shape or m.numel() < 2:
        raise ValueError(f"need two equal-length score lists of >= 2, got {m.shape}, {h.shape}")
    if not (bool(torch.isfinite(m).all()) and bool(torch.isfinite(h).all())):
        raise ValueError("scores must be finite")
    if torch.unique(h).numel() != h.numel():
        raise ValueError("the human's ranking must be strict (no tied distances)")
    return m, h


def top_rank(method: torch.Tensor, human: torch.Tensor) -> int:
    """1 if the measure's unique closest candidate is the human's closest, else 0."""
    m, h = _check(method, human)
    best = int(torch.argmin(h))
    others = torch.cat([m[:best], m[best + 1 :]])
    return int(bool((m[best] < others).all()))


def rel_rank(method: torch.Tensor, human: torch.Tensor) -> float:
    """Fraction of candidate pairs ordered the same way by the measure as by the human."""
    m, h = _check(method, human)
    i, j = torch.triu_indices(m.numel(), m.numel(), offset=1)
    agree = torch.sign(m[i] - m[j]) == torch.sign(h[i] - h[j])
    return float(agree.double().mean())


def positions(ranking: Sequence[str], items: Sequence[str]) -> torch.Tensor:
    """Rank positions (0 = most similar) of ``items`` in a strict ``ranking`` of the same items."""
    if sorted(ranking) != sorted(items) or len(set(items)) != len(items):
        raise ValueError(f"ranking {list(ranking)} is not an order of {list(items)}")
    pos = {x: k for k, x in enumerate(ranking)}
    return torch.tensor([float(pos[x]) for x in items], dtype=torch.float64)


def top_rank_of_rankings(method: Sequence[str], human: Sequence[str]) -> int:
    """TopRank of two strict rankings (lists, most similar first)."""
    return top_rank(positions(method, human), positions(human, human))


def rel_rank_of_rankings(method: Sequence[str], human: Sequence[str]) -> float:
    """RelRank of two strict rankings (lists, most similar first)."""
    return rel_rank(positions(method, human), positions(human, human))
