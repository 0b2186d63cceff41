"""Loss terms on hand-made paths: values, where the gradient goes, and what it does."""

import dataclasses

import numpy as np
import pytest
import torch
from scipy import ndimage

from mtgnav.metrics_torch import pairwise_hausdorff
from mtgnav.models import PRESETS, compute_loss
from mtgnav.models.losses import (
    densify,
    dlow_diversity_loss,
    final_point_loss,
    kl_divergence,
    mean_waypoint_distance,
    mtg_diversity_loss,
    nearest_generated,
    reconstruction_loss,
    sample_grid,
    traversability_loss,
    unique_assignment,
)
from mtgnav.models.model import ModelOutput
from mtgnav.world.localgrid import LocalGridConfig

T = 16


def line(y: float = 0.0, heading_deg: float = 0.0, step: float = 1.0) -> torch.Tensor:
    """(T, 2) straight path from the origin, waypoints 1..T steps away, shifted by y."""
    a = np.deg2rad(heading_deg)
    s = torch.arange(1, T + 1, dtype=torch.float32)[:, None] * step
    return s * torch.tensor([np.cos(a), np.sin(a)], dtype=torch.float32) + torch.tensor([0.0, y])


def paths(*ps: torch.Tensor) -> torch.Tensor:
    """(1, N, T, 2) from N (T, 2) paths."""
    return torch.stack(ps)[None]


def coverage(gen: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor | None = None):
    mask = torch.ones(gt.shape[:2], dtype=torch.bool) if mask is None else mask
    d = pairwise_hausdorff(gt, gen)  # (B, G, K)
    return reconstruction_loss(d, nearest_generated(d), mask)


def test_coverage_is_zero_on_the_ground_truth_and_one_for_a_1m_parallel_offset():
    gt = paths(line(0.0), line(heading_deg=30.0))
    gen = paths(line(5.0), line(0.0), line(heading_deg=30.0))
    assert coverage(gen, gt).item() == pytest.approx(0.0, abs=1e-6)
    assert coverage(paths(line(1.0)), paths(line(0.0))).item() == pytest.approx(1.0, abs=1e-6)
    # symmetric and order-free, unlike the index-aligned distance
    reversed_gt = paths(line(0.0).flip(0))
    assert coverage(paths(line(0.0)), reversed_gt).item() == pytest.approx(0.0, abs=1e-6)
    assert mean_waypoint_distance(paths(line(0.0)), reversed_gt).item() == pytest.approx(8.0)


def test_coverage_gradient_reaches_only_the_nearest_path():
    gen = paths(line(1.0), line(3.0), line(-4.0)).requires_grad_()
    coverage(gen, paths(line(0.0))).backward()
    g = gen.grad[0].abs().sum((1, 2))  # (K,)
    assert g[0] > 0 and g[1] == 0 and g[2] == 0


def test_coverage_counts_every_sample_and_ignores_padding():
    gt = torch.cat([paths(line(0.0), line(9.0)), paths(line(0.0), line(0.0))])  # (2, 2, T, 2)
    mask = torch.tensor([[True, False], [True, False]])
    gen = torch.cat([paths(line(0.0)), paths(line(2.0))])  # frame 0 exact, frame 1 off by 2 m
    assert coverage(gen, gt, mask).item() == pytest.approx(1.0, abs=1e-6)  # (0 + 2) / 2


def test_final_point_distance_hand_value():
    gt = paths(line(0.0))
    near = line(0.0).clone()
    near[-1] += torch.tensor([3.0, 4.0])  # endpoint 5 m off, still the nearest path
    gen = paths(line(8.0), near)
    d = pairwise_hausdorff(gt, gen)  # (B, G, K)
    nearest = nearest_generated(d)
    assert nearest.item() == 1
    mask = torch.ones(1, 1, dtype=torch.bool)
    assert final_point_loss(gen, gt, nearest, mask).item() == pytest.approx(5.0, abs=1e-5)


