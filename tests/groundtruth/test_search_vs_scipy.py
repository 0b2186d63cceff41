"""The grid search against an independent one: ``scipy.sparse.csgraph.dijkstra`` on the same
8-connected graph (a move costs its length times the mean of its two cells' multipliers, no
diagonal past a blocked cell) finds the same shortest-path costs on random grids, with and
without the cutoff, and the tree ``dijkstra`` returns realises them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from mtgnav.groundtruth import dijkstra, trace_path
from mtgnav.groundtruth.planner import DC, DR

RTOL = 1e-6  # the search adds two float32 multipliers in float32; the reference in float64


def grid_graph(cost: np.ndarray, cell_size: float) -> coo_matrix:
    """The search's graph as a sparse matrix (h*w, h*w), written from the docstring's rules."""
    h, w = cost.shape
    free = np.isfinite(cost)
    rows, cols, weights = [], [], []
    r, c = np.indices((h, w))
    for dr, dc in zip(DR, DC, strict=True):
        rr, cc = r + dr, c + dc
        inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        rr, cc = np.clip(rr, 0, h - 1), np.clip(cc, 0, w - 1)
        ok = inside & free & free[rr, cc]
        if dr and dc:  # both cells beside a diagonal move must be free
            ok &= free[r, cc] & free[rr, c]
        step = cell_size * (np.sqrt(2.0) if dr and dc else 1.0)
        rows.append((r * w + c)[ok])
        cols.append((rr * w + cc)[ok])
        weights.append(step * 0.5 * (cost[r, c][ok].astype(np.float64) + cost[rr, cc][ok]))
    n = h * w
    return coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), (n, n)
    )


def random_grid(seed: int) -> tuple[np.ndarray, tuple[int, int]]:
    """A (h, w) float32 costmap of multipliers in [1, 3] with a quarter of cells blocked, and a
    free start cell."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(20, 60, size=2)
    cost = rng.uniform(1.0, 3.0, (h, w)).astype(np.float32)
    cost[rng.random((h, w)) < 0.25] = np.inf
    free = np.argwhere(np.isfinite(cost))
    start = free[rng.integers(len(free))]
    return cost, (int(start[0]), int(start[1]))


def path_cost(cells: np.ndarray, cost: np.ndarray, cell_size: float) -> tuple[float, float]:
    """Weighted cost and metric length [m] of a cell path (N, 2)."""
    steps = np.diff(cells, axis=0)
    length = np.where(np.abs(steps).sum(axis=1) == 2, np.sqrt(2.0), 1.0) * cell_size
    c = cost[cells[:, 0], cells[:, 1]].astype(np.float64)
    return float((length * 0.5 * (c[:-1] + c[1:])).sum()), float(length.sum())


@pytest.mark.parametrize("seed", range(8))
def test_costs_equal_scipy_shortest_paths_on_random_grids(seed):
    cost, start = random_grid(seed)
    cell = 0.2
    res = dijkstra(cost, start, cell_size=cell)
    ref = csgraph_dijkstra(grid_graph(cost, cell), indices=start[0] * cost.shape[1] + start[1])
    ref = ref.reshape(cost.shape)
    assert np.isfinite(ref).sum() > 50  # the start reaches a good part of the grid
    np.testing.assert_array_equal(np.isfinite(res.cost), np.isfinite(ref))  # same reach
    np.testing.assert_allclose(res.cost, ref, rtol=RTOL, atol=0)
    # the returned tree realises those costs, and `length` is its paths' metric length
    rng = np.random.default_rng(seed)
    reached = np.argwhere(np.isfinite(ref))
    for r, c in reached[rng.choice(len(reached), size=10, replace=False)]:
        cells = trace_path(res.parent, int(r), int(c))
        assert tuple(cells[0]) == start and tuple(cells[-1]) == (r, c)
        got_cost, got_length = path_cost(cells, cost, cell)
        assert got_cost == pytest.approx(ref[r, c], rel=RTOL)
        assert got_length == pytest.approx(res.length[r, c], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_cutoff_equals_scipy_limit(seed):
    cost, start = random_grid(100 + seed)
    full = csgraph_dijkstra(grid_graph(cost, 1.0), indices=start[0] * cost.shape[1] + start[1])
    full = full.reshape(cost.shape)
    values = np.unique(full[np.isfinite(full)])
    i = len(values) // 2
    limit = float(values[i] + values[i + 1]) / 2  # the median, away from any path's cost
    res = dijkstra(cost, start, max_cost=limit)
    within = full <= limit
    assert 0 < within.sum() < np.isfinite(full).sum()
    np.testing.assert_allclose(res.cost[within], full[within], rtol=RTOL, atol=0)
    assert np.isinf(res.cost[~within]).all()
