"""Trajectory metrics of the paper (Sec. IV-B, "Quantitative Results") and a few beyond it.

Trajectories are waypoints (..., T, 2) in the robot frame [m] (x forward, y left); the robot's
own position (0, 0) is not one of them. Every function broadcasts over leading batch axes.
Ground-truth sets vary in size per frame: they come padded, (..., G, T, 2), with a boolean mask
(..., G). Metrics that are undefined for a frame (no ground truth, fewer than two paths) are
NaN there, so that frame averages can skip them with ``nanmean``.

This module is NumPy only (robot-side code may use it without torch); ``mtgnav.metrics_torch``
holds the torch twins that training uses, with the same definitions (tested equal). The one
NumPy average Hausdorff distance is ``mtgnav.geometry.average_hausdorff``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mtgnav.geometry import pairwise_hausdorff
from mtgnav.world.classes import NUM_CLASSES, traversable_lut
from mtgnav.world.grid import GridFrame, SemanticMap, to_map_frame

MAX_SAMPLES_PER_SEGMENT = 4096  # bounds memory when a generator emits a wild, very long segment


def _dense(trajs: np.ndarray, step: float, include_origin: bool) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples of polylines and the arc length each stands for.

    Every segment is cut into n equal pieces, n = ceil(longest segment in the batch / step)
    (at most MAX_SAMPLES_PER_SEGMENT), and sampled at the pieces' centres; a fixed n for all
    segments keeps the computation one array operation. Returns points (..., S * n, 2) and
    weights (..., S * n) [m], S = T segments (T - 1 without the origin).
    """
    if not step > 0:
        raise ValueError(f"densify step must be positive [m], got {step}")
    p = np.asarray(trajs, dtype=np.float64)
    if include_origin:
        p = np.concatenate([np.zeros_like(p[..., :1, :]), p], axis=-2)
    if p.shape[-2] < 2:
        raise ValueError(f"a polyline needs at least 2 points, got trajectories of shape {p.shape}")
    start, seg = p[..., :-1, :], np.diff(p, axis=-2)  # (..., S, 2)
    length = np.hypot(seg[..., 0], seg[..., 1])  # (..., S)
    n = int(np.clip(np.ceil(length.max(initial=0.0) / step), 1, MAX_SAMPLES_PER_SEGMENT))
    t = (np.arange(n) + 0.5) / n  # (n,)
    pts = start[..., :, None, :] + t[:, None] * seg[..., :, None, :]  # (..., S, n, 2)
    w = np.broadcast_to(length[..., None] / n, pts.shape[:-1])  # (..., S, n)
    lead = pts.shape[:-3]
    return pts.reshape(*lead, -1, 2), w.reshape(*lead, -1)


def densify(trajs: np.ndarray, step: float = 0.05, include_origin: bool = True) -> np.ndarray:
    """Dense points (..., M, 2) along the polyline from the robot (0, 0) through the waypoints.

    Points are at most ``step`` [m] apart along each segment; each stands for an equal share of
    its segment (centres of equal pieces), so a share of points weighted by segment length is a
    share of arc length. ``include_origin=False`` starts the polyline at the first waypoint.
    """
    return _dense(trajs, step, include_origin)[0]