def test_mtg_diversity_pushes_effective_apart_and_pulls_redundant_in():
    gt = paths(line(0.0), line(1.0))
    gen = paths(line(0.0), line(1.0), line(4.0)).requires_grad_()  # path 2 is redundant
    d = pairwise_hausdorff(gt, gen)  # (B, G, K)
    nearest = nearest_generated(d)
    assert nearest.tolist() == [[0, 1]]
    loss = mtg_diversity_loss(gen, nearest, torch.ones(1, 2, dtype=torch.bool))
    # push exp(-1) between the two effective paths; pull log(1 + 3) of path 2 to path 1
    assert loss.item() == pytest.approx(np.exp(-1.0) + np.log(4.0), abs=1e-5)
    loss.backward()
    g = gen.grad[0]
    assert (g[0, :, 1] > 0).all() and (g[1, :, 1] < 0).all()  # descent moves 0 and 1 apart
    assert (g[2, :, 1] > 0).all()  # descent moves path 2 (y = 4) down towards path 1
    # the pull does not drag effective path 1 towards the redundant one: same gradient as
    # with no redundant path at all
    two = paths(line(0.0), line(1.0)).requires_grad_()
    mask = torch.ones(1, 2, dtype=torch.bool)
    mtg_diversity_loss(two, nearest, mask).backward()
    torch.testing.assert_close(two.grad[0, 1], g[1])
    # the pull is bounded: a 10x farther redundant path is pulled less hard, not exp(d) harder
    far = paths(line(0.0), line(1.0), line(40.0)).requires_grad_()
    mtg_diversity_loss(far, nearest, mask).backward()
    assert 0 < far.grad[0, 2].abs().max() < g[2].abs().max()


def test_dlow_diversity_decreases_when_paths_spread():
    narrow = paths(*(line(heading_deg=a) for a in (-5, 0, 5)))
    wide = paths(*(line(heading_deg=a) for a in (-30, 0, 30)))
    assert dlow_diversity_loss(wide, 100.0) < dlow_diversity_loss(narrow, 100.0)
    same = paths(line(), line(), line())
    assert dlow_diversity_loss(same, 100.0).item() == pytest.approx(1.0)


def test_kl_divergence_hand_values():
    assert kl_divergence(torch.zeros(2, 8), torch.zeros(2, 8)).item() == 0.0
    assert kl_divergence(torch.ones(1, 1), torch.zeros(1, 1)).item() == pytest.approx(0.5)
    lv = torch.tensor([[np.log(2.0)]], dtype=torch.float32)  # 0.5 (2 - 1 - log 2)
    assert kl_divergence(torch.zeros(1, 1), lv).item() == pytest.approx(0.5 * (1 - np.log(2)))


GRID = LocalGridConfig(x_range=(-2.0, 18.0), y_range=(-10.0, 10.0), resolution=0.2)


def cell_centres(grid: LocalGridConfig) -> tuple[torch.Tensor, torch.Tensor]:
    h, w = grid.shape
    x = grid.x_range[0] + (torch.arange(h) + 0.5) * grid.resolution
    y = grid.y_range[0] + (torch.arange(w) + 0.5) * grid.resolution
    return torch.meshgrid(x, y, indexing="ij")  # (H, W) each


