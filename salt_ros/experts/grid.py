"""A regular grid over a box with optional periodic dimensions, and multilinear interpolation."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Grid:
    """Regular grid: ``n[i]`` nodes over [low[i], high[i]], or ``n[i]`` cells if periodic.

    A periodic dimension (a heading) has nodes low + k (high - low) / n for k < n, so the
    node at ``high`` is the node at ``low``.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]
    n: tuple[int, ...]
    periodic: tuple[bool, ...]

    @property
    def ndim(self) -> int:
        """Number of dimensions."""
        return len(self.n)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of a value array on this grid."""
        return tuple(self.n)

    def spacing(self, i: int) -> float:
        """Distance between neighbouring nodes along dimension i."""
        cells = self.n[i] if self.periodic[i] else self.n[i] - 1
        return (self.high[i] - self.low[i]) / cells

    def axis(self, i: int) -> torch.Tensor:
        """Node coordinates along dimension i."""
        return self.low[i] + self.spacing(i) * torch.arange(self.n[i], dtype=torch.float32)

    def nodes(self) -> torch.Tensor:
        """All node coordinates, [prod(n), ndim], in C order of the value array."""
        mesh = torch.meshgrid(*[self.axis(i) for i in range(self.ndim)], indexing="ij")
        return torch.stack([m.reshape(-1) for m in mesh], dim=1)

    def stencil(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flat indices [B, 2^d] and weights [B, 2^d] of the multilinear stencil of points.

        Points outside a non-periodic range are clamped to it (the value there is held).
        """
        idx_lo, frac = [], []
        for i in range(self.ndim):
            u = (points[:, i] - self.low[i]) / self.spacing(i)
            if self.periodic[i]:
                f = torch.floor(u)
                frac.append(u - f)
                idx_lo.append(torch.remainder(f.long(), self.n[i]))
            else:
                u = u.clamp(0.0, self.n[i] - 1.0)
                f = torch.floor(u).clamp(max=self.n[i] - 2)
                frac.append(u - f)
                idx_lo.append(f.long())
        strides = [1] * self.ndim
        for i in range(self.ndim - 2, -1, -1):
            strides[i] = strides[i + 1] * self.n[i + 1]
        flat, weight = [], []
        for corner in range(2**self.ndim):
            fi = torch.zeros_like(idx_lo[0])
            w = torch.ones_like(frac[0])
            for i in range(self.ndim):
                bit = (corner >> i) & 1
                j = idx_lo[i] + bit
                if self.periodic[i]:
                    j = torch.remainder(j, self.n[i])
                fi = fi + j * strides[i]
                w = w * (frac[i] if bit else 1.0 - frac[i])
            flat.append(fi)
            weight.append(w)
        return torch.stack(flat, dim=1), torch.stack(weight, dim=1)

    def interpolate(self, values: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Multilinear interpolation of ``values`` (shape :attr:`shape`, or [K, *shape]).

        Returns [B] for a single array, or [K, B] for a stack of K arrays.
        """
        idx, w = self.stencil(points)
        if values.ndim == self.ndim:
            return (values.reshape(-1)[idx] * w).sum(dim=1)
        flat = values.reshape(values.shape[0], -1)
        return (flat[:, idx] * w.unsqueeze(0)).sum(dim=2)
