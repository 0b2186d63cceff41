"""Torch twins of the metrics in ``mtgnav.metrics`` and ``mtgnav.geometry``, for training.

The same definitions on tensors (tests/test_metrics_torch.py checks each equals its NumPy twin
on random inputs): the losses use the average Hausdorff distance, training validation the
coverage rate per frame and the non-traversable share of path length, as Table I does. The
Hausdorff distance and the coverage rate are differentiable. A module of its own so that
``mtgnav.metrics``, and robot-side code that uses it (the ONNX planner), never imports torch.

Shapes: B frames, K generated paths, G ground-truth paths (padded, mask (B, G)), T waypoints in
the robot frame [m], origin excluded.
"""

from __future__ import annotations

import math

import torch

from mtgnav.metrics import MAX_SAMPLES_PER_SEGMENT
from mtgnav.world.grid import GridFrame


def average_hausdorff(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Average Hausdorff distance (...) [m] between waypoint sets a (..., T, 2), b (..., S, 2).

    d_h = 1/2 (mean_{s in a} min_{s' in b} |s - s'| + mean_{s' in b} min_{s in a} |s - s'|);
    twin of ``mtgnav.geometry.average_hausdorff``.
    """
    d = torch.linalg.vector_norm(a[..., :, None, :] - b[..., None, :, :], dim=-1)  # (..., T, S)
    return 0.5 * (d.amin(dim=-1).mean(dim=-1) + d.amin(dim=-2).mean(dim=-1))


def pairwise_hausdorff(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Average Hausdorff distances (..., N, M) [m] between every path of a (..., N, T, 2) and
    every path of b (..., M, S, 2); twin of ``mtgnav.geometry.pairwise_hausdorff``."""
    return average_hausdorff(a[..., :, None, :, :], b[..., None, :, :, :])


def coverage_rate(gt: torch.Tensor, gen: torch.Tensor, gt_mask: torch.Tensor) -> torch.Tensor:
    """Coverage rate (B,) of each frame: mean over its valid ground-truth paths of
    exp(-min_k d_h(gt_g, gen_k)); NaN for a frame without ground truth. Twin of
    ``mtgnav.metrics.coverage_rate``.

    gt (B, G, T, 2), gen (B, K, S, 2), gt_mask (B, G).
    """
    mask = gt_mask.bool()
    cover = torch.exp(-pairwise_hausdorff(gt, gen).amin(dim=-1))  # (B, G)
    n = mask.sum(dim=-1)
    total = torch.where(mask, cover, torch.zeros_like(cover)).sum(dim=-1)
    return torch.where(n > 0, total / n.clamp(min=1), torch.full_like(total, math.nan))


def _dense(trajs: torch.Tensor, step: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Twin of ``mtgnav.metrics._dense`` with the origin included: points (..., T n, 2) at the
    centres of n equal pieces of every segment and the length [m] each stands for (..., T n)."""
    if not step > 0:
        raise ValueError(f"densify step must be positive [m], got {step}")
    p = torch.cat([torch.zeros_like(trajs[..., :1, :]), trajs], dim=-2)
    start, seg = p[..., :-1, :], p[..., 1:, :] - p[..., :-1, :]  # (..., T, 2)
    length = torch.linalg.vector_norm(seg, dim=-1)  # (..., T)
    longest = float(length.max()) if length.numel() else 0.0
    n = int(min(max(math.ceil(longest / step), 1), MAX_SAMPLES_PER_SEGMENT))
    t = (torch.arange(n, dtype=trajs.dtype, device=trajs.device) + 0.5) / n  # (n,)
    pts = start[..., :, None, :] + t[:, None] * seg[..., :, None, :]  # (..., T, n, 2)
    w = (length[..., None] / n).expand(pts.shape[:-1])  # (..., T, n)
    lead = pts.shape[:-3]
    return pts.reshape(*lead, -1, 2), w.reshape(*lead, -1)


def local_non_traversable(
    trajs: torch.Tensor, field: torch.Tensor, grid: GridFrame, step: float = 0.05
) -> torch.Tensor:
    """Non-traversable rate (B,): mean over the K paths of the share of each path's length, from
    the robot through its waypoints, on cells where ``field`` <= 0 or off the grid. Twin of
    ``mtgnav.metrics.local_non_traversable`` (not differentiable: it counts cells).

    trajs (B, K, T, 2) robot frame [m]; field (B, H, W) on ``grid`` (a robot-frame GridFrame).
    """
    pts, w = _dense(trajs, step)  # (B, K, M, 2), (B, K, M)
    rows, cols = grid.row_col(pts)
    row, col = torch.floor(rows).long(), torch.floor(cols).long()
    h, w_cells = grid.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w_cells)
    b = torch.arange(field.shape[0], device=field.device)[:, None, None].expand_as(row)
    value = field[b, row.clamp(0, h - 1), col.clamp(0, w_cells - 1)]
    bad = (~inside | (value <= 0)).to(w.dtype)
    length = w.sum(dim=-1)  # (B, K)
    tiny = torch.finfo(w.dtype).tiny
    share = torch.where(length > 0, (w * bad).sum(dim=-1) / length.clamp(min=tiny), bad.mean(-1))
    return share.mean(dim=-1)


def traversable_iou_counts(
    pred: torch.Tensor, target: torch.Tensor, region: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(intersection, union) cell counts (...,) of the traversable class within ``region``;
    twin of ``mtgnav.metrics.traversable_iou_counts``.

    pred, target: (..., H, W) bool, True = traversable; region (H, W) bool.
    """
    p, t = pred.bool() & region, target.bool() & region
    return (p & t).sum(dim=(-2, -1)), (p | t).sum(dim=(-2, -1))
