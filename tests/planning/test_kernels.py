"""The compiled safety kernels' building blocks against NumPy's own answers."""

import numpy as np

from mtgnav.planning import _kernels


def test_buckets_hold_every_point_on_the_grid_once():
    rng = np.random.default_rng(0)
    points = rng.uniform(-3.0, 7.0, (500, 2))
    grid = np.array([0.0, -1.0, 0.5, 8, 10])  # x0, y0, side, H, W: part of the points is off it
    start = np.empty(81, np.int64)
    order = np.empty(500, np.int64)
    _kernels.bucket(points, 500, grid, start, order)
    rows = np.floor((points[:, 0] - 0.0) / 0.5)
    cols = np.floor((points[:, 1] + 1.0) / 0.5)
    on = (rows >= 0) & (rows < 8) & (cols >= 0) & (cols < 10)
    for f in range(80):
        got = np.sort(order[start[f] : start[f + 1]])
        want = np.flatnonzero(on & (rows * 10 + cols == f))
        np.testing.assert_array_equal(got, want)
    assert start[80] == on.sum()