def _masked_mean(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean of x (..., G) over mask (..., G); NaN where the mask is empty."""
    n = mask.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(mask, x, 0.0).sum(axis=-1) / n, np.nan)


def _all_if_none(gt: np.ndarray, gt_mask: np.ndarray | None) -> np.ndarray:
    return np.ones(gt.shape[:-2], bool) if gt_mask is None else np.asarray(gt_mask, bool)


def _coverage(nearest: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return _masked_mean(np.exp(-nearest), mask)


def _all_covered(nearest: np.ndarray, mask: np.ndarray, threshold: float) -> np.ndarray:
    covered = np.where(mask, nearest <= threshold, True).all(axis=-1)
    return np.where(mask.any(axis=-1), covered.astype(np.float64), np.nan)


def _diversity(d: np.ndarray, mask: np.ndarray) -> np.ndarray:
    k = d.shape[-1]
    pairs = mask[..., :, None] & mask[..., None, :] & ~np.eye(k, dtype=bool)  # (..., K, K)
    n = pairs.sum(axis=(-1, -2))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(pairs, d, 0.0).sum(axis=(-1, -2)) / n, np.nan)


def coverage_rate(gt: np.ndarray, gen: np.ndarray, gt_mask: np.ndarray | None = None) -> np.ndarray:
    """Coverage rate (...) in [0, 1], paper Eq. (coverage_rate).

    r_c = 1/G sum_i exp(-min_k d_h(gt_i, gen_k)) over the valid ground-truth paths
    gt (..., G, T, 2) (mask (..., G)), generated gen (..., K, S, 2). NaN when G = 0.
    """
    nearest = pairwise_hausdorff(gt, gen).min(axis=-1)  # (..., G)
    return _coverage(nearest, _all_if_none(gt, gt_mask))


def diversity(trajs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Diversity (...) [m]: mean average-Hausdorff distance between the paths of a set.

    Paper Eq. (diversity) writes 1/N^2 sum_{i != j} d_h; we average over the N(N - 1) ordered
    pairs i != j instead (equal to the mean over unordered pairs, d_h being symmetric), so a set
    of identical paths scores 0 and the value is a distance; multiply by (N - 1)/N for the
    paper's normalisation. The paper's Table I reports it in an unexplained unit "x1e9"; we
    report metres. trajs (..., N, T, 2), optional mask (..., N); NaN with fewer than 2 paths.
    """
    trajs = np.asarray(trajs, dtype=np.float64)
    mask = _all_if_none(trajs, mask)
    return _diversity(pairwise_hausdorff(trajs, trajs), mask)


def min_final_displacement(
    gt: np.ndarray, gen: np.ndarray, gt_mask: np.ndarray | None = None
) -> np.ndarray:
    """Mean over ground-truth paths of the distance [m] from its endpoint to the nearest
    generated endpoint (min-over-K FDE, beyond the paper); gt (..., G, T, 2), gen (..., K, S, 2)
    -> (...); NaN when G = 0."""
    gt = np.asarray(gt, dtype=np.float64)
    gen = np.asarray(gen, dtype=np.float64)
    e = gt[..., :, None, -1, :] - gen[..., None, :, -1, :]  # (..., G, K, 2)
    return _masked_mean(np.hypot(e[..., 0], e[..., 1]).min(axis=-1), _all_if_none(gt, gt_mask))


def all_covered(
    gt: np.ndarray, gen: np.ndarray, gt_mask: np.ndarray | None = None, threshold: float = 1.0
) -> np.ndarray:
    """1.0 where every valid ground-truth path lies within ``threshold`` [m] (average Hausdorff)
    of some generated path, else 0.0 (beyond the paper: "all directions covered"); (...),
    NaN when G = 0."""
    nearest = pairwise_hausdorff(gt, gen).min(axis=-1)
    return _all_covered(nearest, _all_if_none(gt, gt_mask), threshold)


def _length_share(w: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Share (...) of each dense polyline's length (weights w (..., M) [m]) on ``bad`` points
    (..., M); a zero-length path scores the share of its points."""
    length = w.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, (w * bad).sum(axis=-1) / length, bad.mean(axis=-1))


def local_non_traversable_paths(
    trajs: np.ndarray, field: np.ndarray, grid: GridFrame, step: float = 0.05
) -> np.ndarray:
    """Share (..., K) of each path's length, from the robot through its waypoints, on cells of
    a robot-frame grid where ``field`` is <= 0, or off the grid.

    trajs (..., K, T, 2) robot frame [m]; field (..., H, W) on ``grid`` (a robot-frame
    GridFrame), one per leading index.
    """
    pts, w = _dense(trajs, step, include_origin=True)  # (..., K, M, 2), (..., K, M)
    field = np.asarray(field)
    lead = field.shape[:-2]
    rc = grid.world_to_cell(pts)
    inside = grid.contains(rc)
    h, w_cells = grid.shape
    flat = field.reshape(-1, h, w_cells)
    b = np.arange(len(flat)).reshape(*lead, 1, 1)
    value = flat[b, np.clip(rc[..., 0], 0, h - 1), np.clip(rc[..., 1], 0, w_cells - 1)]
    return _length_share(w, ~inside | (value <= 0))


def local_non_traversable(
    trajs: np.ndarray, field: np.ndarray, grid: GridFrame, step: float = 0.05
) -> np.ndarray:
    """Non-traversable rate (B,) of generated sets on robot-frame grids, the definition of
    ``non_traversable`` (mean over the K paths of the share of each path's length, from the
    robot through its waypoints, on non-traversable cells) with the map replaced by a local
    grid: a point is non-traversable where ``field`` (e.g. the signed distance to
    non-traversable ground) is <= 0 at the cell under it, or off the grid.

    trajs (B, K, T, 2) robot frame [m]; field (B, H, W) on ``grid`` (a robot-frame GridFrame).
    """
    return local_non_traversable_paths(trajs, field, grid, step).mean(axis=-1)


IOU_RADIUS = 15.0  # [m] the traversability head's IoU counts cells this close, ahead


def iou_region(grid: GridFrame, radius: float = IOU_RADIUS) -> np.ndarray:
    """(H, W) bool: cells of a robot-frame grid whose centre lies within ``radius`` [m] of the
    robot and ahead of it (x >= 0), where the traversability head's IoU is counted."""
    xy = grid.centres()  # (H, W, 2)
    return (np.hypot(xy[..., 0], xy[..., 1]) <= radius) & (xy[..., 0] >= 0)


def traversable_iou_counts(
    pred: np.ndarray, target: np.ndarray, region: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(intersection, union) cell counts (...,) of the traversable class within ``region``.

    pred, target: (..., H, W) bool, True = traversable; region (H, W) bool. The IoU of a set of
    frames is sum(intersection) / sum(union) (every cell weighs the same); NaN with no union.
    """
    p, t = np.asarray(pred, bool) & region, np.asarray(target, bool) & region
    return (p & t).sum(axis=(-2, -1)), (p | t).sum(axis=(-2, -1))


def pooled_iou(intersection: np.ndarray, union: np.ndarray) -> float:
    """sum(intersection) / sum(union) over frames; NaN when the union is empty."""
    u = float(np.sum(union))
    return float(np.sum(intersection)) / u if u > 0 else float("nan")


class NonTraversable(NamedTuple):
    """Non-traversable measures of generated sets (...,) over K paths each.

    rate: (...) paper Eq. (traversable): mean over the K paths of the share of each path's
        length lying on non-traversable cells, in [0, 1].
    class_length: (..., NUM_CLASSES) [m] length on non-traversable cells of each class, summed
        over the K paths (off-map counts as ``Cls.UNKNOWN``).
    length: (...) [m] total length of the K paths.
    """

    rate: np.ndarray
    class_length: np.ndarray
    length: np.ndarray

    @property
    def class_share(self) -> np.ndarray:
        """(..., NUM_CLASSES) share of the non-traversable length on each class; NaN if none."""
        total = self.class_length.sum(axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, self.class_length / total, np.nan)


def non_traversable(
    trajs: np.ndarray,
    pose: np.ndarray,
    world: SemanticMap,
    profile: str,
    step: float = 0.05,
) -> NonTraversable:
    """Where generated paths run over cells the robot ``profile`` may not drive on.

    trajs (..., K, T, 2) robot frame, pose (..., 3) = (x, y, yaw) of the frame in the map of
    ``world``. Each path is the dense polyline from the robot through its waypoints (paper:
    g(tau_k) is the part of tau_k on non-traversable area, |tau_k| its length); cells off the
    map count as unknown, i.e. non-traversable. A zero-length path scores the share of its
    points (all at the robot) on non-traversable cells.
    """
    pts, w = _dense(trajs, step, include_origin=True)  # (..., K, M, 2), (..., K, M)
    pose = np.asarray(pose, dtype=np.float64)
    # to_map_frame unpacks pose into x, y, yaw; a (3, ..., 1, 1) pose broadcasts over the batch.
    xy = to_map_frame(pts, np.moveaxis(pose, -1, 0)[..., None, None])
    cls = world.lookup(xy)  # (..., K, M)
    bad = ~traversable_lut(profile)[cls]
    length_k = w.sum(axis=-1)  # (..., K)
    share = _length_share(w, bad)
    lead = cls.shape[:-2]
    frame = np.arange(int(np.prod(lead, dtype=np.int64))).reshape(lead)[..., None, None]
    bins = (frame * NUM_CLASSES + cls).ravel()
    class_length = np.bincount(
        bins, weights=(w * bad).ravel(), minlength=frame.size * NUM_CLASSES
    ).reshape(*lead, NUM_CLASSES)
    return NonTraversable(share.mean(axis=-1), class_length, length_k.sum(axis=-1))


def evaluate_batch(
    gen: np.ndarray,
    gt: np.ndarray,
    gt_mask: np.ndarray | None,
    poses: np.ndarray,
    world: SemanticMap,
    profile: str,
    step: float = 0.05,
    cover_threshold: float = 1.0,
    chunk: int = 256,
) -> dict[str, np.ndarray]:
    """All metrics of B frames of one world: gen (B, K, T, 2), gt (B, G, T, 2), mask (B, G),
    poses (B, 3).

    Returns (B,) arrays ``non_traversable``, ``coverage``, ``diversity`` [m], ``min_fde`` [m],
    ``all_covered``, ``length`` [m] (summed over K) and ``class_length`` (B, NUM_CLASSES) [m].
    The pairwise distances are computed once per chunk of frames (bounding memory).
    """
    gen = np.asarray(gen, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if len(gen) == 0 or len(gt) != len(gen):
        raise ValueError(f"need B >= 1 frames of gen and gt alike, got {gen.shape} and {gt.shape}")
    mask = _all_if_none(gt, gt_mask)
    poses = np.asarray(poses, dtype=np.float64)
    parts: list[dict[str, np.ndarray]] = []
    for s in range(0, len(gen), chunk):
        g, t, m = gen[s : s + chunk], gt[s : s + chunk], mask[s : s + chunk]
        nearest = pairwise_hausdorff(t, g).min(axis=-1)  # (b, G)
        nt = non_traversable(g, poses[s : s + chunk], world, profile, step)
        parts.append(
            {
                "non_traversable": nt.rate,
                "coverage": _coverage(nearest, m),
                "diversity": _diversity(pairwise_hausdorff(g, g), np.ones(g.shape[:2], bool)),
                "min_fde": min_final_displacement(t, g, m),
                "all_covered": _all_covered(nearest, m, cover_threshold),
                "length": nt.length,
                "class_length": nt.class_length,
            }
        )
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
