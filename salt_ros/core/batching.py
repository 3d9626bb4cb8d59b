"""Chunked inference over large batches (evaluation rolls out up to a million states at once)."""

from __future__ import annotations

from collections.abc import Callable

import torch

Policy = Callable[[torch.Tensor], torch.Tensor]


def batched_forward(fn: Policy, x: torch.Tensor, chunk: int = 65536) -> torch.Tensor:
    """Apply ``fn`` to ``x`` in chunks of at most ``chunk`` rows (cache-friendly, same result)."""
    with torch.inference_mode():
        if x.shape[0] <= chunk:
            return fn(x)
        return torch.cat([fn(c) for c in x.split(chunk)])
