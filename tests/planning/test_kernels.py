"""The compiled safety kernels' building blocks against NumPy's own answers."""

import numpy as np
import pytest

from mtgnav.planning import _kernels


@pytest.mark.parametrize("seed", range(6))
def test_percentile_is_numpys_to_the_bit(seed):
    # Continuous, rounded (many ties), heavy-tailed and constant samples; tiny and large sizes.
    rng = np.random.default_rng(seed)
    hist = np.zeros(4096, np.int64)
    for n in (1, 2, 3, 10, 97, 5000):
        for a in (
            rng.normal(size=n),
            np.round(rng.normal(size=n), 1),
            rng.exponential(size=n) ** 4,
            np.full(n, -0.6),
        ):
            for q in (0.0, 10.0, 50.0, 99.9, 100.0):
                assert _kernels.percentile(a.copy(), n, q, hist) == np.percentile(a, q)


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