def square_sdf(grid: LocalGridConfig, x: tuple, y: tuple) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed distance field (1, H, W) [m] of one obstacle box, and its occupancy (H, W)."""
    gx, gy = cell_centres(grid)
    occ = (gx >= x[0]) & (gx <= x[1]) & (gy >= y[0]) & (gy <= y[1])
    free = ndimage.distance_transform_edt(~occ.numpy()) * grid.resolution
    inside = ndimage.distance_transform_edt(occ.numpy()) * grid.resolution
    return torch.from_numpy(free - inside).float()[None], occ


def test_sample_grid_follows_the_cell_centre_convention():
    gx, gy = cell_centres(GRID)
    pts = torch.tensor([[[[3.33, -2.71], [0.1, 7.9], [12.05, 0.0]]]])  # (1, 1, 3, 2)
    torch.testing.assert_close(sample_grid(gx[None], pts, GRID), pts[..., 0])
    torch.testing.assert_close(sample_grid(gy[None], pts, GRID), pts[..., 1])
    with pytest.raises(ValueError, match="local grid"):
        sample_grid(gx[None, :-1], pts, GRID)


def test_densify_includes_the_origin_segment_and_the_waypoints():
    gen = paths(line(0.0))
    pts = densify(gen, 4)
    assert pts.shape == (1, 1, 4 * T, 2)
    torch.testing.assert_close(pts[0, 0, :4, 0], torch.tensor([0.25, 0.5, 0.75, 1.0]))
    torch.testing.assert_close(pts[0, 0, 3::4], gen[0, 0])


def test_traversability_gradient_moves_a_path_off_an_obstacle():
    box_x, box_y = (5.0, 9.0), (-1.0, 2.5)  # nearer free side: y < -1
    sdf, occ = square_sdf(GRID, box_x, box_y)

    def on_obstacle(p: torch.Tensor) -> int:
        q = densify(p, 4)
        inside = (q[..., 0] >= box_x[0]) & (q[..., 0] <= box_x[1])
        return int((inside & (q[..., 1] >= box_y[0]) & (q[..., 1] <= box_y[1])).sum())

    gen = paths(line(0.0)).requires_grad_()
    assert on_obstacle(gen) > 0
    loss = traversability_loss(gen, sdf, GRID, margin=0.5, samples=4)
    loss.backward()
    assert loss.item() > 0
    inside = gen.grad[0, 0, 5:9]  # waypoints (6..9, 0) deep inside the box
    assert (inside.norm(dim=-1) > 0).all()
    # an unsigned field is flat (0) inside: no gradient there, the released code's failure
    flat = gen.detach().clone().requires_grad_()
    traversability_loss(flat, sdf.clamp(min=0), GRID, margin=0.5, samples=4).backward()
    assert flat.grad[0, 0, 6:8].abs().max() == 0
    opt = torch.optim.SGD([gen], lr=2.0)
    for _ in range(60):
        opt.zero_grad()
        traversability_loss(gen, sdf, GRID, margin=0.5, samples=4).backward()
        opt.step()
    assert on_obstacle(gen.detach()) == 0
    assert traversability_loss(gen, sdf, GRID, 0.5, 4).item() < 0.1 * loss.item()


def test_compute_loss_terms_per_preset(make_batch, grid):
    batch = make_batch(2)
    gen = batch["gt_paths"][:, :1].expand(2, 5, T, 2) + torch.randn(2, 5, T, 2)
    out = ModelOutput(gen, torch.zeros(2, 8), torch.zeros(2, 8), torch.zeros(2, 5, 8),
                      torch.ones(2, 5), torch.full((2, 5), 0.5))  # fmt: skip
    expected = {
        "cvae": {"kl", "reconstruction", "final"},
        "dlow": {"kl", "reconstruction", "final", "diversity"},
        "mtg1": {"kl", "reconstruction", "final", "diversity", "traversability"},
        "mtg": {"kl", "reconstruction", "final", "diversity", "traversability"},
    }
    for name, (_, loss_cfg) in PRESETS.items():
        total, logs = compute_loss(out, batch, loss_cfg, grid)
        assert set(logs) == expected[name] | {"total"}
        weighted = sum(getattr(loss_cfg, k) * v for k, v in logs.items() if k != "total")
        assert total.item() == pytest.approx(weighted, rel=1e-5)
        assert logs["total"] == pytest.approx(total.item())
    # 'nearest' is the index-aligned min-of-K distance; 'coverage' the average Hausdorff
    cfg = dataclasses.replace(
        PRESETS["mtg"][1], kl=0.0, final=0.0, diversity=0.0, traversability=0.0
    )
    exact = dataclasses.replace(out, trajectories=batch["gt_paths"][:, [0, 1, 1, 0, 0]])
    assert compute_loss(exact, batch, cfg, grid)[1]["reconstruction"] == pytest.approx(
        0.0, abs=1e-6
    )
    with pytest.raises(ValueError, match="waypoints"):
        compute_loss(dataclasses.replace(out, trajectories=gen[:, :, :8]), batch, cfg, grid)


def test_unique_assignment_never_lets_two_ground_truths_share_a_path():
    # gt 0 and gt 1 are both nearest to path 0; path 1 is the next best for gt 1.
    dist = torch.tensor([[[1.0, 5.0, 9.0], [2.0, 3.0, 9.0], [9.0, 9.0, 0.5]]])  # (1, G=3, K=3)
    mask = torch.tensor([[True, True, True]])
    assert nearest_generated(dist).tolist() == [[0, 0, 2]]
    assert unique_assignment(dist, mask).tolist() == [[0, 1, 2]]  # total 4.5, the least


def test_unique_assignment_keeps_padding_and_matches_k_of_more_ground_truths():
    dist = torch.tensor(
        [[[1.0, 4.0], [1.5, 4.0], [0.2, 3.0]], [[3.0, 1.0], [0.0, 0.0], [7.0, 8.0]]]
    )  # (B=2, G=3, K=2)
    mask = torch.tensor([[True, True, True], [True, False, False]])
    out = unique_assignment(dist, mask).tolist()
    # Least total of a 2-of-3 matching: gt 0 -> 0 and gt 2 -> 1 (1 + 3 = 4); gt 1 is left over
    # and takes its nearest, path 0.
    assert out[0] == [0, 0, 1]
    assert out[1] == [1, 0, 0]  # padding rows keep their argmin
