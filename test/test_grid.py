"""Grid: node layout and multilinear interpolation (exact on linear data, periodic wrap).

Protects the expert's value grid: node layout and interpolation, exact on linear data.
"""

from __future__ import annotations

import math

import pytest
import torch

from salt_ros.experts.grid import Grid


def lin(x, y):
    return 2.0 * x - 3.0 * y + 1.0


@pytest.fixture
def grid2():
    return Grid((-1.0, 0.0), (1.0, 2.0), (5, 9), (False, False))


def test_axis_spacing_and_nodes_order(grid2):
    assert grid2.spacing(0) == pytest.approx(0.5)
    assert grid2.spacing(1) == pytest.approx(0.25)
    torch.testing.assert_close(grid2.axis(0), torch.tensor([-1.0, -0.5, 0.0, 0.5, 1.0]))
    nodes = grid2.nodes()
    assert nodes.shape == (45, 2)
    # C order: the last dimension varies fastest.
    torch.testing.assert_close(nodes[1], torch.tensor([-1.0, 0.25]))
    torch.testing.assert_close(nodes[9], torch.tensor([-0.5, 0.0]))


def test_interpolation_reproduces_node_values(grid2):
    g = torch.Generator().manual_seed(0)
    values = torch.randn(grid2.shape, generator=g)
    out = grid2.interpolate(values, grid2.nodes())
    torch.testing.assert_close(out, values.reshape(-1), atol=1e-6, rtol=0)


def test_interpolation_exact_for_linear_function(grid2):
    nodes = grid2.nodes().double()
    values = lin(nodes[:, 0], nodes[:, 1]).reshape(grid2.shape)
    g = torch.Generator().manual_seed(1)
    pts = torch.rand(200, 2, generator=g, dtype=torch.float64)
    pts[:, 0] = pts[:, 0] * 2.0 - 1.0
    pts[:, 1] = pts[:, 1] * 2.0
    pts = torch.cat(
        [pts, torch.tensor([[1.0, 2.0], [-1.0, 0.0], [1.0, 0.0]], dtype=torch.float64)]
    )
    out = grid2.interpolate(values, pts)
    torch.testing.assert_close(out, lin(pts[:, 0], pts[:, 1]), atol=1e-9, rtol=0)


def test_interpolation_exact_for_bilinear_function(grid2):
    nodes = grid2.nodes().double()
    values = (nodes[:, 0] * nodes[:, 1]).reshape(grid2.shape)
    pts = torch.tensor([[0.3, 1.1], [-0.9, 0.05], [0.77, 1.99]], dtype=torch.float64)
    out = grid2.interpolate(values, pts)
    torch.testing.assert_close(out, pts[:, 0] * pts[:, 1], atol=1e-9, rtol=0)


def test_points_outside_non_periodic_range_hold_the_edge_value(grid2):
    nodes = grid2.nodes().double()
    values = lin(nodes[:, 0], nodes[:, 1]).reshape(grid2.shape)
    pts = torch.tensor([[5.0, 1.0], [-3.0, -1.0], [0.25, 7.0]], dtype=torch.float64)
    expected = torch.tensor([lin(1.0, 1.0), lin(-1.0, 0.0), lin(0.25, 2.0)], dtype=torch.float64)
    torch.testing.assert_close(grid2.interpolate(values, pts), expected, atol=1e-9, rtol=0)


def test_periodic_dimension_wraps():
    n = 8
    grid = Grid((0.0,), (2 * math.pi,), (n,), (True,))
    dphi = 2 * math.pi / n
    assert grid.spacing(0) == pytest.approx(dphi)
    values = torch.arange(1.0, n + 1.0, dtype=torch.float64)  # v_k = k + 1
    pts = torch.tensor(
        [
            [3 * dphi],  # a node
            [7.5 * dphi],  # between the last node and 2 pi == node 0
            [-0.25 * dphi],  # just below 0 wraps to between node 7 and node 0
            [2 * math.pi],  # 2 pi is node 0
            [2 * math.pi + 2.5 * dphi],  # a full turn further
            [-4 * math.pi + 2.5 * dphi],  # two full turns back
        ],
        dtype=torch.float64,
    )
    out = grid.interpolate(values, pts)
    expected = torch.tensor([4.0, 0.5 * 8 + 0.5 * 1, 0.25 * 8 + 0.75 * 1, 1.0, 3.5, 3.5])
    torch.testing.assert_close(out, expected.double(), atol=1e-9, rtol=0)


def test_mixed_grid_linear_plus_periodic_and_stacked_values():
    grid = Grid((-1.0, -1.0, 0.0), (1.0, 1.0, 2 * math.pi), (5, 5, 6), (False, False, True))
    nodes = grid.nodes().double()
    periodic_part = torch.tensor([0.0, 1.0, 4.0, 2.0, -1.0, 3.0], dtype=torch.float64)
    k = torch.round(nodes[:, 2] / grid.spacing(2)).long()
    v = (lin(nodes[:, 0], nodes[:, 1]) + periodic_part[k]).reshape(grid.shape)
    pts = torch.tensor(
        [[0.1, -0.3, 0.5 * grid.spacing(2)], [0.9, 0.2, 2 * math.pi - 0.5 * grid.spacing(2)]],
        dtype=torch.float64,
    )
    expected = lin(pts[:, 0], pts[:, 1]) + torch.tensor([0.5, 1.5], dtype=torch.float64)
    out = grid.interpolate(v, pts)
    torch.testing.assert_close(out, expected, atol=1e-9, rtol=0)
    stacked = grid.interpolate(torch.stack([v, 2 * v, v - 1]), pts)
    assert stacked.shape == (3, 2)
    torch.testing.assert_close(stacked, torch.stack([expected, 2 * expected, expected - 1]))


def test_stencil_weights_are_a_partition_of_unity():
    grid = Grid((-5.0, -5.0, 0.0), (5.0, 5.0, 2 * math.pi), (11, 11, 12), (False, False, True))
    g = torch.Generator().manual_seed(2)
    pts = torch.rand(100, 3, generator=g) * torch.tensor([14.0, 14.0, 20.0]) - 7.0
    idx, w = grid.stencil(pts)
    assert idx.shape == (100, 8) and w.shape == (100, 8)
    assert bool((w >= -1e-6).all())
    torch.testing.assert_close(w.sum(dim=1), torch.ones(100))
    assert int(idx.min()) >= 0 and int(idx.max()) < 11 * 11 * 12
