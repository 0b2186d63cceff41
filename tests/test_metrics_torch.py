"""The torch twins equal the NumPy metrics on random inputs, and only they need torch."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from mtgnav import metrics, metrics_torch
from mtgnav.geometry import average_hausdorff, pairwise_hausdorff
from mtgnav.world.localgrid import LocalGridConfig

GRID = LocalGridConfig(x_range=(-2.0, 18.0), y_range=(-10.0, 10.0), resolution=0.5)


@pytest.fixture(params=range(5))
def rng(request):
    return np.random.default_rng(request.param)


def t(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.asarray(a, dtype=np.float64))


def test_average_and_pairwise_hausdorff_equal_the_numpy_ones(rng):
    a, b = rng.normal(0, 5, (3, 4, 16, 2)), rng.normal(0, 5, (3, 6, 11, 2))
    np.testing.assert_allclose(
        metrics_torch.average_hausdorff(t(a), t(b[:, :4])).numpy(),
        average_hausdorff(a, b[:, :4]),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        metrics_torch.pairwise_hausdorff(t(a), t(b)).numpy(), pairwise_hausdorff(a, b), rtol=1e-12
    )


def test_coverage_per_frame_equals_the_numpy_one(rng):
    gt, gen = rng.normal(0, 3, (6, 4, 16, 2)), rng.normal(0, 3, (6, 5, 16, 2))
    mask = rng.random((6, 4)) < 0.6
    mask[0] = False  # a frame without ground truth: NaN in both
    got = metrics_torch.coverage_rate(t(gt), t(gen), torch.from_numpy(mask)).numpy()
    want = metrics.coverage_rate(gt, gen, mask)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert np.isnan(got[0])


def test_local_non_traversable_equals_the_numpy_one(rng):
    h, w = GRID.shape
    field = rng.normal(0.3, 1.0, (4, h, w))  # about 40% of the cells non-traversable
    trajs = np.cumsum(rng.normal([1.0, 0.0], 0.8, (4, 5, 16, 2)), axis=-2)  # some leave the grid
    trajs[0, 0] = 0.0  # a zero-length path: the share of its points
    got = metrics_torch.local_non_traversable(t(trajs), t(field), GRID.frame).numpy()
    want = metrics.local_non_traversable(trajs, field, GRID.frame)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert 0.0 < want.min() and want.max() < 1.0


def test_local_non_traversable_is_the_share_of_path_length_by_hand():
    field = np.ones((1, *GRID.shape))
    field[0, :, 20] = -1.0  # column 20: y in [0, 0.5), the line straight ahead
    x = np.arange(1, 17, dtype=np.float64)
    ahead = np.stack([x, np.zeros(16)], -1)  # 16 m on the bad column
    # A first step 1 m to the left, half of it on the bad column, then 15 m along y = 1.
    side = np.stack([x - 1, np.ones(16)], -1)
    rate = metrics.local_non_traversable(np.stack([ahead, side])[None], field, GRID.frame)
    assert rate[0] == pytest.approx((1.0 + 0.5 / 16) / 2, rel=1e-12)


def test_the_map_and_local_grid_rates_agree_on_a_map_made_of_the_same_cells():
    """local_non_traversable is non_traversable with the map replaced by the local grid."""
    from mtgnav.world.classes import Cls
    from mtgnav.world.grid import SemanticMap

    rng = np.random.default_rng(0)
    h, w = GRID.shape
    classes = np.where(rng.random((w, h)) < 0.3, int(Cls.BUILDING), int(Cls.SIDEWALK))
    # Rows of the map follow y, columns x: the transpose of the local grid, same corner.
    world = SemanticMap(classes.astype(np.uint8), GRID.resolution, (-2.0, -10.0))
    field = np.where(classes.T == int(Cls.BUILDING), -1.0, 1.0)[None]
    trajs = np.cumsum(rng.normal([1.0, 0.0], 0.5, (1, 5, 16, 2)), axis=-2)
    map_rate = metrics.non_traversable(trajs, np.zeros((1, 3)), world, "sidewalk").rate
    np.testing.assert_allclose(metrics.local_non_traversable(trajs, field, GRID.frame), map_rate)


def test_coverage_and_hausdorff_are_differentiable():
    gt = torch.zeros(1, 1, 16, 2, dtype=torch.float64)
    gt[..., 0] = torch.arange(1, 17)
    gen = (gt + torch.tensor([0.0, 1.0], dtype=torch.float64)).requires_grad_()
    metrics_torch.coverage_rate(gt, gen, torch.ones(1, 1, dtype=torch.bool)).sum().backward()
    assert torch.isfinite(gen.grad).all() and (gen.grad[..., 1] < 0).all()  # descend: closer


def test_the_numpy_metrics_do_not_import_torch():
    code = "import sys, mtgnav.metrics, mtgnav.geometry; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_iou_counts_equal_the_numpy_ones(rng):
    pred, true = rng.random((4, 10, 12)) < 0.5, rng.random((4, 10, 12)) < 0.4
    region = rng.random((10, 12)) < 0.7
    want = metrics.traversable_iou_counts(pred, true, region)
    got = metrics_torch.traversable_iou_counts(
        torch.from_numpy(pred), torch.from_numpy(true), torch.from_numpy(region)
    )
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g.numpy(), w)
